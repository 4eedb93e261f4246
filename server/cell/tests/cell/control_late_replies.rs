//! Late robot replies (RT-3) on the real cell loop: the scripted robot drops every 7th reply
//! (HOLDON: it keeps the last on-time target and counts the late reply, like RSI `Delay`) while
//! the cell drives a calibration move. The robot must never be made to move more than one of the
//! cell's own steps in a cycle: after a dropped reply the cell steps from what the robot holds,
//! it does not catch up.

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{CalibrationStage, CellCommand, CellMode, DeclaredLoad};
use featherlift_cell::driver::RobotCommand;
use featherlift_core::{JointPositions, Wrench};
use nalgebra::Vector3;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];
const HOLDER: u64 = 3;

fn largest_joint_step(a: &JointPositions, b: &JointPositions) -> f64 {
    (0..6).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

fn cycle(rig: &mut ScriptedRig, command: Option<CellCommand>) {
    let now = rig.next_state_ns();
    let reading = Wrench::new(Vector3::new(3.0, -2.0, -250.0), Vector3::new(1.0, 0.5, 0.0));
    rig.sensor.lock().unwrap().push(now, 0, reading, 0);
    let pending = command.map(|c| rig.handle.submit(c).unwrap());
    rig.cell.cycle();
    if let Some(p) = pending {
        p.try_answer().unwrap().unwrap();
    }
}

#[test]
fn after_a_late_reply_the_robot_moves_one_step_not_a_catch_up() {
    let mut rig = ScriptedRig::new(START, |_| {});
    rig.robot.lock().unwrap().late_reply_count = Some(0);
    cycle(&mut rig, None);
    let setup = [
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: 18.0,
            }),
            payload: None,
        },
        CellCommand::AcquireEnable { holder_id: HOLDER },
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![
                [0.6, -1.2, 1.6, 0.7, 0.9, 0.8],
                [-0.6, -1.5, 1.9, -0.7, 1.4, -0.8],
                [0.3, -1.3, 1.7, 0.5, 1.0, 1.2],
            ],
        },
    ];
    for command in setup {
        cycle(&mut rig, Some(command));
    }
    let (mut on_time_step, mut applied_step) = (0.0f64, 0.0f64);
    let mut previous: Option<(JointPositions, JointPositions, bool)> = None;
    for k in 0..600 {
        let beat = (k % 25 == 0).then_some(CellCommand::EnablingHeartbeat { holder_id: HOLDER });
        let late = k % 7 == 3;
        rig.robot.lock().unwrap().late_replies = u32::from(late);
        cycle(&mut rig, beat);
        let s = rig.robot.lock().unwrap();
        let Some(RobotCommand::JointTarget(command)) = s.last_command else {
            panic!("{:?}", s.last_command);
        };
        if let Some((prev_applied, prev_command, prev_late)) = previous {
            applied_step = applied_step.max(largest_joint_step(&s.joints, &prev_applied));
            if !late && !prev_late {
                on_time_step = on_time_step.max(largest_joint_step(&command, &prev_command));
            }
        }
        previous = Some((s.joints, command, late));
    }
    let snapshot = rig.handle.snapshot();
    assert!(
        matches!(snapshot.mode, CellMode::Calibrating { .. }),
        "{:?}",
        snapshot.mode
    );
    let moved = largest_joint_step(&rig.robot.lock().unwrap().joints, &START);
    eprintln!(
        "largest applied step {applied_step:.6} rad, cell step {on_time_step:.6} rad, moved {moved:.3} rad, {} rebases",
        snapshot.counters.late_reply_rebases
    );
    assert!(moved > 0.05, "the arm moved: {moved} rad");
    assert!(on_time_step > 1e-5, "the cell was stepping");
    assert!(
        applied_step <= on_time_step * 1.05,
        "the robot was made to move {applied_step} rad in one cycle, the cell's step is {on_time_step} rad"
    );
    assert!(snapshot.counters.late_reply_rebases > 50);
}
