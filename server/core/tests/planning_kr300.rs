//! The calibration planner on the KR 300 R2500 ultra model (numbers of
//! `config/robots/kr300_r2500_ultra.toml`): from a working pose, 12 reachable poses within joint
//! limits whose calibration recovers the 100 kg panel.

mod common;

use common::{Omega191, options};
use featherlift_core::calibration::fit_joint;
use featherlift_core::kinematics::{ArmGeometry, JointSpec, RobotModel};
use featherlift_core::planning::{CalibrationPlanner, PlannerSettings, score_pose_set};
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::{Isometry3, Vector3};

fn joint(
    name: &str,
    min_deg: f64,
    max_deg: f64,
    speed_deg: f64,
    accel: f64,
    sign: f64,
    offset_deg: f64,
) -> JointSpec {
    JointSpec {
        name: name.to_string(),
        min_rad: min_deg.to_radians(),
        max_rad: max_deg.to_radians(),
        max_speed_rad_per_s: speed_deg.to_radians(),
        max_accel_rad_per_s2: accel,
        geometry_sign: sign,
        geometry_offset_rad: offset_deg.to_radians(),
        kuka_sign: 1.0,
        kuka_offset_rad: 0.0,
    }
}

fn kr300() -> RobotModel {
    RobotModel {
        name: "KUKA KR 300 R2500 ultra".into(),
        geometry: ArmGeometry {
            shoulder_height_m: 0.675,
            shoulder_offset_m: 0.350,
            upper_arm_m: 1.150,
            elbow_offset_m: -0.041,
            forearm_m: 1.000,
            flange_m: 0.240,
        },
        joints: [
            joint("A1", -185.0, 185.0, 105.0, 1.60, -1.0, 0.0),
            joint("A2", -140.0, -5.0, 101.0, 1.18, 1.0, 90.0),
            joint("A3", -120.0, 168.0, 107.0, 1.25, 1.0, 0.0),
            joint("A4", -350.0, 350.0, 136.0, 5.27, -1.0, 0.0),
            joint("A5", -122.5, 122.5, 129.0, 5.02, 1.0, 0.0),
            joint("A6", -350.0, 350.0, 206.0, 5.14, -1.0, 0.0),
        ],
        wrist_singularity_rad: 1f64.to_radians(),
        unverified: vec![],
    }
}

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
