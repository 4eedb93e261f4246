//! Every calibration refusal, one test each, with the numbers in the message.

use crate::common::{Omega191, options, random_rotations, tilt_set};
use featherlift_core::Wrench;
use featherlift_core::calibration::{CalibrationError, fit_joint, fit_sequential};
use featherlift_core::gravity::Mounting;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn loaded(seed: u64) -> Omega191 {
    Omega191::new(seed, 20.0).with_payload(46.0, 0.4)
}

#[test]
fn fewer_than_three_poses() {
    let mut s = loaded(1);
    let samples = s.samples(&tilt_set(2));
    let e = fit_joint(&samples, &options());
    assert_eq!(
        e,
        Err(CalibrationError::TooFewPoses {
            stage: "samples",
            got: 2,
            min: 3
        })
    );
    let msg = e.err().map(|e| e.to_string()).unwrap_or_default();
    assert_eq!(msg, "samples: 2 poses given, at least 3 are needed");
}

#[test]
fn non_finite_wrench() {
    let mut s = loaded(2);
    let mut samples = s.samples(&tilt_set(6));
    samples[4].wrench_in_sensor.torque.y = f64::NAN;
    assert_eq!(
        fit_joint(&samples, &options()),
        Err(CalibrationError::NonFiniteSample {
            stage: "samples",
            index: 4,
            what: "wrench"
        })
    );
}

#[test]
fn non_finite_orientation() {
    let mut s = loaded(3);
    let mut samples = s.samples(&tilt_set(6));
    samples[1].base_from_sensor =
        UnitQuaternion::new_unchecked(Quaternion::new(f64::INFINITY, 0.0, 0.0, 0.0));
    assert_eq!(
        fit_joint(&samples, &options()),
        Err(CalibrationError::NonFiniteSample {
            stage: "samples",
            index: 1,
            what: "orientation"
        })
    );
}

#[test]
fn collinear_gravity_directions() {
    // Turning only about the vertical leaves gravity fixed in the sensor frame.
    let mut s = loaded(4);
    let turns: Vec<_> = (0..8)
        .map(|k| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), f64::from(k) * 0.7))
        .collect();
    let e = fit_joint(&s.samples(&turns), &options());
    assert!(
        matches!(e, Err(CalibrationError::DirectionsCollinear { spread, min: 0.1, .. }) if spread < 1e-6),
        "{e:?}"
    );
}

#[test]
fn coplanar_gravity_directions() {
    // Rolling only about one horizontal axis sweeps gravity through one plane of the sensor.
    let mut s = loaded(5);
    let rolls: Vec<_> = (0..8)
        .map(|k| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), f64::from(k) * 0.6))
        .collect();
    let e = fit_joint(&s.samples(&rolls), &options());
    assert!(
        matches!(e, Err(CalibrationError::DirectionsCoplanar { spread, .. }) if spread < 1e-6),
        "{e:?}"
    );
    let msg = e.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        msg.contains("coplanar") && msg.contains("add a pose tilted out of that plane"),
        "{msg}"
    );
}

#[test]
fn negative_mass_from_a_wrong_gravity_sign() {
    // Configured as a floor mount, but the arm hangs from the ceiling.
    let mut s = loaded(6);
    s.down_in_base = Vector3::z_axis();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let e = fit_joint(&s.samples(&random_rotations(&mut rng, 10)), &options());
    assert!(
        matches!(e, Err(CalibrationError::NegativeMass { mass_kg, .. }) if (mass_kg + 66.0).abs() < 0.5),
        "{e:?}"
    );
}

#[test]
fn implausible_mass() {
    let mut s = Omega191::new(7, 40.0).with_payload(400.0, 0.3);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let e = fit_joint(&s.samples(&random_rotations(&mut rng, 10)), &options());
    assert!(
        matches!(e, Err(CalibrationError::ImplausibleMass { mass_kg, max_kg: 300.0, .. }) if (mass_kg - 440.0).abs() < 0.5),
        "{e:?}"
    );
}

#[test]
fn implausible_gravity_tilt() {
    let mut s = loaded(8);
    s.down_in_base = Mounting::Tilted {
        about_x_deg: 12.0,
        about_y_deg: 0.0,
    }
    .down_in_base()
    .unwrap_or_else(|e| panic!("{e}"));
    let mut o = options();
    o.estimate_gravity_direction = true;
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let e = fit_joint(&s.samples(&random_rotations(&mut rng, 10)), &o);
    assert!(
        matches!(e, Err(CalibrationError::GravityTiltImplausible { tilt_deg, max_deg: 5.0 }) if (tilt_deg - 12.0).abs() < 0.1),
        "{e:?}"
    );
}

#[test]
fn ill_conditioned_pose_set() {
    // Three poses barely apart pass a lax spread check but leave the regression ill-conditioned.
    let mut s = loaded(9);
    let mut o = options();
    o.min_direction_spread = 0.0;
    let base = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let nudges: Vec<_> = [(1.0, 0.0), (0.0, 1.0), (0.0, 0.0)]
        .iter()
        .map(|&(a, b)| base * UnitQuaternion::from_euler_angles(a * 1e-4, b * 1e-4, 0.0))
        .collect();
    let e = fit_joint(&s.samples(&nudges), &o);
    assert!(
        matches!(e, Err(CalibrationError::IllConditioned { condition_number, max: 1000.0, .. }) if condition_number > 1000.0),
        "{e:?}"
    );
}

#[test]
fn invalid_options() {
    let mut s = loaded(10);
    let samples = s.samples(&tilt_set(6));
    let mut o = options();
    o.acceptance.sigma_factor_k = 1.0;
    assert!(matches!(
        fit_joint(&samples, &o),
        Err(CalibrationError::InvalidOption { field: "acceptance.sigma_factor_k", value, .. }) if value == 1.0
    ));
    let mut o = options();
    o.max_mass_kg = f64::NAN;
    assert!(matches!(
        fit_joint(&samples, &o),
        Err(CalibrationError::InvalidOption {
            field: "max_mass_kg",
            ..
        })
    ));
}

#[test]
fn sequential_refuses_a_bad_bare_offset_and_short_stages() {
    let mut s = loaded(11);
    let fixture = s.samples(&tilt_set(6));
    let payload = s.samples(&tilt_set(2));
    let nan = Wrench::from_array([0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        fit_sequential(&nan, &fixture, &fixture, &options()).err(),
        Some(CalibrationError::NonFiniteSample {
            stage: "bare offset",
            index: 0,
            what: "wrench"
        })
    );
    assert_eq!(
        fit_sequential(&s.offset, &fixture, &payload, &options()).err(),
        Some(CalibrationError::TooFewPoses {
            stage: "payload",
            got: 2,
            min: 3
        })
    );
    // A "payload" stage that removed weight (the fixture was taken off instead) is negative.
    let mut bare = s.clone();
    bare.fixture.mass_kg = 0.0;
    bare.payload.mass_kg = 0.0;
    let removed = bare.samples(&tilt_set(6));
    let fixture_only = {
        let mut f = s.clone();
        f.payload.mass_kg = 0.0;
        f.samples(&tilt_set(6))
    };
    let e = fit_sequential(&s.offset, &fixture_only, &removed, &options()).err();
    assert!(
        matches!(e, Some(CalibrationError::NegativeMass { stage: "payload", mass_kg }) if (mass_kg + 20.0).abs() < 0.1),
        "{e:?}"
    );
}
