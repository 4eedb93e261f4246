//! The joint linear least-squares fit of offset, mass and centre of mass.
//!
//! Model of one still pose `i` with sensor orientation `R_i` (base from sensor):
//! - force:  `F_i = F0 + R_iᵀ G`, with `G = m g d` gravity's force in the base frame. With the
//!   direction `d` configured, the unknowns are `F0` and `m` (4); with it estimated, `F0` and the
//!   3-vector `G` (6), and `m = |G|/g`, `d = G/|G|`.
//! - torque: `T_i = T0 + c × f_i = T0 − [f_i]× c`, with `f_i = R_iᵀ G` from the force fit; the
//!   unknowns are `T0` and `c` (6).
//!
//! Force rows do not involve `T0, c` and torque rows do not involve `F0, m`, so the joint system is
//! block-diagonal and the two solves below are the joint solution (given `f_i`).

use super::lsq::{self, LinearFit};
use super::quality::{fit_quality, verdict};
use super::{
    CalibrationError, CalibrationMethod, CalibrationOptions, CalibrationResult, CalibrationSample,
    StandardErrors, checks,
};
use crate::{CompensationModel, LoadParameters, STANDARD_GRAVITY_M_PER_S2 as G, Wrench};
use nalgebra::{DMatrix, DVector, Matrix3, Unit, Vector3};

/// The force part of the fit.
struct ForceFit {
    offset: Vector3<f64>,
    offset_se: Vector3<f64>,
    gravity_in_base: Vector3<f64>,
    mass_se: f64,
    direction_se: Option<f64>,
    condition_number: f64,
    params: usize,
}

fn solved(
    stage: &'static str,
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    max: f64,
) -> Result<LinearFit, CalibrationError> {
    match lsq::solve(a, b) {
        Some(fit) if fit.condition_number <= max => Ok(fit),
        Some(fit) => Err(CalibrationError::IllConditioned {
            stage,
            condition_number: fit.condition_number,
            max,
        }),
        None => Err(CalibrationError::IllConditioned {
            stage,
            condition_number: lsq::condition_number(a),
            max,
        }),
    }
}

fn force_rows(
    samples: &[CalibrationSample],
    estimate: bool,
    down: &Unit<Vector3<f64>>,
) -> (DMatrix<f64>, DVector<f64>) {
    let p = if estimate { 6 } else { 4 };
    let mut a = DMatrix::zeros(3 * samples.len(), p);
    let mut b = DVector::zeros(3 * samples.len());
    for (i, s) in samples.iter().enumerate() {
        let r = 3 * i;
        a.view_mut((r, 0), (3, 3)).copy_from(&Matrix3::identity());
        let sensor_from_base = s.base_from_sensor.inverse().to_rotation_matrix();
        if estimate {
            a.view_mut((r, 3), (3, 3))
                .copy_from(sensor_from_base.matrix());
        } else {
            a.view_mut((r, 3), (3, 1))
                .copy_from(&(sensor_from_base * down.into_inner() * G));
        }
        b.rows_mut(r, 3).copy_from(&s.wrench_in_sensor.force);
    }
    (a, b)
}

fn torque_rows(
    samples: &[CalibrationSample],
    gravity_in_base: &Vector3<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let mut a = DMatrix::zeros(3 * samples.len(), 6);
    let mut b = DVector::zeros(3 * samples.len());
    for (i, s) in samples.iter().enumerate() {
        let r = 3 * i;
        let f = s.base_from_sensor.inverse_transform_vector(gravity_in_base);
        a.view_mut((r, 0), (3, 3)).copy_from(&Matrix3::identity());
        a.view_mut((r, 3), (3, 3)).copy_from(&(-f.cross_matrix()));
        b.rows_mut(r, 3).copy_from(&s.wrench_in_sensor.torque);
    }
    (a, b)
}

fn fit_force(
    samples: &[CalibrationSample],
    o: &CalibrationOptions,
) -> Result<ForceFit, CalibrationError> {
    let estimate = o.estimate_gravity_direction;
    let (a, b) = force_rows(samples, estimate, &o.down_in_base);
    let fit = solved("force", &a, &b, o.max_condition_number)?;
    let offset = Vector3::new(fit.x[0], fit.x[1], fit.x[2]);
    let offset_se = Vector3::new(fit.std_error(0), fit.std_error(1), fit.std_error(2));
    let (gravity_in_base, mass_se, direction_se) = if estimate {
        let g_vec = Vector3::new(fit.x[3], fit.x[4], fit.x[5]);
        let cov = fit.covariance.fixed_view::<3, 3>(3, 3).into_owned();
        let norm = g_vec.norm();
        let d = if norm > 0.0 {
            g_vec / norm
        } else {
            Vector3::zeros()
        };
        let mass_se = (d.transpose() * cov * d)[(0, 0)].max(0.0).sqrt() / G;
        let perp = Matrix3::identity() - d * d.transpose();
        let dir_se = ((perp * cov).trace().max(0.0)).sqrt() / norm.max(f64::MIN_POSITIVE);
        (g_vec, mass_se, Some(dir_se))
    } else {
        (
            o.down_in_base.into_inner() * fit.x[3] * G,
            fit.std_error(3),
            None,
        )
    };
    let p = if estimate { 6 } else { 4 };
    Ok(ForceFit {
        offset,
        offset_se,
        gravity_in_base,
        mass_se,
        direction_se,
        condition_number: fit.condition_number,
        params: p,
    })
}

