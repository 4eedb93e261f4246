//! The per-cycle chain of the cell, measured: inertial term → external wrench → low-pass →
//! dead band → follow law → acceleration/jerk limits ([`GuidingChain::step`]), for a 130 kg
//! load guided by a hand. Target: well under 5 µs median.
//!
//! `cargo bench -p featherlift-core --bench cycle_chain`

#[path = "../tests/common/cycle_load.rs"]
mod cycle_load;

use criterion::{Criterion, criterion_group, criterion_main};
use featherlift_core::chain::GuidingChain;
use featherlift_core::inertial::Motion;
use featherlift_core::{Thresholds, Wrench};
use nalgebra::Vector3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (model, body) = cycle_load::panel_load();
    let mut chain =
        GuidingChain::new(&Thresholds::default(), model, body).unwrap_or_else(|e| panic!("{e}"));
    let base_from_tool = cycle_load::base_from_tool(5.0);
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
