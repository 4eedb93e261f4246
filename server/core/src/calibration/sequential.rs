//! The paper's sequential calibration (sec. 2.1, eqs. 1-6).
//!
//! 1. Bare sensor: the offset F0 (eq. 1), one reading.
//! 2. Fixture attached, N ≥ 3 poses: `G1_i = F1_i − F0`, `Mg1_i = M1_i − M0` (eq. 4); the weight
//!    |G1| is the least-squares constant through the per-pose `|G1_i|` (eq. 5), i.e. their mean; the
//!    centre of mass P1 solves `Mg1_i = P1 × G1_i` (eq. 6) by least squares over all poses.
//! 3. Payload attached, N ≥ 3 poses: the same, relative to the fixture-loaded state (the fixture's
//!    calibrated gravity at each pose is subtracted), gives |G2| and P2.
//!
//! The weight and centre of mass estimates use the measured wrenches only, as in the paper; the
//! orientation of each pose is used to subtract the fixture in step 3 and to report quality.

use super::lsq;
use super::quality::{fit_quality, verdict};
use super::{
    CalibrationError, CalibrationMethod, CalibrationOptions, CalibrationResult, CalibrationSample,
    FitQuality, StandardErrors, Verdict, checks,
};
use crate::{CompensationModel, LoadParameters, STANDARD_GRAVITY_M_PER_S2 as G, Wrench};
use nalgebra::{DMatrix, DVector, Vector3};

/// One stage's load (fixture, or payload relative to the fixture).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LoadEstimate {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
    /// Centre of mass, tool frame, m.
    pub com_in_tool: Vector3<f64>,
    /// Standard error of the mass, kg.
    pub mass_std_error_kg: f64,
    /// Standard errors of the centre of mass, m.
    pub com_std_error_m: Vector3<f64>,
    /// Quality of the model up to this stage on this stage's poses.
    pub quality: FitQuality,
    /// The verdict on that quality.
    pub verdict: Verdict,
}

/// The paper's three stages.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SequentialResult {
    /// The fixture (|G1|, P1).
    pub fixture: LoadEstimate,
    /// The payload (|G2|, P2).
    pub payload: LoadEstimate,
    /// Fixture and payload together, with the bare offset: what the cell compensates with.
    pub total: CalibrationResult,
}

fn stage(
    name: &'static str,
    samples: &[CalibrationSample],
    before: &CompensationModel,
    o: &CalibrationOptions,
) -> Result<LoadEstimate, CalibrationError> {
    let spread = checks::validate_samples(name, samples, &o.down_in_base, o.min_direction_spread)?;
    let n = samples.len();
    let mut a = DMatrix::zeros(3 * n, 3);
    let mut b = DVector::zeros(3 * n);
    let (mut sum, mut sum_sq, mut along) = (0.0, 0.0, 0.0);
    for (i, s) in samples.iter().enumerate() {
        let reduced = s.wrench_in_sensor - before.predicted_reading_in_sensor(&s.base_from_sensor);
        let g = reduced.force;
        sum += g.norm();
        sum_sq += g.norm_squared();
        along += g.dot(&s.base_from_sensor.inverse_transform_vector(&o.down_in_base));
        a.view_mut((3 * i, 0), (3, 3))
            .copy_from(&(-g.cross_matrix()));
        b.rows_mut(3 * i, 3).copy_from(&reduced.torque);
    }
    let weight_n = sum / n as f64;
    let weight_var = (sum_sq / n as f64 - weight_n * weight_n).max(0.0) * n as f64 / (n - 1) as f64;
    let mass_kg = if along > 0.0 {
        weight_n / G
    } else {
        -weight_n / G
    };
    checks::check_mass(name, mass_kg, o.max_mass_kg)?;
    let fit = match lsq::solve(&a, &b) {
        Some(f) if f.condition_number <= o.max_condition_number => f,
        other => {
            let condition_number =
                other.map_or_else(|| lsq::condition_number(&a), |f| f.condition_number);
            return Err(CalibrationError::IllConditioned {
                stage: name,
                condition_number,
                max: o.max_condition_number,
            });
        }
    };
    let com_in_sensor = Vector3::new(fit.x[0], fit.x[1], fit.x[2]);
    let load = LoadParameters {
        mass_kg,
        com_in_sensor,
    };
    let model = CompensationModel {
        load: before.load.combined(&load),
        ..*before
    };
    let quality = fit_quality(samples, &model, 1, 3, fit.condition_number, spread);
    let verdict = verdict(&quality, &o.acceptance);
    let stage_model = CompensationModel { load, ..*before };
    Ok(LoadEstimate {
        mass_kg,
        com_in_sensor,
        com_in_tool: stage_model.com_in_tool(),
        mass_std_error_kg: (weight_var / n as f64).sqrt() / G,
        com_std_error_m: Vector3::new(fit.std_error(0), fit.std_error(1), fit.std_error(2)),
        quality,
        verdict,
    })
}

