//! Load gravity calibration (paper sec. 2.1) and its quality (sec. 2.3).
//!
//! Data flow: the cell holds the arm still at N poses (planned by [`crate::planning`]) and
//! averages the sensor there, giving one [`CalibrationSample`] per pose (sensor orientation in the
//! base frame + wrench in the sensor frame). Then either
//! - [`fit_joint`]: one linear least-squares fit of the 6-value offset, the mass and the centre of
//!   mass from all poses, optionally with gravity's direction in the base frame estimated too
//!   (base tilt), because the offset drifts between a bare reading and use; or
//! - [`fit_sequential`]: the paper's method: bare offset F0, then fixture poses give |G1| and P1
//!   (eqs. 4-6), then payload poses give |G2| and P2 relative to the fixture-loaded state.
//!
//! Both check the poses first and refuse precisely ([`CalibrationError`]), and report
//! [`FitQuality`] (R, sigma, residuals per pose, condition number), [`StandardErrors`] and a
//! [`Verdict`] (R ≥ R_min and sigma ≤ k·Fmin, k·Mmin). [`assess`] re-checks a stored model on
//! fresh poses (the "check calibration" step). The results serialise under feature `serde`, so the
//! server can store and show them.

mod checks;
mod joint;
mod lsq;
mod quality;
mod sequential;
mod types;

/// Helpers the planner shares with the fit.
pub(crate) mod checks_public {
    pub(crate) use super::checks::direction_spread;
    pub(crate) use super::joint::design_condition_number;
}

pub use checks::direction_spread;
pub use joint::fit_joint;
pub use quality::assess;
pub use sequential::{LoadEstimate, SequentialResult, fit_sequential};
pub use types::{
    Acceptance, Assessment, CalibrationError, CalibrationMethod, CalibrationOptions,
    CalibrationResult, CalibrationSample, DirectionSpread, FitQuality, PoseResidual, RejectReason,
    StandardErrors, Verdict,
};

#[cfg(test)]
mod tests;
