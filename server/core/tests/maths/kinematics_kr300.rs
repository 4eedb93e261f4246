//! Kinematics tests against poses computed by hand from the description's URDF-derived geometry
//! (`config/robots/kr300_r2500_ultra.toml`), round trips, finite differences and limits, on the
//! KR 300 R2500 ultra model.

use crate::common::kr300::{deg, kr300};
use featherlift_core::kinematics::*;
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_joints(model: &RobotModel, rng: &mut ChaCha8Rng) -> JointPositions {
    std::array::from_fn(|i| rng.random_range(model.joints[i].min_rad..model.joints[i].max_rad))
}

fn pose_error(a: &nalgebra::Isometry3<f64>, b: &nalgebra::Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    (dp, dr)
}

#[test]
fn model_is_valid() {
    kr300().validate().unwrap();
    let mut bad = kr300();
    bad.joints[2].max_speed_rad_per_s = f64::NAN;
    assert!(matches!(
        bad.validate(),
        Err(RobotModelError::NonFinite { .. })
    ));
    let mut bad = kr300();
    bad.joints[1].min_rad = bad.joints[1].max_rad;
    assert!(matches!(
        bad.validate(),
        Err(RobotModelError::OutOfRange { .. })
    ));
}

#[test]
fn zero_pose_matches_urdf_table() {
    let f = kr300().chain_frames(&[0.0; 6]);
    let close = |p: Point3<f64>, x: f64, y: f64, z: f64| (p - Point3::new(x, y, z)).norm() < 1e-12;
    assert!(close(f.axis_points[1], 0.350, 0.0, 0.675));
    assert!(close(f.axis_points[2], 1.500, 0.0, 0.675));
    assert!(close(f.axis_points[3], 2.500, 0.0, 0.634));
    assert!(close(
        Point3::from(f.base_from_flange.translation.vector),
        2.740,
        0.0,
        0.634
    ));
    let expected = [
        -Vector3::z(),
        Vector3::y(),
        Vector3::y(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::x(),
    ];
    for (axis, want) in f.axis_directions.iter().zip(expected) {
        assert!((axis - want).norm() < 1e-12, "{axis:?} vs {want:?}");
    }
    // tool0 / $FLANGE: z out of the flange (+X of base), x down.
    let r = f.base_from_flange.rotation;
    assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-12);
    assert!((r * Vector3::x() + Vector3::z()).norm() < 1e-12);
}

#[test]
fn home_pose_is_upright_arm_with_horizontal_forearm() {
    // KUKA HOME {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}: wrist centre at a1 + d4, d1 + a2 + a3.
    let q = [0.0, deg(-90.0), deg(90.0), 0.0, 0.0, 0.0];
    let f = kr300().chain_frames(&q);
    assert!((f.axis_points[3] - Point3::new(1.350, 0.0, 1.825 - 0.041)).norm() < 1e-12);
}

#[test]
fn fk_ik_round_trip_over_the_workspace() {
    let model = kr300();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut worst_joint, mut worst_pose, mut singular) = (0.0f64, 0.0f64, 0);
    for _ in 0..20_000 {
        let q = random_joints(&model, &mut rng);
        let pose = model.base_from_flange(&q);
        // Started at the original joints, the nearest solution is the original joints.
        match model.inverse(&pose, &q) {
            Ok(sol) => {
                assert!(model.within_limits(&sol));
                let (dp, dr) = pose_error(&model.base_from_flange(&sol), &pose);
                worst_pose = worst_pose.max(dp).max(dr);
                let dq = (0..6).map(|i| (sol[i] - q[i]).abs()).fold(0.0, f64::max);
                worst_joint = worst_joint.max(dq);
            }
            Err(KinematicsError::Singular {
                which: "wrist",
                measure,
            }) => {
                assert!(measure < deg(1.0).sin() + 1e-12);
                assert!(
                    q[4].sin().abs() < deg(1.0).sin() + 1e-9,
                    "A5 = {}",
                    q[4].to_degrees()
                );
                singular += 1;
            }
            Err(e) => panic!("q = {q:?}: {e}"),
        }
    }
    println!(
        "round trip: worst joint error {worst_joint:.2e} rad, worst pose error {worst_pose:.2e}, {singular} wrist-singular poses reported"
    );
    assert!(worst_joint < 1e-9, "worst joint error {worst_joint}");
    assert!(worst_pose < 1e-9, "worst pose error {worst_pose}");
}

