//! Space limits on every emitted command (HG-4): the workspace box and keep-out volumes stop
//! motion at their boundary, joint limits (with margin) likewise, and motion that goes back
//! towards the allowed space is still allowed. Automatic motion towards a pose (calibration) on
//! the scripted robot drives the TCP against each boundary.

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{
    BoxInBase, CalibrationStage, CellCommand, CellConfig, CellMode, DeclaredLoad, ExitCause,
    LimitHit, RefusalCode, SequenceMode,
};
use featherlift_cell::driver::RobotCommand;
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::{Translation3, Vector3};

/// The fixture the scripted sensor carries (and the cell is told of).
const FIXTURE_KG: f64 = 18.0;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];

/// Runs `n` cycles with fresh samples and the enabling alive; returns the commanded joints.
fn run(rig: &mut ScriptedRig, n: usize) -> Vec<JointPositions> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i % 10 == 0 {
            let _ = rig
                .handle
                .submit(CellCommand::EnablingHeartbeat { holder_id: 1 });
        }
        let now = rig.next_state_ns();
        let reading = rig.load_reading(FIXTURE_KG);
        rig.sensor.lock().unwrap().push(now, 0, reading, 0);
        rig.cell.cycle();
        if let Some(RobotCommand::JointTarget(q)) = rig.robot.lock().unwrap().last_command {
            out.push(q);
        }
    }
    out
}

fn send(rig: &mut ScriptedRig, command: CellCommand) {
    let handle = rig.handle.clone();
    let pending = handle.submit(command).unwrap();
    run(rig, 1);
    pending.try_answer().expect("answered").expect("accepted");
}

/// A rig moving automatically towards the start pose shifted by `shift_m` (base frame).
fn moving_towards(
    shift_m: Vector3<f64>,
    adjust: impl FnOnce(&mut CellConfig, f64),
) -> (ScriptedRig, f64) {
    let model = crate::control_support::kr300();
    let start_z = model.base_from_flange(&START).translation.z;
    let mut rig = ScriptedRig::new(START, |c| adjust(c, start_z));
    run(&mut rig, 3);
    send(
        &mut rig,
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: FIXTURE_KG,
            }),
            payload: None,
        },
    );
    send(&mut rig, CellCommand::AcquireEnable { holder_id: 1 });
    let goal = Translation3::from(shift_m) * model.base_from_flange(&START);
    let goal_joints = model.inverse(&goal, &START).unwrap();
    let poses = vec![goal_joints, START, goal_joints];
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses,
        },
    );
    (rig, start_z)
}

fn z_of(rig: &ScriptedRig, q: &JointPositions) -> f64 {
    rig.model.base_from_flange(q).translation.z
}

#[test]
fn the_workspace_box_stops_the_tcp_at_its_boundary() {
    let (mut rig, start_z) = moving_towards(Vector3::new(0.0, 0.0, 0.10), |c, z| {
        c.space.workspace.max_m.z = z + 0.03
    });
    let commands = run(&mut rig, 1500);
    let top = commands
        .iter()
        .map(|q| z_of(&rig, q))
        .fold(f64::MIN, f64::max);
    assert!(
        top <= start_z + 0.03 + 1e-9,
        "TCP went to {top}, box top {}",
        start_z + 0.03
    );
    assert!(top >= start_z + 0.02, "stopped early at {top}");
    assert!(
        !rig.handle.snapshot().supervisor.within_limits
            || rig.handle.snapshot().commanded_twist_in_base.is_zero()
    );
}

