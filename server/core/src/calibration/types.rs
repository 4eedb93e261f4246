//! The data types of calibration: inputs, options, results, refusals.

use crate::{CompensationModel, LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

/// One still pose: the sensor's orientation in the base frame and its (averaged) reading.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CalibrationSample {
    /// Orientation of the sensor frame in the base frame.
    pub base_from_sensor: UnitQuaternion<f64>,
    /// The reading, sensor frame.
    pub wrench_in_sensor: Wrench,
}

impl CalibrationSample {
    /// From the tool pose (eq. 8) and the sensor-to-tool transform (eq. 7).
    pub fn from_tool_pose(
        base_from_tool: &Isometry3<f64>,
        sensor_from_tool: &Isometry3<f64>,
        wrench_in_sensor: Wrench,
    ) -> Self {
        Self {
            base_from_sensor: base_from_tool.rotation * sensor_from_tool.rotation.inverse(),
            wrench_in_sensor,
        }
    }
}

/// The paper's validity criterion: R ≥ `min_correlation` and sigma ≤ k·Fmin (k·Mmin for torque).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Acceptance {
    /// Smallest accepted R (paper: 0.95).
    pub min_correlation: f64,
    /// k (paper: 0.5; 0 < k < 1).
    pub sigma_factor_k: f64,
    /// Fmin, N.
    pub force_min_n: f64,
    /// Mmin, N·m.
    pub torque_min_nm: f64,
}

impl From<&Thresholds> for Acceptance {
    fn from(t: &Thresholds) -> Self {
        Self {
            min_correlation: t.fit_min_correlation,
            sigma_factor_k: t.fit_sigma_factor_k,
            force_min_n: t.force_min_n,
            torque_min_nm: t.torque_min_nm,
        }
    }
}

/// How a calibration is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// Gravity's direction in the base frame from the configured mounting
    /// ([`crate::gravity::Mounting::down_in_base`]).
    pub down_in_base: Unit<Vector3<f64>>,
    /// Estimate gravity's direction too (joint fit only; absorbs a base tilt).
    pub estimate_gravity_direction: bool,
    /// Largest accepted angle between the estimated and the configured direction, degrees.
    pub max_gravity_tilt_deg: f64,
    /// The tool frame in the sensor frame (eq. 7), to report the centre of mass in the tool frame.
    pub sensor_from_tool: Isometry3<f64>,
    /// Largest plausible mass, kg (the KR 300 R2500 ultra's rated payload is 300 kg).
    pub max_mass_kg: f64,
    /// Smallest accepted spread of the gravity directions in the sensor frame (RMS distance from
    /// the best line and from the best plane through the origin; see [`DirectionSpread`]).
    pub min_direction_spread: f64,
    /// Largest accepted condition number of the (column-scaled) regression.
    pub max_condition_number: f64,
    /// The validity criterion.
    pub acceptance: Acceptance,
}

impl CalibrationOptions {
    /// Defaults for this gravity direction and tool: no tilt estimate, at most 5 degrees of tilt
    /// when estimated, 300 kg, spread 0.1, condition number 1000, acceptance from `thresholds`.
    pub fn new(
        down_in_base: Unit<Vector3<f64>>,
        sensor_from_tool: Isometry3<f64>,
        thresholds: &Thresholds,
    ) -> Self {
        Self {
            down_in_base,
            estimate_gravity_direction: false,
            max_gravity_tilt_deg: 5.0,
            sensor_from_tool,
            max_mass_kg: 300.0,
            min_direction_spread: 0.1,
            max_condition_number: 1000.0,
            acceptance: Acceptance::from(thresholds),
        }
    }
}

/// Which method produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum CalibrationMethod {
    /// Joint least squares with the configured gravity direction.
    Joint,
    /// Joint least squares with gravity's direction estimated.
    JointWithGravityDirection,
    /// The paper's sequential method (bare offset, fixture, payload).
    Sequential,
}

