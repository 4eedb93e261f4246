//! The overrun budget (RT-1): a cycle whose compute time (state received → command sent) exceeds
//! the budget counts as late; `overrun_stop_cycles` late cycles in a row latch a protective stop
//! with its cause in the motion modes, an on-time cycle restarts the count, and outside the
//! motion modes late cycles are only counted. The scripted robot clocks the cell; a sensor whose
//! poll sleeps makes a cycle late (sleep is a lower bound, so "late" is certain).

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{
    CalibrationStage, CellCommand, CellMode, DeclaredLoad, ExitCause, SequenceMode, StopCause,
};
use featherlift_core::{JointPositions, Kinematics, Wrench};
use nalgebra::{Translation3, Vector3};
use std::time::Duration;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];
/// Budget: the whole 4 ms cycle; a late cycle sleeps 6 ms in the sensor poll.
const LATE: Duration = Duration::from_millis(6);

fn cycle(rig: &mut ScriptedRig, i: usize, delay: Duration) {
    if i.is_multiple_of(10) {
        let _ = rig
            .handle
            .submit(CellCommand::EnablingHeartbeat { holder_id: 1 });
    }
    let now = rig.next_state_ns();
    let reading = Wrench::new(Vector3::new(0.0, 0.0, -180.0), Vector3::zeros());
    let mut sensor = rig.sensor.lock().unwrap();
    sensor.push(now, 0, reading, 0);
    sensor.poll_delay = delay;
    drop(sensor);
    rig.cell.cycle();
}

fn send(rig: &mut ScriptedRig, command: CellCommand) {
    let handle = rig.handle.clone();
    let pending = handle.submit(command).unwrap();
    cycle(rig, 1, Duration::ZERO);
    pending.try_answer().expect("answered").expect("accepted");
}

#[test]
fn consecutive_late_cycles_latch_a_protective_stop_in_motion_only() {
    let mut rig = ScriptedRig::new(START, |c| {
        c.timing.compute_budget_fraction = 1.0;
        c.timing.overrun_stop_cycles = 5;
    });
    for i in 0..3 {
        cycle(&mut rig, i, Duration::ZERO);
    }
    // Idle: late cycles are counted, nothing latches.
    for i in 0..8 {
        cycle(&mut rig, i, LATE);
    }
    let s = rig.handle.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert!(s.counters.late_cycles >= 8, "{:?}", s.counters);
    // Automatic motion (a calibration pose 10 cm up).
    send(
        &mut rig,
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: 18.0,
            }),
            payload: None,
        },
    );
    send(&mut rig, CellCommand::AcquireEnable { holder_id: 1 });
    let model = crate::control_support::kr300();
    let goal = Translation3::new(0.0, 0.0, 0.1) * model.base_from_flange(&START);
    let goal = model.inverse(&goal, &START).unwrap();
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![goal, START, goal],
        },
    );
    for i in 0..50 {
        cycle(&mut rig, i, Duration::ZERO);
    }
    assert!(!rig.handle.snapshot().commanded_twist_in_base.is_zero());
    // Four late, one on time, four late: the count restarts, no stop.
    for i in 0..9 {
        cycle(&mut rig, i, if i == 4 { Duration::ZERO } else { LATE });
    }
    assert!(matches!(
        rig.handle.snapshot().mode,
        CellMode::Calibrating { .. }
    ));
    // The fifth late cycle in a row latches, with the cause.
    cycle(&mut rig, 9, LATE);
    let s = rig.handle.snapshot();
    let CellMode::ProtectiveStop {
        cause:
            StopCause::Overrun {
                consecutive,
                budget_us,
                last_us,
            },
    } = s.mode
    else {
        panic!("{:?}", s.mode);
    };
    assert_eq!(consecutive, 5);
    assert!((budget_us - 4000.0).abs() < 1e-6);
    assert!(last_us > budget_us);
    let exit = s.last_exit.expect("recorded");
    assert_eq!(exit.from, SequenceMode::Calibrating);
    assert!(matches!(
        exit.cause,
        ExitCause::ProtectiveStop {
            cause: StopCause::Overrun { .. }
        }
    ));
    // Latched: the arm holds and on-time cycles do not clear it.
    let held = s.commanded_joints_rad.unwrap();
    for i in 0..20 {
        cycle(&mut rig, i, Duration::ZERO);
    }
    let s = rig.handle.snapshot();
    assert!(matches!(s.mode, CellMode::ProtectiveStop { .. }));
    assert_eq!(s.commanded_joints_rad.unwrap(), held);
}
