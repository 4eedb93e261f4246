//! The per-cycle functions do not allocate: the guiding chain (inertial term, external wrench,
//! low-pass, dead band, follow law, twist limits) and the unload ramp and monitor, run for many
//! cycles under a counting allocator.

mod common;

use common::cycle_load;
use featherlift_core::chain::GuidingChain;
use featherlift_core::inertial::Motion;
use featherlift_core::unload::{UnloadMonitor, UnloadProfile, UnloadRamp, measured_support_n};
use featherlift_core::{Thresholds, Wrench};
use nalgebra::Vector3;

fn chain_velocity(chain: &GuidingChain) -> Vector3<f64> {
    chain.twist().linear
}

#[test]
fn the_cycle_chain_makes_no_allocation() {
    let (model, body) = cycle_load::panel_load();
    let mut chain =
        GuidingChain::new(&Thresholds::default(), model, body).unwrap_or_else(|e| panic!("{e}"));
    let mut ramp =
        UnloadRamp::new(UnloadProfile::new(981.0, 5.0).unwrap_or_else(|e| panic!("{e}")));
    let mut monitor = UnloadMonitor::new(30.0, 10).unwrap_or_else(|e| panic!("{e}"));
    let mut moved = 0.0;
    let mut v_prev = Vector3::<f64>::zeros();
    let info = allocation_counter::measure(|| {
        for k in 0..2000 {
            let base_from_tool = cycle_load::base_from_tool(5.0 + f64::from(k) * 0.01);
            let base_from_sensor = model.base_from_sensor_rotation(&base_from_tool);
            let hand = Wrench::new(
                Vector3::new(18.0, -6.0, f64::from(k % 5)),
                Vector3::new(0.5, 0.2, -1.0),
            );
            // The panel really accelerates as commanded: the sensor feels its inertia.
            let v = chain_velocity(&chain);
            let motion = Motion {
                linear_accel_in_sensor: model.sensor_from_tool.rotation * (v - v_prev) / 0.004,
                ..Motion::REST
            };
            v_prev = v;
            let raw = model.predicted_reading_in_sensor(&base_from_sensor)
                + hand.transformed(&model.sensor_from_tool)
                - body.inertial_wrench_in_sensor(&motion);
            let out = chain.step(&base_from_tool, &raw, None, 0.004);
            assert!(out.stop.is_none(), "{out:?}");
            moved += out.twist_in_tool.linear.norm();
            let setpoint = ramp.advance(0.004);
            monitor.check(
                setpoint,
                measured_support_n(&model, &base_from_sensor, &raw),
            );
        }
    });
    assert_eq!(info.count_total, 0, "{info:?}");
    // The chain did run and moved the part (the hand pushes with about 19 N).
    assert!(moved > 1.0, "{moved}");
    // The counter is live: one small vector is counted.
    let probe = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 16]);
    });
    assert_eq!(probe.count_total, 1);
}
