//! The calibration planner on the KR 300 R2500 ultra model (numbers of
//! `config/robots/kr300_r2500_ultra.toml`): from a working pose, 12 reachable poses within joint
//! limits whose calibration recovers the 100 kg panel.

use crate::common::kr300::kr300;
use crate::common::{Omega191, options};
use featherlift_core::calibration::fit_joint;
use featherlift_core::planning::{CalibrationPlanner, PlannerSettings, score_pose_set};
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::{Isometry3, Vector3};

#[test]
fn twelve_planned_kr300_poses_calibrate_the_panel() {
    let arm = kr300();
    assert_eq!(arm.validate(), Ok(()));
    let deg = |v: [f64; 6]| -> JointPositions { v.map(f64::to_radians) };
    let start = deg([0.0, -80.0, 100.0, 0.0, 60.0, 0.0]);
    // The sensor sits on the flange; the panel's centre 0.3 m out is the pivot, so it stays put.
    let settings = PlannerSettings {
        pivot_in_flange: Vector3::new(0.0, 0.0, 0.3),
        ..PlannerSettings::default()
    };
    let planner =
        CalibrationPlanner::new(&arm, Isometry3::identity(), -Vector3::z_axis(), settings)
            .unwrap_or_else(|e| panic!("{e}"));
    let plan = planner
        .propose(&start, 12)
        .unwrap_or_else(|e| panic!("{e}"));
    let orientations: Vec<_> = plan.iter().map(|p| p.base_from_sensor).collect();
    let pivot_at_start = plan[0].base_from_flange * nalgebra::Point3::new(0.0, 0.0, 0.3);
    for p in &plan {
        assert!(arm.within_limits(&p.joints), "{:?}", p.joints);
        // The reported flange pose is the arm's forward kinematics of the reported joints.
        let fk = arm.base_from_flange(&p.joints);
        assert!((fk.translation.vector - p.base_from_flange.translation.vector).norm() < 1e-6);
        // The pivot (panel centre) did not move.
        let pivot = p.base_from_flange * nalgebra::Point3::new(0.0, 0.0, 0.3);
        assert!(
            (pivot - pivot_at_start).norm() < 1e-6,
            "pivot moved by {}",
            (pivot - pivot_at_start).norm()
        );
    }
    let score = score_pose_set(&orientations, &-Vector3::z_axis());
    assert!(
        score.condition_number < 50.0 && score.direction_spread.plane > 0.2,
        "{score:?}"
    );
    let mut sensor = Omega191::new(81, 40.0).with_payload(100.0, 0.5);
    let r = fit_joint(&sensor.samples(&orientations), &options()).unwrap_or_else(|e| panic!("{e}"));
    assert!((r.mass_kg - 140.0).abs() < 0.05, "{}", r.mass_kg);
    assert!((r.com_in_sensor - sensor.total().com_in_sensor).norm() < 1e-3);
    assert!(r.verdict.accepted, "{}", r.verdict.summary);
}