/// How well the gravity directions of a pose set span space, in the sensor frame. With
/// `λ1 ≥ λ2 ≥ λ3` the eigenvalues of `mean(u uᵀ)` over the unit directions `u`: `line = sqrt(λ2 + λ3)`
/// is the RMS distance of the directions from their best line through the origin, `plane =
/// sqrt(λ3)` from their best plane. Both are 0 when degenerate, at most `sqrt(2/3)` and `sqrt(1/3)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DirectionSpread {
    /// RMS distance from the best line.
    pub line: f64,
    /// RMS distance from the best plane.
    pub plane: f64,
}

/// The residual of one pose: measured − predicted, sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseResidual {
    /// The residual wrench.
    pub residual_in_sensor: Wrench,
    /// Its force magnitude, N.
    pub force_n: f64,
    /// Its torque magnitude, N·m.
    pub torque_nm: f64,
}

/// Fit quality for force and torque.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitQuality {
    /// Number of poses.
    pub poses: usize,
    /// Correlation R of predicted versus measured force components.
    pub force_correlation: f64,
    /// Correlation R of predicted versus measured torque components.
    pub torque_correlation: f64,
    /// Residual standard deviation of the force components, N.
    pub force_sigma_n: f64,
    /// Residual standard deviation of the torque components, N·m.
    pub torque_sigma_nm: f64,
    /// Residuals per pose, in input order.
    pub residuals: Vec<PoseResidual>,
    /// Condition number of the column-scaled regression (worst of the force and torque parts).
    pub condition_number: f64,
    /// Spread of the gravity directions.
    pub direction_spread: DirectionSpread,
}

/// Standard errors (one sigma) of the estimated parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StandardErrors {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass components (sensor frame), m.
    pub com_in_sensor_m: Vector3<f64>,
    /// Offset force components, N (`None` when the offset was a single bare reading).
    pub offset_force_n: Option<Vector3<f64>>,
    /// Offset torque components, N·m (`None` when the offset was a single bare reading).
    pub offset_torque_nm: Option<Vector3<f64>>,
    /// Gravity direction, rad (`None` when not estimated).
    pub down_in_base_rad: Option<f64>,
}

/// Why the validity criterion failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum RejectReason {
    /// Force R too low.
    #[error("force correlation R = {r:.4} is below {min:.4}")]
    ForceCorrelationLow {
        /// R.
        r: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// Torque R too low.
    #[error("torque correlation R = {r:.4} is below {min:.4}")]
    TorqueCorrelationLow {
        /// R.
        r: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// Force sigma too high.
    #[error("force sigma {sigma_n:.3} N is above k*Fmin = {max_n:.3} N")]
    ForceSigmaHigh {
        /// sigma, N.
        sigma_n: f64,
        /// k·Fmin, N.
        max_n: f64,
    },
    /// Torque sigma too high.
    #[error("torque sigma {sigma_nm:.3} N*m is above k*Mmin = {max_nm:.3} N*m")]
    TorqueSigmaHigh {
        /// sigma, N·m.
        sigma_nm: f64,
        /// k·Mmin, N·m.
        max_nm: f64,
    },
}

/// The verdict on a fit, with its reasons and a one-line summary for people.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Verdict {
    /// True when every criterion holds.
    pub accepted: bool,
    /// The failed criteria (empty when accepted).
    pub reasons: Vec<RejectReason>,
    /// E.g. "accepted: force R 1.0000, sigma 0.29 N <= 5.00 N; torque R 0.9999, sigma 0.06 N*m <= 1.00 N*m".
    pub summary: String,
}

/// A stored model checked against fresh poses.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Assessment {
    /// Quality on the fresh poses (no parameters fitted: sigma is the RMS residual).
    pub quality: FitQuality,
    /// The verdict.
    pub verdict: Verdict,
}

/// A calibration result: what the server stores and shows, and what the cell compensates with.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CalibrationResult {
    /// The method.
    pub method: CalibrationMethod,
    /// Mass of everything on the sensor, kg.
    pub mass_kg: f64,
    /// Centre of mass, sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
    /// Centre of mass, tool frame, m (eq. 7).
    pub com_in_tool: Vector3<f64>,
    /// Offset wrench, sensor frame.
    pub offset_in_sensor: Wrench,
    /// Gravity's direction in the base frame used (configured, or estimated).
    pub down_in_base: Unit<Vector3<f64>>,
    /// Angle between the estimated and the configured gravity direction, degrees (0 if not estimated).
    pub gravity_tilt_deg: f64,
    /// The tool frame in the sensor frame used.
    pub sensor_from_tool: Isometry3<f64>,
    /// Standard errors.
    pub standard_errors: StandardErrors,
    /// Fit quality.
    pub quality: FitQuality,
    /// The verdict.
    pub verdict: Verdict,
}

