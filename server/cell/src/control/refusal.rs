//! Why a command was refused: a stable snake_case [`RefusalCode`] for programs and a precise
//! message for people.
//!
//! The cell thread only produces [`Refused`] (plain `Copy` data, no allocation in the cycle);
//! the caller's thread turns it into a [`Refusal`] with its message.

use super::snapshot::{CellMode, FaultCause, StopCause};
use featherlift_core::settings::SettingsError;

/// Stable machine-readable refusal codes (the server puts [`RefusalCode::as_str`] on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RefusalCode {
    /// A command argument was out of range or not finite.
    InvalidArgument,
    /// The command does not apply in the current mode.
    WrongMode,
    /// A protective stop or fault is latched; reset first.
    StopLatched,
    /// Motion needs the enabling hold-to-run and there is none.
    NotEnabled,
    /// Another holder's enabling is alive.
    EnablingHeldByOther,
    /// The enabling lapsed; acquire it again.
    EnablingExpired,
    /// No valid calibration for the mounted loads.
    CalibrationInvalid,
    /// The residual at rest is not below Fmin/Mmin (or not verified yet).
    ResidualTooHigh,
    /// The arm is not at verified standstill.
    NotAtStandstill,
    /// No fit waiting for a decision.
    NothingPending,
    /// The part is not confirmed fastened.
    NotFastened,
    /// No fresh, healthy data from the robot or the sensor.
    DataNotFresh,
    /// The measured weight at rest does not match the declared loads.
    LoadMismatch,
    /// The robot's reported pose disagrees with the model.
    KinematicMismatch,
    /// The command queue is full.
    Busy,
    /// The cell thread did not answer in time.
    NoAnswer,
    /// The cell thread has stopped.
    CellStopped,
}

impl RefusalCode {
    /// The stable snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::InvalidArgument => "invalid_argument",
            Self::WrongMode => "wrong_mode",
            Self::StopLatched => "stop_latched",
            Self::NotEnabled => "not_enabled",
            Self::EnablingHeldByOther => "enabling_held_by_other",
            Self::EnablingExpired => "enabling_expired",
            Self::CalibrationInvalid => "calibration_invalid",
            Self::ResidualTooHigh => "residual_too_high",
            Self::NotAtStandstill => "not_at_standstill",
            Self::NothingPending => "nothing_pending",
            Self::NotFastened => "not_fastened",
            Self::DataNotFresh => "data_not_fresh",
            Self::LoadMismatch => "load_mismatch",
            Self::KinematicMismatch => "kinematic_mismatch",
            Self::Busy => "busy",
            Self::NoAnswer => "no_answer",
            Self::CellStopped => "cell_stopped",
        }
    }
}

/// A refused command: code and message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {message}", code.as_str())]
pub struct Refusal {
    /// Stable code.
    pub code: RefusalCode,
    /// What was wrong and what would be allowed.
    pub message: String,
    /// The structured reason it was built from (its values, for the wire).
    pub reason: Box<Refused>,
}

