//! Calibration against synthetic ground truth: an Omega191-like sensor with a known offset,
//! fixture and payload, read at random and at realistic tilted orientations.

use crate::common::{Omega191, options, random_rotations, sensor_from_tool, tilt_set};
use featherlift_core::calibration::{
    CalibrationMethod, RejectReason, assess, fit_joint, fit_sequential,
};
use featherlift_core::external::external_wrench_in_tool;
use featherlift_core::gravity::Mounting;
use featherlift_core::{Thresholds, Wrench};
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn joint_fit_recovers_offset_mass_and_com_for_both_paper_payloads() {
    for (seed, fixture_kg, payload_kg) in [(1, 15.0, 46.0), (2, 40.0, 100.0), (3, 25.0, 100.0)] {
        let mut sensor = Omega191::new(seed, fixture_kg).with_payload(payload_kg, 0.5);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        for orientations in [tilt_set(12), random_rotations(&mut rng, 12)] {
            let samples = sensor.samples(&orientations);
            let r = fit_joint(&samples, &options()).unwrap_or_else(|e| panic!("{e}"));
            let truth = sensor.total();
            let mass_err = (r.mass_kg - truth.mass_kg).abs();
            let com_err = (r.com_in_sensor - truth.com_in_sensor).norm();
            let off = r.offset_in_sensor - sensor.offset;
            assert!(mass_err < 0.05, "seed {seed}: mass error {mass_err} kg");
            assert!(com_err < 1e-3, "seed {seed}: COM error {com_err} m");
            assert!(
                off.force.norm() < 0.3 && off.torque.norm() < 0.1,
                "seed {seed}: offset error {off:?}"
            );
            // Standard errors are honest: the true error is within 4 of them.
            let se = r.standard_errors;
            assert!(
                mass_err < 4.0 * se.mass_kg + 1e-6,
                "mass error {mass_err} vs se {}",
                se.mass_kg
            );
            for i in 0..3 {
                let e = (r.com_in_sensor[i] - truth.com_in_sensor[i]).abs();
                assert!(
                    e < 4.0 * se.com_in_sensor_m[i] + 1e-6,
                    "COM[{i}] error {e} vs se {}",
                    se.com_in_sensor_m[i]
                );
            }
            // The tool-frame COM is the sensor-frame COM through eq. 7.
            let expected_tool = sensor_from_tool()
                .inverse_transform_point(&r.com_in_sensor.into())
                .coords;
            assert!((r.com_in_tool - expected_tool).norm() < 1e-12);
            assert!(r.verdict.accepted, "{}", r.verdict.summary);
            assert!(r.quality.force_correlation > 0.999 && r.quality.torque_correlation > 0.99);
            assert!(r.quality.force_sigma_n < 0.2, "{}", r.quality.force_sigma_n);
            assert_eq!(r.quality.residuals.len(), 12);
            assert!(r.quality.condition_number.is_finite() && r.quality.condition_number < 100.0);
            assert_eq!(r.method, CalibrationMethod::Joint);
        }
    }
}

#[test]
fn joint_fit_estimates_a_tilted_base() {
    let mut sensor = Omega191::new(7, 30.0).with_payload(100.0, 0.5);
    let tilted = Mounting::Tilted {
        about_x_deg: 1.5,
        about_y_deg: -2.0,
    };
    sensor.down_in_base = tilted.down_in_base().unwrap_or_else(|e| panic!("{e}"));
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let samples = sensor.samples(&random_rotations(&mut rng, 12));
    // Assuming a level floor gives a visibly worse fit ...
    let level = fit_joint(&samples, &options()).unwrap_or_else(|e| panic!("{e}"));
    // ... estimating the direction recovers the tilt and the load.
    let mut o = options();
    o.estimate_gravity_direction = true;
    let r = fit_joint(&samples, &o).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.method, CalibrationMethod::JointWithGravityDirection);
    let angle = r.down_in_base.angle(&sensor.down_in_base);
    assert!(angle < 1e-3, "direction error {angle} rad");
    let true_tilt_deg = sensor.down_in_base.angle(&-Vector3::z_axis()).to_degrees();
    assert!((true_tilt_deg - 2.5).abs() < 0.01);
    assert!(
        (r.gravity_tilt_deg - true_tilt_deg).abs() < 0.05,
        "tilt {}",
        r.gravity_tilt_deg
    );
    assert!((r.mass_kg - sensor.total().mass_kg).abs() < 0.05);
    assert!((r.com_in_sensor - sensor.total().com_in_sensor).norm() < 1e-3);
    assert!(r.quality.force_sigma_n < level.quality.force_sigma_n / 10.0);
    assert!(
        r.standard_errors
            .down_in_base_rad
            .is_some_and(|se| se > 0.0 && se < 1e-3)
    );
}