impl CalibrationResult {
    /// The calibrated load.
    pub fn load(&self) -> LoadParameters {
        LoadParameters {
            mass_kg: self.mass_kg,
            com_in_sensor: self.com_in_sensor,
        }
    }

    /// The model the cell compensates with.
    pub fn compensation_model(&self) -> CompensationModel {
        CompensationModel {
            offset_in_sensor: self.offset_in_sensor,
            load: self.load(),
            down_in_base: self.down_in_base,
            sensor_from_tool: self.sensor_from_tool,
        }
    }
}

/// Why a calibration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Fewer than 3 poses.
    #[error("{stage}: {got} poses given, at least {min} are needed")]
    TooFewPoses {
        /// Which pose set.
        stage: &'static str,
        /// Poses given.
        got: usize,
        /// Poses needed.
        min: usize,
    },
    /// A sample had NaN or infinite numbers.
    #[error("{stage}: pose {index} has a non-finite {what}")]
    NonFiniteSample {
        /// Which pose set.
        stage: &'static str,
        /// 0-based pose index.
        index: usize,
        /// "wrench" or "orientation" or "bare offset".
        what: &'static str,
    },
    /// The gravity directions in the sensor frame (nearly) lie on one line.
    #[error(
        "{stage}: gravity directions in the sensor frame are (nearly) collinear: spread {spread:.3}, at least {min:.3} needed; tilt the tool about two different axes"
    )]
    DirectionsCollinear {
        /// Which pose set.
        stage: &'static str,
        /// The line spread ([`DirectionSpread::line`]).
        spread: f64,
        /// The smallest accepted.
        min: f64,
    },
    /// The gravity directions in the sensor frame (nearly) lie in one plane.
    #[error(
        "{stage}: gravity directions in the sensor frame are (nearly) coplanar: spread {spread:.3}, at least {min:.3} needed; add a pose tilted out of that plane"
    )]
    DirectionsCoplanar {
        /// Which pose set.
        stage: &'static str,
        /// The plane spread ([`DirectionSpread::plane`]).
        spread: f64,
        /// The smallest accepted.
        min: f64,
    },
    /// The regression is too poorly conditioned to trust.
    #[error(
        "{stage}: pose set is ill-conditioned: condition number {condition_number:.3e}, at most {max:.3e} allowed"
    )]
    IllConditioned {
        /// Which pose set.
        stage: &'static str,
        /// The condition number (infinite when singular).
        condition_number: f64,
        /// The largest accepted.
        max: f64,
    },
    /// The estimated mass is zero or negative (often a sign error in the sensor's axes or gravity).
    #[error(
        "{stage}: estimated mass is {mass_kg:.3} kg, must be positive; check the sensor axes and gravity direction"
    )]
    NegativeMass {
        /// Which pose set.
        stage: &'static str,
        /// The estimate, kg.
        mass_kg: f64,
    },
    /// The estimated mass is above what the arm can carry.
    #[error("{stage}: estimated mass is {mass_kg:.1} kg, at most {max_kg:.1} kg is plausible")]
    ImplausibleMass {
        /// Which pose set.
        stage: &'static str,
        /// The estimate, kg.
        mass_kg: f64,
        /// The largest plausible, kg.
        max_kg: f64,
    },
    /// The estimated gravity direction is too far from the configured one.
    #[error(
        "estimated gravity direction is {tilt_deg:.2} deg from the configured mounting, at most {max_deg:.2} deg accepted"
    )]
    GravityTiltImplausible {
        /// The angle, degrees.
        tilt_deg: f64,
        /// The largest accepted, degrees.
        max_deg: f64,
    },
    /// An option is out of range.
    #[error("calibration option {field} is {value}, allowed: {allowed}")]
    InvalidOption {
        /// The option.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}