#[test]
fn ik_from_far_start_still_reaches_the_pose() {
    let model = kr300();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..5_000 {
        let q = random_joints(&model, &mut rng);
        let near = random_joints(&model, &mut rng);
        let pose = model.base_from_flange(&q);
        match model.inverse(&pose, &near) {
            Ok(sol) => {
                assert!(model.within_limits(&sol), "{sol:?}");
                let (dp, dr) = pose_error(&model.base_from_flange(&sol), &pose);
                assert!(dp < 1e-9 && dr < 1e-9, "pose error {dp} m {dr} rad");
                let cost = |x: &JointPositions| {
                    (0..6)
                        .map(|i| ((x[i] - near[i]) / model.joints[i].max_speed_rad_per_s).powi(2))
                        .sum::<f64>()
                };
                // The chosen solution is never farther than the original joints.
                assert!(cost(&sol) <= cost(&q) + 1e-9);
            }
            Err(KinematicsError::Singular { .. }) => {}
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn wrist_singularity_is_reported_with_its_measure() {
    let model = kr300();
    for a5_deg in [20.0, 5.0, 1.5, 1.01, 0.99, 0.5, 1e-3, 0.0, -0.5, -2.0] {
        let q = [0.3, deg(-80.0), deg(100.0), 0.4, deg(a5_deg), -0.2];
        let pose = model.base_from_flange(&q);
        let (sol, measure) = model.inverse_with_wrist_measure(&pose, &q).unwrap();
        let (dp, dr) = pose_error(&model.base_from_flange(&sol), &pose);
        println!(
            "A5 = {a5_deg:>6} deg: |sin A5| {measure:.3e}, pose error {dp:.1e} m {dr:.1e} rad, condition {:.1}",
            model.condition_number(&sol)
        );
        assert!(dp < 1e-9 && dr < 1e-9);
        let result = model.inverse(&pose, &q);
        if a5_deg.abs() < 1.0 {
            assert!(
                matches!(
                    result,
                    Err(KinematicsError::Singular { which: "wrist", .. })
                ),
                "{result:?}"
            );
        } else {
            let sol = result.unwrap();
            assert!(
                (0..6).all(|i| (sol[i] - q[i]).abs() < 1e-7),
                "{sol:?} vs {q:?}"
            );
        }
    }
    let stretched = [0.3, deg(-80.0), deg(100.0), 0.4, 0.0, -0.2];
    assert!(model.manipulability(&stretched) < 1e-12);
    assert!(model.condition_number(&stretched) > 1e12);
}

#[test]
fn jacobian_matches_finite_differences() {
    let model = kr300();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let h = 1e-6;
    for _ in 0..500 {
        let q = random_joints(&model, &mut rng);
        let jac = model.jacobian(&q);
        for i in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let (fp, fm) = (model.base_from_flange(&qp), model.base_from_flange(&qm));
            let v = (fp.translation.vector - fm.translation.vector) / (2.0 * h);
            let w = (fp.rotation * fm.rotation.inverse()).scaled_axis() / (2.0 * h);
            let col = jac.column(i);
            assert!(
                (col.fixed_rows::<3>(0) - v).norm() < 1e-6,
                "joint {i} linear"
            );
            assert!(
                (col.fixed_rows::<3>(3) - w).norm() < 1e-6,
                "joint {i} angular"
            );
        }
    }
}

#[test]
fn limits_are_respected_and_reported() {
    let model = kr300();
    // A2 = -2 deg is outside -140..-5: the arm pose exists, but no in-limit solution reaches it.
    let q = [0.0, deg(-2.0), deg(30.0), 0.0, deg(40.0), 0.0];
    assert!(!model.within_limits(&q));
    let pose = model.base_from_flange(&q);
    match model.inverse(&pose, &q) {
        Err(KinematicsError::JointLimits { joint, excess_deg }) => {
            println!("closest violates A{joint} by {excess_deg:.2} deg");
            assert!(excess_deg > 0.0);
        }
        other => panic!("expected a limit error, got {other:?}"),
    }
    let far = nalgebra::Isometry3::translation(4.0, 0.0, 1.0);
    assert!(matches!(
        model.inverse(&far, &[0.0; 6]),
        Err(KinematicsError::OutOfReach { .. })
    ));
    let nan = nalgebra::Isometry3::translation(f64::NAN, 0.0, 1.0);
    assert!(matches!(
        model.inverse(&nan, &[0.0; 6]),
        Err(KinematicsError::NonFinite { .. })
    ));
    let margins = model.limit_margins(&[0.0, deg(-90.0), deg(90.0), 0.0, deg(120.0), 0.0]);
    assert_eq!(margins.min_joint, 4);
    assert!((margins.min_rad - deg(2.5)).abs() < 1e-12);
}

#[test]
fn kuka_mapping_round_trips() {
    let mut model = kr300();
    model.joints[0].kuka_sign = -1.0;
    model.joints[1].kuka_offset_rad = 0.1;
    let q = [0.1, -1.2, 1.3, 0.4, -0.5, 0.6];
    let back = model.model_from_kuka(&model.kuka_from_model(&q));
    assert!((0..6).all(|i| (back[i] - q[i]).abs() < 1e-15));
    let back = model.model_from_geometric(&model.geometric_from_model(&q));
    assert!((0..6).all(|i| (back[i] - q[i]).abs() < 1e-15));
}