#[test]
fn outside_the_box_only_motion_back_inside_is_allowed() {
    // The TCP starts 2 cm above the box: up is refused, down is allowed.
    let (mut rig, start_z) = moving_towards(Vector3::new(0.0, 0.0, 0.10), |c, z| {
        c.space.workspace.max_m.z = z - 0.02
    });
    let up = run(&mut rig, 300);
    assert!(
        up.iter().all(|q| z_of(&rig, q) <= start_z + 1e-9),
        "moved further out"
    );
    let (mut rig, start_z) = moving_towards(Vector3::new(0.0, 0.0, -0.10), |c, z| {
        c.space.workspace.max_m.z = z - 0.02
    });
    let down = run(&mut rig, 1500);
    let lowest = down.iter().map(|q| z_of(&rig, q)).fold(f64::MAX, f64::min);
    assert!(
        lowest < start_z - 0.05,
        "did not move back inside: lowest {lowest}"
    );
}

#[test]
fn a_keep_out_volume_is_never_entered() {
    let (mut rig, start_z) = moving_towards(Vector3::new(0.0, 0.0, 0.10), |c, z| {
        let p = c.kinematics.base_from_flange(&START).translation.vector;
        let zone = BoxInBase {
            min_m: Vector3::new(p.x - 0.5, p.y - 0.5, z + 0.04),
            max_m: Vector3::new(p.x + 0.5, p.y + 0.5, z + 0.5),
        };
        assert!(c.space.add_keep_out(zone));
    });
    let commands = run(&mut rig, 1500);
    let top = commands
        .iter()
        .map(|q| z_of(&rig, q))
        .fold(f64::MIN, f64::max);
    assert!(top < start_z + 0.04, "entered the keep-out volume: {top}");
    assert!(top > start_z + 0.03, "stopped early at {top}");
}

#[test]
fn a_calibration_pose_beyond_the_joint_limits_with_margin_is_refused() {
    let model = crate::control_support::kr300();
    let goal = Translation3::new(0.0, 0.0, 0.10) * model.base_from_flange(&START);
    let goal_joints = model.inverse(&goal, &START).unwrap();
    let axis = (0..6)
        .max_by(|&a, &b| {
            (goal_joints[a] - START[a])
                .abs()
                .total_cmp(&(goal_joints[b] - START[b]).abs())
        })
        .unwrap();
    let margin = 2f64.to_radians();
    // The limit sits 1 degree beyond the goal: inside the limit, but not inside the margin.
    let limit = goal_joints[axis] + 1f64.to_radians() * (goal_joints[axis] - START[axis]).signum();
    let mut rig = ScriptedRig::new(START, |c| {
        if goal_joints[axis] > START[axis] {
            c.space.joint_max_rad[axis] = limit
        } else {
            c.space.joint_min_rad[axis] = limit
        }
        assert!(c.space.joint_margin_rad == margin);
    });
    run(&mut rig, 3);
    send(
        &mut rig,
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: FIXTURE_KG,
            }),
            payload: None,
        },
    );
    let handle = rig.handle.clone();
    let pending = handle
        .submit(CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![START, goal_joints, START],
        })
        .unwrap();
    run(&mut rig, 1);
    let refusal = pending.try_answer().unwrap().unwrap_err();
    assert_eq!(
        refusal.code,
        featherlift_cell::control::RefusalCode::InvalidArgument
    );
    assert!(refusal.message.contains("pose 1"), "{}", refusal.message);
}

fn condition(rig: &ScriptedRig, q: &JointPositions) -> f64 {
    let sv = rig.model.jacobian(q).singular_values();
    sv.max() / sv.min()
}

#[test]
fn a_calibration_pose_in_the_singularity_hold_band_is_refused_at_start() {
    let mut rig = ScriptedRig::new(START, |_| {});
    run(&mut rig, 3);
    send(
        &mut rig,
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: FIXTURE_KG,
            }),
            payload: None,
        },
    );
    // A5 = 0.6 deg: the wrist almost stretched, condition number far above the hold threshold.
    let mut singular = START;
    singular[4] = 0.6f64.to_radians();
    let handle = rig.handle.clone();
    let pending = handle
        .submit(CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![START, singular, START],
        })
        .unwrap();
    run(&mut rig, 1);
    let refusal = pending.try_answer().expect("answered").unwrap_err();
    assert_eq!(refusal.code, RefusalCode::InvalidArgument);
    assert!(
        refusal.message.contains("pose 1") && refusal.message.contains("singularity"),
        "{}",
        refusal.message
    );
    assert_eq!(rig.handle.snapshot().mode, CellMode::Idle);
}

