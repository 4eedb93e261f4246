//! Checks on calibration inputs before any fitting: pose count, finiteness, direction spread,
//! option ranges.

use super::{CalibrationError, CalibrationOptions, CalibrationSample, DirectionSpread};
use nalgebra::{Matrix3, Unit, Vector3};

/// At least this many poses, as the paper requires.
pub(crate) const MIN_POSES: usize = 3;

/// The spread of a pose set's gravity directions `u_i = R_iᵀ down` in the sensor frame (see
/// [`DirectionSpread`]); the HMI can show it live while poses are collected.
pub fn direction_spread(
    samples: &[CalibrationSample],
    down_in_base: &Unit<Vector3<f64>>,
) -> DirectionSpread {
    if samples.is_empty() {
        return DirectionSpread {
            line: 0.0,
            plane: 0.0,
        };
    }
    let mut m = Matrix3::zeros();
    for s in samples {
        let u = s.base_from_sensor.inverse_transform_vector(down_in_base);
        m += u * u.transpose();
    }
    m /= samples.len() as f64;
    let mut ev: Vec<f64> = m
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.max(0.0))
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    DirectionSpread {
        line: (ev[1] + ev[2]).sqrt(),
        plane: ev[2].sqrt(),
    }
}

/// Count, finiteness and spread of one pose set.
pub(crate) fn validate_samples(
    stage: &'static str,
    samples: &[CalibrationSample],
    down_in_base: &Unit<Vector3<f64>>,
    min_spread: f64,
) -> Result<DirectionSpread, CalibrationError> {
    if samples.len() < MIN_POSES {
        return Err(CalibrationError::TooFewPoses {
            stage,
            got: samples.len(),
            min: MIN_POSES,
        });
    }
    for (index, s) in samples.iter().enumerate() {
        if !s.wrench_in_sensor.is_finite() {
            return Err(CalibrationError::NonFiniteSample {
                stage,
                index,
                what: "wrench",
            });
        }
        let q = s.base_from_sensor.quaternion();
        if !q.coords.iter().all(|c| c.is_finite()) || (q.norm() - 1.0).abs() > 1e-6 {
            return Err(CalibrationError::NonFiniteSample {
                stage,
                index,
                what: "orientation",
            });
        }
    }
    let spread = direction_spread(samples, down_in_base);
    if spread.line.is_nan() || spread.line < min_spread {
        return Err(CalibrationError::DirectionsCollinear {
            stage,
            spread: spread.line,
            min: min_spread,
        });
    }
    if spread.plane.is_nan() || spread.plane < min_spread {
        return Err(CalibrationError::DirectionsCoplanar {
            stage,
            spread: spread.plane,
            min: min_spread,
        });
    }
    Ok(spread)
}

/// Ranges of the options.
pub(crate) fn validate_options(o: &CalibrationOptions) -> Result<(), CalibrationError> {
    let bad = |field, value, allowed| {
        Err(CalibrationError::InvalidOption {
            field,
            value,
            allowed,
        })
    };
    if !(o.max_mass_kg.is_finite() && o.max_mass_kg > 0.0) {
        return bad("max_mass_kg", o.max_mass_kg, "finite and > 0");
    }
    if !(o.min_direction_spread.is_finite() && (0.0..=0.5).contains(&o.min_direction_spread)) {
        return bad(
            "min_direction_spread",
            o.min_direction_spread,
            "0 <= spread <= 0.5",
        );
    }
    if !(o.max_condition_number.is_finite() && o.max_condition_number >= 1.0) {
        return bad(
            "max_condition_number",
            o.max_condition_number,
            "finite and >= 1",
        );
    }
    if !(o.max_gravity_tilt_deg.is_finite() && (0.0..=90.0).contains(&o.max_gravity_tilt_deg)) {
        return bad(
            "max_gravity_tilt_deg",
            o.max_gravity_tilt_deg,
            "0 <= tilt <= 90 deg",
        );
    }
    let a = &o.acceptance;
    if !(a.sigma_factor_k > 0.0 && a.sigma_factor_k < 1.0) {
        return bad("acceptance.sigma_factor_k", a.sigma_factor_k, "0 < k < 1");
    }
    if !(a.min_correlation > 0.0 && a.min_correlation <= 1.0) {
        return bad(
            "acceptance.min_correlation",
            a.min_correlation,
            "0 < R <= 1",
        );
    }
    if !(a.force_min_n.is_finite() && a.force_min_n > 0.0) {
        return bad("acceptance.force_min_n", a.force_min_n, "finite and > 0");
    }
    if !(a.torque_min_nm.is_finite() && a.torque_min_nm > 0.0) {
        return bad(
            "acceptance.torque_min_nm",
            a.torque_min_nm,
            "finite and > 0",
        );
    }
    if !o.down_in_base.iter().all(|c| c.is_finite()) {
        return bad("down_in_base", f64::NAN, "a finite unit vector");
    }
    Ok(())
}

/// Mass sanity.
pub(crate) fn check_mass(
    stage: &'static str,
    mass_kg: f64,
    max_kg: f64,
) -> Result<(), CalibrationError> {
    if mass_kg.is_nan() || mass_kg <= 0.0 {
        return Err(CalibrationError::NegativeMass { stage, mass_kg });
    }
    if mass_kg > max_kg {
        return Err(CalibrationError::ImplausibleMass {
            stage,
            mass_kg,
            max_kg,
        });
    }
    Ok(())
}
