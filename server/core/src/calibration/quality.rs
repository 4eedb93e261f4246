//! Fit quality (R, sigma, residuals per pose) and the verdict, for any model on any pose set.

use super::lsq::correlation;
use super::{
    Acceptance, Assessment, CalibrationError, CalibrationSample, DirectionSpread, FitQuality,
    PoseResidual, RejectReason, Verdict, checks, joint,
};
use crate::CompensationModel;

/// Residuals of `model` on `samples`; `force_params`/`torque_params` fitted parameters are taken off
/// the degrees of freedom of sigma.
pub(crate) fn fit_quality(
    samples: &[CalibrationSample],
    model: &CompensationModel,
    force_params: usize,
    torque_params: usize,
    condition_number: f64,
    direction_spread: DirectionSpread,
) -> FitQuality {
    let n = samples.len();
    let (mut fm, mut fp, mut tm, mut tp) = (
        Vec::with_capacity(3 * n),
        Vec::with_capacity(3 * n),
        Vec::with_capacity(3 * n),
        Vec::with_capacity(3 * n),
    );
    let mut residuals = Vec::with_capacity(n);
    let (mut ssr_f, mut ssr_t) = (0.0, 0.0);
    for s in samples {
        let predicted = model.predicted_reading_in_sensor(&s.base_from_sensor);
        let r = s.wrench_in_sensor - predicted;
        fm.extend(s.wrench_in_sensor.force.iter());
        fp.extend(predicted.force.iter());
        tm.extend(s.wrench_in_sensor.torque.iter());
        tp.extend(predicted.torque.iter());
        ssr_f += r.force.norm_squared();
        ssr_t += r.torque.norm_squared();
        residuals.push(PoseResidual {
            residual_in_sensor: r,
            force_n: r.force.norm(),
            torque_nm: r.torque.norm(),
        });
    }
    let dof = |p: usize| (3 * n).saturating_sub(p).max(1) as f64;
    FitQuality {
        poses: n,
        force_correlation: correlation(&fm, &fp),
        torque_correlation: correlation(&tm, &tp),
        force_sigma_n: (ssr_f / dof(force_params)).sqrt(),
        torque_sigma_nm: (ssr_t / dof(torque_params)).sqrt(),
        residuals,
        condition_number,
        direction_spread,
    }
}

/// R ≥ R_min and sigma ≤ k·Fmin, for force and for torque.
pub(crate) fn verdict(q: &FitQuality, a: &Acceptance) -> Verdict {
    let max_n = a.sigma_factor_k * a.force_min_n;
    let max_nm = a.sigma_factor_k * a.torque_min_nm;
    let mut reasons = Vec::new();
    if q.force_correlation.is_nan() || q.force_correlation < a.min_correlation {
        reasons.push(RejectReason::ForceCorrelationLow {
            r: q.force_correlation,
            min: a.min_correlation,
        });
    }
    if q.torque_correlation.is_nan() || q.torque_correlation < a.min_correlation {
        reasons.push(RejectReason::TorqueCorrelationLow {
            r: q.torque_correlation,
            min: a.min_correlation,
        });
    }
    if q.force_sigma_n.is_nan() || q.force_sigma_n > max_n {
        reasons.push(RejectReason::ForceSigmaHigh {
            sigma_n: q.force_sigma_n,
            max_n,
        });
    }
    if q.torque_sigma_nm.is_nan() || q.torque_sigma_nm > max_nm {
        reasons.push(RejectReason::TorqueSigmaHigh {
            sigma_nm: q.torque_sigma_nm,
            max_nm,
        });
    }
    let accepted = reasons.is_empty();
    let numbers = format!(
        "force R {:.4}, sigma {:.3} N (max {:.3} N); torque R {:.4}, sigma {:.3} N*m (max {:.3} N*m); min R {:.3}",
        q.force_correlation,
        q.force_sigma_n,
        max_n,
        q.torque_correlation,
        q.torque_sigma_nm,
        max_nm,
        a.min_correlation
    );
    let summary = if accepted {
        format!("accepted: {numbers}")
    } else {
        let why: Vec<String> = reasons.iter().map(|r| r.to_string()).collect();
        format!("rejected: {}; {numbers}", why.join("; "))
    };
    Verdict {
        accepted,
        reasons,
        summary,
    }
}

/// Checks a stored model on fresh still poses (no parameters are fitted, so sigma is the RMS
/// residual per component). Needs at least one pose; the spread and condition number are reported
/// but not enforced.
pub fn assess(
    model: &CompensationModel,
    samples: &[CalibrationSample],
    acceptance: &Acceptance,
) -> Result<Assessment, CalibrationError> {
    if samples.is_empty() {
        return Err(CalibrationError::TooFewPoses {
            stage: "check",
            got: 0,
            min: 1,
        });
    }
    for (index, s) in samples.iter().enumerate() {
        if !s.wrench_in_sensor.is_finite() {
            return Err(CalibrationError::NonFiniteSample {
                stage: "check",
                index,
                what: "wrench",
            });
        }
    }
    let spread = checks::direction_spread(samples, &model.down_in_base);
    let cond = joint::design_condition_number(samples, &model.down_in_base, model.load.weight_n());
    let quality = fit_quality(samples, model, 0, 0, cond, spread);
    let verdict = verdict(&quality, acceptance);
    Ok(Assessment { quality, verdict })
}