/// The structured reason, as the cell thread reports it (no heap data, so building one in the
/// cycle never allocates).
#[derive(Debug, Clone, PartialEq)]
pub enum Refused {
    /// Inertia tensor not finite, not symmetric or with a negative diagonal.
    InvalidInertia,
    /// Speed scale outside (0, 1].
    InvalidSpeedScale { value: f64 },
    /// Insertion axis zero or not finite.
    InvalidInsertionAxis,
    /// A declared load mass is not finite or outside (0, max].
    InvalidLoadMass {
        slot: &'static str,
        mass_kg: f64,
        max_kg: f64,
    },
    /// The weight measured at rest (reading − calibrated offset) differs from the declared
    /// loads' by more than the tolerance.
    LoadMismatch {
        declared_kg: f64,
        measured_kg: f64,
        tolerance_kg: f64,
    },
    /// Unload duration outside 5..=600 s.
    InvalidUnloadDuration { value_s: f64 },
    /// Thresholds failed validation.
    InvalidThresholds(SettingsError),
    /// Wrong number of calibration poses.
    InvalidPoseCount {
        count: usize,
        min: usize,
        max: usize,
    },
    /// A calibration pose had a non-finite joint value.
    NonFinitePose { index: usize },
    /// A calibration pose is outside the joint limits (with margin).
    PoseOutsideLimits { index: usize },
    /// A calibration pose lies in the singularity hold band: the arm could never reach it.
    PoseNearSingularity {
        index: usize,
        condition: f64,
        hold_condition: f64,
    },
    /// A calibration pose, or the declared carried boxes where the arm stands, would be closer
    /// than the margin to an obstacle.
    Collision {
        /// The calibration pose (None: the declaration at the present pose).
        index: Option<usize>,
        shape: featherlift_core::geometry::ShapeName,
        obstacle: featherlift_core::geometry::ShapeName,
        distance_m: f64,
        margin_m: f64,
    },
    /// `command` needs one of `allowed`, the cell is in `mode`.
    WrongMode {
        command: &'static str,
        allowed: &'static str,
        mode: CellMode,
    },
    /// A protective stop is latched.
    StopLatched { cause: StopCause },
    /// A fault is latched.
    FaultLatched { cause: FaultCause },
    /// Nothing to reset.
    NothingLatched,
    /// Motion needs the enabling.
    NotEnabled,
    /// Another holder has the enabling.
    EnablingHeldByOther { holder_id: u64 },
    /// The enabling of this holder lapsed `ago_ms` ago.
    EnablingExpired { ago_ms: f64 },
    /// No accepted calibration for the mounted loads.
    CalibrationMissing,
    /// The calibration belongs to other loads.
    CalibrationForOtherLoads,
    /// The accepted calibration failed its validity rule.
    CalibrationNotValid { r: f64, sigma_n: f64 },
    /// The residual at rest was not verified yet.
    ResidualNotVerified,
    /// The residual at rest is too high.
    ResidualTooHigh {
        force_n: f64,
        limit_n: f64,
        torque_nm: f64,
        limit_nm: f64,
    },
    /// Not at standstill.
    NotAtStandstill { speed_m_per_s: f64 },
    /// Calibration needs the stage before it.
    StageOrder { needed: &'static str },
    /// No pending fit.
    NothingPending,
    /// The fit could not be computed.
    FitFailed,
    /// Not fastened.
    NotFastened,
    /// Fastened: guiding would pull on the structure.
    Fastened,
    /// No payload calibration to unload.
    NoPayloadWeight,
    /// Data not fresh.
    DataNotFresh { what: &'static str },
    /// The reported flange pose disagrees with the model's forward kinematics.
    KinematicMismatch {
        position_mm: f64,
        rotation_deg: f64,
        likely_cause: &'static str,
    },
    /// Queue full.
    Busy,
    /// No answer within the timeout.
    NoAnswer { waited_ms: u64 },
    /// The thread stopped.
    CellStopped,
}

impl Refused {
    /// The stable code of this reason.
    pub fn code(&self) -> RefusalCode {
        use RefusalCode as C;
        match self {
            Self::InvalidSpeedScale { .. }
            | Self::InvalidInertia
            | Self::InvalidInsertionAxis
            | Self::InvalidLoadMass { .. }
            | Self::InvalidUnloadDuration { .. }
            | Self::InvalidThresholds(_)
            | Self::InvalidPoseCount { .. }
            | Self::NonFinitePose { .. }
            | Self::PoseOutsideLimits { .. }
            | Self::PoseNearSingularity { .. }
            | Self::Collision { .. } => C::InvalidArgument,
            Self::WrongMode { .. } | Self::NothingLatched | Self::StageOrder { .. } => C::WrongMode,
            Self::StopLatched { .. } | Self::FaultLatched { .. } => C::StopLatched,
            Self::NotEnabled => C::NotEnabled,
            Self::EnablingHeldByOther { .. } => C::EnablingHeldByOther,
            Self::EnablingExpired { .. } => C::EnablingExpired,
            Self::CalibrationMissing
            | Self::CalibrationForOtherLoads
            | Self::CalibrationNotValid { .. }
            | Self::FitFailed
            | Self::NoPayloadWeight => C::CalibrationInvalid,
            Self::ResidualNotVerified | Self::ResidualTooHigh { .. } => C::ResidualTooHigh,
            Self::NotAtStandstill { .. } => C::NotAtStandstill,
            Self::NothingPending => C::NothingPending,
            Self::NotFastened => C::NotFastened,
            Self::Fastened => C::WrongMode,
            Self::DataNotFresh { .. } => C::DataNotFresh,
            Self::LoadMismatch { .. } => C::LoadMismatch,
            Self::KinematicMismatch { .. } => C::KinematicMismatch,
            Self::Busy => C::Busy,
            Self::NoAnswer { .. } => C::NoAnswer,
            Self::CellStopped => C::CellStopped,
        }
    }

    /// The human-readable message.
    pub fn message(&self) -> String {
        match self {
            Self::InvalidSpeedScale { value } => format!("speed_scale {value} is outside 0 < s <= 1"),
            Self::InvalidInertia => {
                "the inertia tensor must be finite, symmetric, with a non-negative diagonal".into()
            }
            Self::InvalidInsertionAxis => "the insertion axis must be a finite, non-zero vector".into(),
            Self::InvalidLoadMass { slot, mass_kg, max_kg } => {
                format!("the declared {slot} mass {mass_kg} kg is outside 0 < mass <= {max_kg} kg")
            }
            Self::LoadMismatch { declared_kg, measured_kg, tolerance_kg } => format!(
                "the sensor weighs {measured_kg:.1} kg at rest but the declared loads weigh \
                 {declared_kg:.1} kg (tolerance {tolerance_kg:.1} kg): declare what is mounted \
                 (fixture and part) or take off what is not declared"
            ),
            Self::KinematicMismatch { position_mm, rotation_deg, likely_cause } => format!(
                "the robot reports its flange {position_mm:.2} mm / {rotation_deg:.2} deg from the \
                 model's forward kinematics of its joints (allowed 1 mm / 0.1 deg); likely cause: \
                 {likely_cause}"
            ),
            Self::InvalidUnloadDuration { value_s } => {
                format!("unload duration {value_s} s is outside 5..=600 s")
            }
            Self::InvalidThresholds(e) => format!("thresholds refused: {e}"),
            Self::InvalidPoseCount { count, min, max } => {
                format!("{count} calibration poses given; this stage needs {min}..={max}")
            }
            Self::NonFinitePose { index } => format!("calibration pose {index} has a non-finite joint value"),
            Self::PoseOutsideLimits { index } => {
                format!("calibration pose {index} is outside the joint limits (with margin)")
            }
            Self::PoseNearSingularity { index, condition, hold_condition } => format!(
                "calibration pose {index} is at a singularity (Jacobian condition {condition:.0}, \
                 hold at {hold_condition:.0}; e.g. A5 near 0): the arm cannot reach it, plan another pose"
            ),
            Self::Collision { index, shape, obstacle, distance_m, margin_m } => {
                let at = match index {
                    Some(i) => format!("at calibration pose {i}"),
                    None => "where the arm stands".into(),
                };
                format!(
                    "{at}, {shape} would be {:.1} mm from {obstacle} (clearance margin {:.1} mm)",
                    distance_m * 1000.0,
                    margin_m * 1000.0
                )
            }
            Self::WrongMode { command, allowed, mode } => {
                format!("{command} is allowed only in {allowed}; the cell is in {mode:?}")
            }
            Self::StopLatched { cause } => {
                format!("a protective stop is latched ({cause:?}); reset it first (re-arm only)")
            }
            Self::FaultLatched { cause } => format!("a fault is latched ({cause:?}); reset it first"),
            Self::NothingLatched => "no protective stop or fault is latched".into(),
            Self::NotEnabled => "motion needs the enabling hold-to-run; acquire it and keep the heartbeat".into(),
            Self::EnablingHeldByOther { holder_id } => {
                format!("the enabling is held by {holder_id}; it must be released or lapse first")
            }
            Self::EnablingExpired { ago_ms } => {
                format!("the enabling lapsed {ago_ms:.0} ms ago (heartbeat > 200 ms apart); acquire it again")
            }
            Self::CalibrationMissing => "no accepted calibration for the mounted fixture and payload".into(),
            Self::CalibrationForOtherLoads => {
                "the accepted calibration belongs to other loads than the mounted ones".into()
            }
            Self::CalibrationNotValid { r, sigma_n } => {
                format!("the calibration failed its validity rule (R {r:.4}, sigma {sigma_n:.3} N)")
            }
            Self::ResidualNotVerified => "the residual at rest is not verified; run verification first".into(),
            Self::ResidualTooHigh { force_n, limit_n, torque_nm, limit_nm } => format!(
                "residual at rest {force_n:.2} N / {torque_nm:.2} N·m is not below Fmin {limit_n} N / Mmin {limit_nm} N·m"
            ),
            Self::NotAtStandstill { speed_m_per_s } => {
                format!("the arm is not at standstill ({:.1} mm/s)", speed_m_per_s * 1000.0)
            }
            Self::StageOrder { needed } => format!("this calibration stage needs an accepted {needed} stage first"),
            Self::NothingPending => "no calibration result is waiting for a decision".into(),
            Self::FitFailed => "the calibration fit failed (degenerate poses or non-finite samples)".into(),
            Self::NotFastened => "the part is not confirmed fastened to the structure".into(),
            Self::Fastened => {
                "the part is fastened to the structure; declare the loads again (set_loads) once it is free".into()
            }
            Self::NoPayloadWeight => "no accepted payload calibration: the weight to unload is unknown".into(),
            Self::DataNotFresh { what } => format!("no fresh, healthy {what} data"),
            Self::Busy => "the cell's command queue is full; retry".into(),
            Self::NoAnswer { waited_ms } => format!("the cell thread did not answer within {waited_ms} ms"),
            Self::CellStopped => "the cell thread has stopped".into(),
        }
    }
}

impl From<Refused> for Refusal {
    fn from(reason: Refused) -> Self {
        Refusal {
            code: reason.code(),
            message: reason.message(),
            reason: Box::new(reason),
        }
    }
}
