//! The per-cycle chain of the cell, measured: inertial term → external wrench → low-pass →
//! dead band → follow law → acceleration/jerk limits ([`GuidingChain::step`]), for a 130 kg
//! load guided by a hand. Target: well under 5 µs median.
//!
//! `cargo bench -p featherlift-core --bench cycle_chain`

use criterion::{Criterion, criterion_group, criterion_main};
use featherlift_core::chain::GuidingChain;
use featherlift_core::inertial::{Motion, RigidBodyInertia};
use featherlift_core::{CompensationModel, LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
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
    let mut chain =
        GuidingChain::new(&Thresholds::default(), model, body).unwrap_or_else(|e| panic!("{e}"));
    let base_from_tool = Isometry3::from_parts(
        Translation3::new(1.6, 0.2, 1.1),
        featherlift_core::rotation_from_abc_deg(10.0, 5.0, 175.0),
    );
    let base_from_sensor = model.base_from_sensor_rotation(&base_from_tool);
    let hand = Wrench::new(Vector3::new(18.0, -6.0, 3.0), Vector3::new(0.5, 0.2, -1.0));
    let raw = model.predicted_reading_in_sensor(&base_from_sensor)
        + hand.transformed(&model.sensor_from_tool);
    let mut k = 0u32;
    let mut v_prev = Vector3::<f64>::zeros();
    let mut stops = 0u64;
    c.bench_function("cycle_chain", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            // The simulated sensor (outside the chain, a few ns): the panel's inertia as it
            // accelerates (sensor and tool axes coincide here), and a wobbling hand.
            let v = chain.twist().linear;
            let motion = Motion {
                linear_accel_in_sensor: (v - v_prev) / 0.004,
                ..Motion::REST
            };
            v_prev = v;
            let wobble = Wrench::from_array([f64::from(k % 7) * 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
            let reading = raw + wobble - body.inertial_wrench_in_sensor(&motion);
            let out = chain.step(black_box(&base_from_tool), black_box(&reading), None, 0.004);
            stops += u64::from(out.stop.is_some());
            black_box(out)
        })
    });
    // The chain must have been following, not short-cut by a stop.
    assert_eq!(stops, 0, "the benchmarked chain requested stops");
}

criterion_group!(benches, bench);
criterion_main!(benches);