/// The paper's method: bare offset, then fixture poses, then payload poses.
/// Gravity's direction is the configured one (`estimate_gravity_direction` is not used).
pub fn fit_sequential(
    bare_offset_in_sensor: &Wrench,
    fixture_samples: &[CalibrationSample],
    payload_samples: &[CalibrationSample],
    o: &CalibrationOptions,
) -> Result<SequentialResult, CalibrationError> {
    checks::validate_options(o)?;
    if !bare_offset_in_sensor.is_finite() {
        return Err(CalibrationError::NonFiniteSample {
            stage: "bare offset",
            index: 0,
            what: "wrench",
        });
    }
    let bare = CompensationModel {
        offset_in_sensor: *bare_offset_in_sensor,
        load: LoadParameters::NONE,
        down_in_base: o.down_in_base,
        sensor_from_tool: o.sensor_from_tool,
    };
    let fixture = stage("fixture", fixture_samples, &bare, o)?;
    let with_fixture = CompensationModel {
        load: LoadParameters {
            mass_kg: fixture.mass_kg,
            com_in_sensor: fixture.com_in_sensor,
        },
        ..bare
    };
    let payload = stage("payload", payload_samples, &with_fixture, o)?;
    let total_load = with_fixture.load.combined(&LoadParameters {
        mass_kg: payload.mass_kg,
        com_in_sensor: payload.com_in_sensor,
    });
    let total_model = CompensationModel {
        load: total_load,
        ..bare
    };
    let (m1, m2, m) = (fixture.mass_kg, payload.mass_kg, total_load.mass_kg);
    let com_se = (fixture.com_std_error_m * m1)
        .zip_map(&(payload.com_std_error_m * m2), |a, b| a.hypot(b))
        / m;
    let spread = checks::direction_spread(payload_samples, &o.down_in_base);
    let cond = fixture
        .quality
        .condition_number
        .max(payload.quality.condition_number);
    let quality = fit_quality(payload_samples, &total_model, 2, 6, cond, spread);
    let total = CalibrationResult {
        method: CalibrationMethod::Sequential,
        mass_kg: m,
        com_in_sensor: total_load.com_in_sensor,
        com_in_tool: total_model.com_in_tool(),
        offset_in_sensor: *bare_offset_in_sensor,
        down_in_base: o.down_in_base,
        gravity_tilt_deg: 0.0,
        sensor_from_tool: o.sensor_from_tool,
        standard_errors: StandardErrors {
            mass_kg: fixture.mass_std_error_kg.hypot(payload.mass_std_error_kg),
            com_in_sensor_m: com_se,
            offset_force_n: None,
            offset_torque_nm: None,
            down_in_base_rad: None,
        },
        verdict: verdict(&quality, &o.acceptance),
        quality,
    };
    Ok(SequentialResult {
        fixture,
        payload,
        total,
    })
}