#[test]
fn near_the_wrist_singularity_the_arm_slows_down_then_holds_and_the_pose_times_out() {
    let mut rig = ScriptedRig::new(START, |c| {
        c.space.singularity_slow_condition = 40.0;
        c.space.singularity_hold_condition = 80.0;
        c.supervision.calibration_pose_timeout_s = 20.0;
    });
    run(&mut rig, 3);
    send(
        &mut rig,
        CellCommand::SetLoads {
            fixture: Some(DeclaredLoad {
                id: 1,
                mass_kg: FIXTURE_KG,
            }),
            payload: None,
        },
    );
    send(&mut rig, CellCommand::AcquireEnable { holder_id: 1 });
    // A pose beyond the stretched wrist (A5 = -10 deg, itself well conditioned): the way there
    // crosses A5 = 0, where the singularity hold stops the arm.
    let mut goal = START;
    goal[4] = (-10f64).to_radians();
    assert!(condition(&rig, &goal) < 40.0);
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![goal, START, goal],
        },
    );
    let commands = run(&mut rig, 4000);
    let kappas: Vec<f64> = commands.iter().map(|q| condition(&rig, q)).collect();
    assert!(
        kappas.iter().all(|k| *k < 80.0),
        "reached condition {}",
        kappas.iter().cloned().fold(0.0, f64::max)
    );
    let last = commands.last().unwrap();
    assert!(
        last[4] > 1e-3,
        "went through the singularity: A5 {}",
        last[4]
    );
    assert!(
        kappas.last().unwrap() > &40.0,
        "held before the slow-down zone: {}",
        kappas.last().unwrap()
    );
    // The step size shrank in the slow-down zone.
    let step = |i: usize| (commands[i + 1][4] - commands[i][4]).abs();
    let fast = (0..commands.len() - 1)
        .filter(|&i| kappas[i] < 20.0)
        .map(step)
        .fold(0.0, f64::max);
    let near: Vec<usize> = (0..commands.len() - 1)
        .filter(|&i| kappas[i] > 70.0 && step(i) > 0.0)
        .collect();
    assert!(!near.is_empty(), "never moved close to the hold threshold");
    let slow = near.iter().map(|&i| step(i)).fold(0.0, f64::max);
    assert!(
        slow < 0.5 * fast,
        "A5 steps: {fast} outside, {slow} near the singularity"
    );
    // Still calibrating (the hold is not a freeze yet), then the per-pose time runs out: the run
    // is abandoned with its cause and the arm keeps holding where it is.
    assert!(matches!(
        rig.handle.snapshot().mode,
        CellMode::Calibrating { .. }
    ));
    let more = run(&mut rig, 1500);
    let s = rig.handle.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    let exit = s.last_exit.expect("the end of the run is recorded");
    assert_eq!(exit.from, SequenceMode::Calibrating);
    match exit.cause {
        ExitCause::PoseTimeout {
            pose_index,
            limit_s,
            distance_m,
            angle_rad,
            held_by,
        } => {
            assert_eq!(pose_index, 0);
            assert_eq!(limit_s, 20.0);
            assert!(
                distance_m > 0.01 || angle_rad > 0.01,
                "{distance_m} m, {angle_rad} rad to go"
            );
            assert!(
                matches!(held_by, Some(LimitHit::Singularity { .. })),
                "{held_by:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(s.calibration_failure.is_some() && s.pending_calibration.is_none());
    let held = *more.last().unwrap();
    let after = run(&mut rig, 100);
    assert!(after.iter().all(|q| *q == held), "moved after the abort");
}
