//! RT-1: after warm-up, a cycle of the cell (wait for the robot, read the sensor, answer a
//! heartbeat, external wrench, follow law, limits, IK, send, publish the snapshot, record) makes
//! no heap allocation. Measured with a counting global allocator on the thread that runs the
//! cycles; the simulated robot and sensor run on it too, so they are held to the same rule. The
//! same for an enabling lapse mid-motion and the controlled stop that follows.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod control_support;

use control_support::{
    HOLDER, SimRig, calibrate, declare_inertia, fast_settings, tool_origin_in_payload,
};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode};
use featherlift_cell::sim::HandAction;
use nalgebra::Vector3;
use std::time::Duration;

#[test]
fn a_guiding_cycle_does_not_allocate_after_warm_up() {
    // Positive control: the counter sees an allocation on this thread.
    let control = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 64]);
    });
    assert!(
        control.count_total >= 1,
        "the counting allocator is not active"
    );

    // With the controller's tape on, as the server records it.
    let taped = |c: &mut featherlift_cell::control::CellConfig| {
        fast_settings(c);
        c.tape_capacity = 1 << 16;
    };
    let rig = SimRig::adjusted(
        Some("onboard_unit_46kg.toml"),
        0.6,
        false,
        17,
        2000.0,
        taped,
    );
    let mut rig = calibrate(rig);
    declare_inertia(&mut rig);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::Free,
        speed_scale: 1.0,
    })
    .unwrap();
    let hand = HandAction::Wrench {
        point_in_load_m: tool_origin_in_payload(&rig),
        force_in_base_n: Vector3::new(12.0, -14.0, 3.0),
        torque_in_base_n_m: Vector3::new(0.0, 0.0, 3.0),
    };
    rig.sim
        .set_hand(hand, Some(Duration::from_secs(5)))
        .unwrap();
    let mut drained = Vec::with_capacity(4096);
    let mut tape = Vec::new();
    rig.handle.drain_tape(&mut tape, usize::MAX);
    // Warm-up: every path of the guiding cycle has run.
    rig.run_enabled(HOLDER, 100, |_| false);
    let handle = rig.handle.clone();
    let mut pending = None;
    let info = allocation_counter::measure(|| {
        for i in 0..400 {
            if i % 25 == 0 {
                // The server's side of the heartbeat allocates its reply slot: not the cell's.
                allocation_counter::opt_out(|| {
                    pending = Some(
                        handle
                            .submit(CellCommand::EnablingHeartbeat { holder_id: HOLDER })
                            .unwrap(),
                    );
                });
            }
            rig.cell.cycle();
            if i % 50 == 49 {
                allocation_counter::opt_out(|| {
                    drained.clear();
                    handle.drain_recording(&mut drained, 4096);
                    tape.clear();
                    handle.drain_tape(&mut tape, usize::MAX);
                    pending = None;
                });
            }
        }
    });
    let s = rig.snapshot();
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?} {:?}",
        s.mode,
        s.last_stop
    );
    assert!(!s.commanded_twist_in_base.is_zero(), "the arm was moving");
    assert_eq!(
        info.count_total, 0,
        "allocations in 400 guiding cycles: {info:?}"
    );
    // The heartbeats stop while the arm moves: the lapse and the controlled stop that follows
    // (braking steps, the end at rest, holding) allocate nothing either.
    let stops = s.counters.enabling_stops_completed;
    let info = allocation_counter::measure(|| {
        for _ in 0..250 {
            rig.cell.cycle();
        }
    });
    let s = rig.snapshot();
    assert_eq!(
        s.counters.enabling_stops_completed,
        stops + 1,
        "no controlled stop: {:?}",
        s.mode
    );
    assert!(s.commanded_twist_in_base.is_zero() && !s.supervisor.enabling);
    assert_eq!(
        info.count_total, 0,
        "allocations in a lapse and controlled stop: {info:?}"
    );
}
