//! A calibration worked by hand: three orthogonal poses, no noise.

use super::*;
use crate::{Thresholds, Wrench};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// Offset F0 = (1, 2, 3) N, T0 = (0.1, 0.2, 0.3) N·m; 10 kg (98.0665 N) at c = (0, 0, 0.1) m.
/// Floor mount (down = −Z). Gravity in the sensor frame, `u = Rᵀ (0, 0, −1)`:
/// - identity:      u = (0, 0, −1); c × 98.0665 u = 0
/// - Rx(+90 deg):   u = (0, −1, 0); c × 98.0665 u = (9.80665, 0, 0)
/// - Ry(+90 deg):   u = (1, 0, 0);  c × 98.0665 u = (0, 9.80665, 0)
fn hand_samples() -> Vec<CalibrationSample> {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let s = |r: UnitQuaternion<f64>, w: [f64; 6]| CalibrationSample {
        base_from_sensor: r,
        wrench_in_sensor: Wrench::from_array(w),
    };
    vec![
        s(
            UnitQuaternion::identity(),
            [1.0, 2.0, 3.0 - 98.0665, 0.1, 0.2, 0.3],
        ),
        s(
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), half_pi),
            [1.0, 2.0 - 98.0665, 3.0, 0.1 + 9.80665, 0.2, 0.3],
        ),
        s(
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), half_pi),
            [1.0 + 98.0665, 2.0, 3.0, 0.1, 0.2 + 9.80665, 0.3],
        ),
    ]
}

fn opts() -> CalibrationOptions {
    CalibrationOptions::new(
        -Vector3::z_axis(),
        Isometry3::identity(),
        &Thresholds::default(),
    )
}

#[test]
fn three_orthogonal_poses_give_the_hand_computed_load() {
    let r = fit_joint(&hand_samples(), &opts()).unwrap_or_else(|e| panic!("{e}"));
    assert!((r.mass_kg - 10.0).abs() < 1e-9, "{}", r.mass_kg);
    assert!(
        (r.com_in_sensor - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-9,
        "{}",
        r.com_in_sensor
    );
    let off = r.offset_in_sensor.to_array();
    for (got, want) in off.iter().zip([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]) {
        assert!((got - want).abs() < 1e-9, "{off:?}");
    }
    assert!(r.quality.force_sigma_n < 1e-9 && r.quality.torque_sigma_nm < 1e-9);
    assert!((r.quality.force_correlation - 1.0).abs() < 1e-12);
    // Three orthogonal directions: mean(u uᵀ) = I/3, the largest possible spread.
    assert!((r.quality.direction_spread.plane - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
    assert!(r.verdict.accepted, "{}", r.verdict.summary);
}

#[test]
fn the_papers_sequential_method_on_the_same_poses() {
    let bare = Wrench::from_array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
    // Fixture: the hand-computed 10 kg. Payload: another 10 kg at the same place, so each payload
    // reading is the fixture reading plus the same gravity wrench again.
    let fixture = hand_samples();
    let payload: Vec<CalibrationSample> = fixture
        .iter()
        .map(|s| CalibrationSample {
            wrench_in_sensor: s.wrench_in_sensor + (s.wrench_in_sensor - bare),
            ..*s
        })
        .collect();
    let r = fit_sequential(&bare, &fixture, &payload, &opts()).unwrap_or_else(|e| panic!("{e}"));
    assert!((r.fixture.mass_kg - 10.0).abs() < 1e-9 && (r.payload.mass_kg - 10.0).abs() < 1e-9);
    assert!((r.payload.com_in_sensor - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-9);
    assert!((r.total.mass_kg - 20.0).abs() < 1e-9);
    assert!(r.total.quality.force_sigma_n < 1e-9);
}
