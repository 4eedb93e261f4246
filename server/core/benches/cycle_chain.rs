//! The per-cycle chain of the cell, measured: low-pass → inertial term → external wrench →
//! dead band → follow law → acceleration/jerk limits. Target: well under 5 µs median.
//!
//! `cargo bench -p featherlift-core --bench cycle_chain`

use criterion::{Criterion, criterion_group, criterion_main};
use featherlift_core::external::external_wrench_in_tool;
use featherlift_core::filter::{DeadBand, DeadBandSettings, LowPass};
use featherlift_core::follow::{FollowLaw, MotionLimits, TwistLimiter};
use featherlift_core::inertial::{Motion, RigidBodyInertia};
use featherlift_core::{CompensationModel, LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;

/// Everything the cell thread keeps between cycles.
struct Chain {
    model: CompensationModel,
    body: RigidBodyInertia,
    low_pass: LowPass,
    dead_band: DeadBand,
    law: FollowLaw,
    limiter: TwistLimiter,
}

impl Chain {
    fn new() -> Self {
        let t = Thresholds::default();
        let com = Vector3::new(0.05, -0.1, 0.35);
        let model = CompensationModel {
            offset_in_sensor: Wrench::from_array([12.0, -8.0, 30.0, 1.2, -0.8, 0.4]),
            load: LoadParameters {
                mass_kg: 130.0,
                com_in_sensor: com,
            },
            down_in_base: -Vector3::z_axis(),
            sensor_from_tool: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.25),
                UnitQuaternion::identity(),
            ),
        };
        let body = RigidBodyInertia::solid_box(
            130.0,
            Vector3::new(1.5, 1.5, 0.03),
            com,
            &UnitQuaternion::identity(),
        );
        Self {
            model,
            body,
            low_pass: LowPass::new(t.filter_cutoff_hz).unwrap_or_else(|e| panic!("{e}")),
            dead_band: DeadBand::new(DeadBandSettings::from(&t)),
            law: FollowLaw::new(&t),
            limiter: TwistLimiter::new(MotionLimits::from(&t)),
        }
    }

    /// One 4 ms cycle.
    fn cycle(
        &mut self,
        base_from_tool: &Isometry3<f64>,
        raw_in_sensor: &Wrench,
    ) -> featherlift_core::Twist {
        let dt = 0.004;
        let Ok(filtered) = self.low_pass.update(raw_in_sensor, dt) else {
            return featherlift_core::Twist::ZERO;
        };
        let base_from_sensor = self.model.base_from_sensor_rotation(base_from_tool);
        let accel = self.limiter.acceleration();
        let twist = self.limiter.twist();
        let tcp_to_sensor =
            base_from_tool.rotation * -self.model.sensor_from_tool.inverse().translation.vector;
        let motion = Motion::from_base(
            &base_from_sensor,
            &tcp_to_sensor,
            &accel.linear,
            &twist.angular,
            &accel.angular,
        );
        let inertial = self.body.inertial_wrench_in_sensor(&motion);
        let external = external_wrench_in_tool(&self.model, base_from_tool, &filtered, &inertial);
        let gated = self.dead_band.update(&external, dt);
        let command = self.law.command(&gated, &base_from_tool.rotation);
        self.limiter.update(&command.twist_in_tool, dt)
    }
}

fn bench(c: &mut Criterion) {
    let mut chain = Chain::new();
    let base_from_tool = Isometry3::from_parts(
        Translation3::new(1.6, 0.2, 1.1),
        featherlift_core::rotation_from_abc_deg(10.0, 5.0, 175.0),
    );
    let base_from_sensor = chain.model.base_from_sensor_rotation(&base_from_tool);
    let hand = Wrench::new(Vector3::new(18.0, -6.0, 3.0), Vector3::new(0.5, 0.2, -1.0));
    let raw = chain.model.predicted_reading_in_sensor(&base_from_sensor)
        + hand.transformed(&chain.model.sensor_from_tool);
    let mut k = 0u32;
    c.bench_function("cycle_chain", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let wobble = Wrench::from_array([f64::from(k % 7) * 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
            black_box(chain.cycle(black_box(&base_from_tool), black_box(&(raw + wobble))))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