#[test]
fn sequential_paper_method_recovers_fixture_and_payload() {
    let mut sensor = Omega191::new(11, 20.0).with_payload(46.0, 0.5);
    let payload = sensor.payload;
    let bare = {
        let mut bare_sensor = sensor.clone();
        bare_sensor.fixture.mass_kg = 0.0;
        bare_sensor.payload.mass_kg = 0.0;
        bare_sensor.averaged(&nalgebra::UnitQuaternion::identity(), &Wrench::ZERO, 256)
    };
    sensor.payload.mass_kg = 0.0;
    let fixture_samples = sensor.samples(&tilt_set(8));
    sensor.payload = payload;
    let payload_samples = sensor.samples(&tilt_set(12));
    let r = fit_sequential(&bare, &fixture_samples, &payload_samples, &options())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (r.fixture.mass_kg - 20.0).abs() < 0.05,
        "{}",
        r.fixture.mass_kg
    );
    assert!((r.fixture.com_in_sensor - sensor.fixture.com_in_sensor).norm() < 2e-3);
    assert!(
        (r.payload.mass_kg - 46.0).abs() < 0.05,
        "{}",
        r.payload.mass_kg
    );
    assert!((r.payload.com_in_sensor - payload.com_in_sensor).norm() < 1e-3);
    assert!((r.total.mass_kg - 66.0).abs() < 0.05);
    assert!((r.total.com_in_sensor - sensor.total().com_in_sensor).norm() < 1e-3);
    assert_eq!(r.total.method, CalibrationMethod::Sequential);
    assert!(r.total.verdict.accepted, "{}", r.total.verdict.summary);
    assert!(r.total.standard_errors.offset_force_n.is_none());
}

#[test]
fn a_noisy_sensor_fails_the_papers_criterion_with_the_reason() {
    let mut sensor = Omega191::new(21, 15.0).with_payload(46.0, 0.5);
    sensor.noise_steps = 40.0; // 20 N of noise per raw sample
    sensor.raw_per_pose = 1;
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let samples = sensor.samples(&random_rotations(&mut rng, 12));
    let r = fit_joint(&samples, &options()).unwrap_or_else(|e| panic!("{e}"));
    assert!(!r.verdict.accepted);
    assert!(
        r.verdict
            .reasons
            .iter()
            .any(|x| matches!(x, RejectReason::ForceSigmaHigh { max_n, .. } if *max_n == 5.0))
    );
    assert!(
        r.verdict.summary.starts_with("rejected: force sigma"),
        "{}",
        r.verdict.summary
    );
}

#[test]
fn the_fitted_model_removes_gravity_at_fresh_poses_and_keeps_the_hand() {
    let mut sensor = Omega191::new(31, 40.0).with_payload(100.0, 0.5);
    let samples = sensor.samples(&tilt_set(12));
    let r = fit_joint(&samples, &options()).unwrap_or_else(|e| panic!("{e}"));
    let model = r.compensation_model();
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    // A check on fresh poses passes.
    let fresh = sensor.samples(&random_rotations(&mut rng, 20));
    let check =
        assess(&model, &fresh, &(&Thresholds::default()).into()).unwrap_or_else(|e| panic!("{e}"));
    assert!(check.verdict.accepted, "{}", check.verdict.summary);
    // A 15 N hand push at the tool, 0.2 m off its origin, is seen in the tool frame.
    let hand_in_tool =
        Wrench::from_force_at_point(Vector3::new(0.0, 15.0, 0.0), Vector3::new(0.2, 0.0, 0.0));
    for base_from_sensor in random_rotations(&mut rng, 50) {
        let base_from_tool =
            Isometry3::from_parts(Translation3::new(1.5, 0.0, 1.2), base_from_sensor)
                * model.sensor_from_tool;
        let reading = sensor.true_reading(
            &base_from_sensor,
            &hand_in_tool.transformed(&model.sensor_from_tool),
        );
        let ext = external_wrench_in_tool(&model, &base_from_tool, &reading, &Wrench::ZERO);
        let err = ext - hand_in_tool;
        assert!(err.force.norm() < 1.0 && err.torque.norm() < 0.3, "{err:?}");
    }
}

#[test]
fn every_mounting_calibrates_with_its_own_gravity_direction() {
    let mountings = [
        Mounting::Floor,
        Mounting::Ceiling,
        Mounting::PaperYDown,
        Mounting::Wall {
            down_axis: featherlift_core::gravity::BaseAxis::PlusX,
        },
        Mounting::Tilted {
            about_x_deg: 20.0,
            about_y_deg: -35.0,
        },
    ];
    for (k, mounting) in mountings.into_iter().enumerate() {
        let down = mounting.down_in_base().unwrap_or_else(|e| panic!("{e}"));
        let mut sensor = Omega191::new(60 + k as u64, 30.0).with_payload(100.0, 0.5);
        sensor.down_in_base = down;
        let mut rng = ChaCha8Rng::seed_from_u64(70 + k as u64);
        let mut o = options();
        o.down_in_base = down;
        let r = fit_joint(&sensor.samples(&random_rotations(&mut rng, 12)), &o)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(
            (r.mass_kg - 130.0).abs() < 0.05,
            "{mounting:?}: {}",
            r.mass_kg
        );
        assert!(
            (r.com_in_sensor - sensor.total().com_in_sensor).norm() < 1e-3,
            "{mounting:?}"
        );
    }
}
