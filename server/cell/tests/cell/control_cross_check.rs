//! The robot state against the model, every cycle: a reported flange pose (RIst) that is not the
//! model's forward kinematics of the reported joints refuses to arm, naming the difference and
//! its likely cause; joints outside the model's limits are a fault.

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{CellCommand, CellMode, FaultCause, RefusalCode};
use featherlift_core::Kinematics;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

const START: [f64; 6] = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];

fn run(rig: &mut ScriptedRig, n: usize) {
    for _ in 0..n {
        let now = rig.next_state_ns();
        let reading = rig.load_reading(0.0);
        rig.sensor.lock().unwrap().push(now, 0, reading, 0);
        rig.cell.cycle();
    }
}

fn arm(rig: &mut ScriptedRig) -> Result<(), featherlift_cell::control::Refusal> {
    let handle = rig.handle.clone();
    let pending = handle
        .submit(CellCommand::AcquireEnable { holder_id: 1 })
        .unwrap();
    run(rig, 1);
    pending.try_answer().expect("answered").map(|_| ())
}

fn report(rig: &ScriptedRig, pose: Isometry3<f64>) {
    rig.robot.lock().unwrap().reported_pose = Some(pose);
}

#[test]
fn a_reported_pose_that_is_not_the_models_refuses_to_arm_and_names_the_cause() {
    let mut rig = ScriptedRig::new(START, |_| {});
    let fk = rig.model.base_from_flange(&START);
    let turn_90 = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let cases = [
        (
            fk * Isometry3::from_parts(Default::default(), turn_90),
            "frame convention",
        ),
        (Translation3::new(0.004, 0.0, 0.0) * fk, "robot geometry"),
        (
            Isometry3::new(Vector3::new(0.03, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.05)) * fk,
            "$TOOL or $BASE",
        ),
    ];
    for (pose, cause) in cases {
        report(&rig, pose);
        run(&mut rig, 3);
        let refusal = arm(&mut rig).unwrap_err();
        assert_eq!(refusal.code, RefusalCode::KinematicMismatch);
        assert!(refusal.message.contains(cause), "{}", refusal.message);
        assert_eq!(rig.handle.snapshot().enabling_holder, None);
    }
    // Within 1 mm / 0.1 deg the same arm arms.
    report(&rig, Translation3::new(0.0005, 0.0, 0.0) * fk);
    run(&mut rig, 3);
    arm(&mut rig).expect("a pose within the tolerance arms");
}

#[test]
fn joints_outside_the_models_limits_are_a_fault_not_within_limits() {
    // A2 = 0 deg, the model's range is -140..-5 deg.
    let mut start = START;
    start[1] = 0.0;
    let mut rig = ScriptedRig::new(start, |_| {});
    run(&mut rig, 3);
    let s = rig.handle.snapshot();
    let CellMode::Fault {
        cause:
            FaultCause::JointOutsideLimits {
                axis,
                value_deg,
                min_deg,
                max_deg,
            },
    } = s.mode
    else {
        panic!("{:?}", s.mode);
    };
    assert_eq!(axis, 2);
    assert!(
        value_deg.abs() < 1e-9 && value_deg > min_deg && value_deg > max_deg,
        "{s:?}"
    );
    assert_eq!(arm(&mut rig).unwrap_err().code, RefusalCode::StopLatched);
}
