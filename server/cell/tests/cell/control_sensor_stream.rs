//! The force/torque stream rules of FT-2 on the real cell loop (scripted robot and sensor):
//! a reorder by a few records is dropped and counted, a sequence restart (the box rebooted and
//! counts from 0 again) latches `SensorRestart` at once, even at rest, and after an explicit
//! reset the new sequence is followed (nothing of it dropped as out of order).

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{CellCommand, CellMode, StopCause};
use featherlift_core::{JointPositions, Wrench};
use nalgebra::Vector3;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];

fn reading() -> Wrench {
    Wrench::new(Vector3::new(3.0, -2.0, -250.0), Vector3::new(1.0, 0.5, 0.0))
}

/// Runs one cycle with one fresh sample numbered `sequence`.
fn cycle_with(rig: &mut ScriptedRig, sequence: u32) {
    let now = rig.next_state_ns();
    {
        let mut s = rig.sensor.lock().unwrap();
        s.sequence = sequence.wrapping_sub(1);
        s.push(now, 0, reading(), 0);
    }
    rig.cell.cycle();
}

#[test]
fn a_reorder_is_dropped_and_a_restart_latches_then_the_new_stream_is_followed() {
    let mut rig = ScriptedRig::new(START, |_| {});
    for seq in 5000..5010 {
        cycle_with(&mut rig, seq);
    }
    assert_eq!(rig.handle.snapshot().mode, CellMode::Idle);
    // A record 3 behind: a reorder, dropped and counted, no latch.
    cycle_with(&mut rig, 5006);
    let s = rig.handle.snapshot();
    assert_eq!(s.counters.sensor_out_of_order, 1);
    assert_eq!(s.mode, CellMode::Idle);
    cycle_with(&mut rig, 5010);
    // The box rebooted: the sequence starts again at 0.
    cycle_with(&mut rig, 0);
    let s = rig.handle.snapshot();
    assert_eq!(
        s.mode,
        CellMode::ProtectiveStop {
            cause: StopCause::SensorRestart {
                from_sequence: 5010,
                to_sequence: 0
            }
        }
    );
    assert_eq!(s.counters.sensor_restarts, 1);
    assert!(!s.supervisor.calibration_valid);
    // The new stream is followed from its first record: fresh, nothing out of order.
    for seq in 1..10 {
        cycle_with(&mut rig, seq);
    }
    let s = rig.handle.snapshot();
    assert!(s.supervisor.sensor_fresh);
    assert_eq!(s.counters.sensor_out_of_order, 1);
    assert_eq!(s.counters.sensor_lost, 0);
    assert!(
        matches!(s.mode, CellMode::ProtectiveStop { .. }),
        "still latched"
    );
    // Reset is explicit; then the cell is idle on the new stream.
    let pending = rig.handle.submit(CellCommand::ResetStop).unwrap();
    cycle_with(&mut rig, 10);
    assert!(pending.try_answer().unwrap().is_ok());
    cycle_with(&mut rig, 11);
    let s = rig.handle.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert_eq!(s.counters.sensor_restarts, 1);
    assert_eq!(
        s.last_stop
            .map(|c| matches!(c, StopCause::SensorRestart { .. })),
        Some(true)
    );
}

#[test]
fn a_wrap_of_the_32_bit_counter_is_no_restart() {
    let mut rig = ScriptedRig::new(START, |_| {});
    for seq in [u32::MAX - 2, u32::MAX - 1, u32::MAX, 0, 1, 2] {
        cycle_with(&mut rig, seq);
    }
    let s = rig.handle.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert_eq!(s.counters.sensor_restarts, 0);
    assert_eq!(s.counters.sensor_out_of_order, 0);
    assert_eq!(s.counters.sensor_lost, 0);
}

#[test]
fn a_jump_back_within_the_configured_backstep_is_a_reorder() {
    // A configured backstep of 1000: a jump back by 500 is taken as reordering (dropped).
    let mut rig = ScriptedRig::new(START, |c| c.timing.sensor_restart_backstep = 1000);
    for seq in 600..605 {
        cycle_with(&mut rig, seq);
    }
    cycle_with(&mut rig, 100);
    let s = rig.handle.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert_eq!(s.counters.sensor_restarts, 0);
    assert_eq!(s.counters.sensor_out_of_order, 1);
}