/// Mass and direction from the force fit, with the refusals.
fn mass_and_direction(
    f: &ForceFit,
    o: &CalibrationOptions,
) -> Result<(f64, Unit<Vector3<f64>>, f64), CalibrationError> {
    let along = f.gravity_in_base.dot(&o.down_in_base);
    if !o.estimate_gravity_direction {
        let mass_kg = along / G;
        checks::check_mass("samples", mass_kg, o.max_mass_kg)?;
        return Ok((mass_kg, o.down_in_base, 0.0));
    }
    let norm = f.gravity_in_base.norm();
    let signed_mass = if along >= 0.0 { norm / G } else { -norm / G };
    checks::check_mass("samples", signed_mass, o.max_mass_kg)?;
    let down = Unit::new_normalize(f.gravity_in_base);
    let tilt_deg = down
        .dot(&o.down_in_base)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    if tilt_deg > o.max_gravity_tilt_deg {
        return Err(CalibrationError::GravityTiltImplausible {
            tilt_deg,
            max_deg: o.max_gravity_tilt_deg,
        });
    }
    Ok((signed_mass, down, tilt_deg))
}

/// Fits offset (6), mass and centre of mass, and optionally gravity's direction, from N ≥ 3 still
/// poses. Refuses degenerate or implausible input with a precise [`CalibrationError`].
pub fn fit_joint(
    samples: &[CalibrationSample],
    o: &CalibrationOptions,
) -> Result<CalibrationResult, CalibrationError> {
    checks::validate_options(o)?;
    let spread =
        checks::validate_samples("samples", samples, &o.down_in_base, o.min_direction_spread)?;
    let force = fit_force(samples, o)?;
    let (mass_kg, down_in_base, gravity_tilt_deg) = mass_and_direction(&force, o)?;
    let (a, b) = torque_rows(samples, &force.gravity_in_base);
    let torque = solved("torque", &a, &b, o.max_condition_number)?;
    let com_in_sensor = Vector3::new(torque.x[3], torque.x[4], torque.x[5]);
    let offset_in_sensor = Wrench::new(
        force.offset,
        Vector3::new(torque.x[0], torque.x[1], torque.x[2]),
    );
    let model = CompensationModel {
        offset_in_sensor,
        load: LoadParameters {
            mass_kg,
            com_in_sensor,
        },
        down_in_base,
        sensor_from_tool: o.sensor_from_tool,
    };
    let condition_number = force.condition_number.max(torque.condition_number);
    let quality = fit_quality(samples, &model, force.params, 6, condition_number, spread);
    let verdict = verdict(&quality, &o.acceptance);
    let se = |i: usize| torque.std_error(i);
    Ok(CalibrationResult {
        method: if o.estimate_gravity_direction {
            CalibrationMethod::JointWithGravityDirection
        } else {
            CalibrationMethod::Joint
        },
        mass_kg,
        com_in_sensor,
        com_in_tool: model.com_in_tool(),
        offset_in_sensor,
        down_in_base,
        gravity_tilt_deg,
        sensor_from_tool: o.sensor_from_tool,
        standard_errors: StandardErrors {
            mass_kg: force.mass_se,
            com_in_sensor_m: Vector3::new(se(3), se(4), se(5)),
            offset_force_n: Some(force.offset_se),
            offset_torque_nm: Some(Vector3::new(se(0), se(1), se(2))),
            down_in_base_rad: force.direction_se,
        },
        quality,
        verdict,
    })
}

/// The condition number of the joint regression (configured direction) for a pose set and a
/// weight: the worse of the force and the torque parts. Used by the planner and by `assess`.
pub(crate) fn design_condition_number(
    samples: &[CalibrationSample],
    down: &Unit<Vector3<f64>>,
    weight_n: f64,
) -> f64 {
    if samples.len() < 2 {
        return f64::INFINITY;
    }
    let (af, _) = force_rows(samples, false, down);
    let (at, _) = torque_rows(samples, &(down.into_inner() * weight_n));
    lsq::condition_number(&af).max(lsq::condition_number(&at))
}
