//! The precise rule behind a [`Refused`]: a stable snake_case reason (several reasons share one
//! [`super::refusal::RefusalCode`]) and the command field it is about, where one applies.

use super::refusal::Refused;

impl Refused {
    /// The stable snake_case name of this rule (the server puts it on the wire as `reason`).
    pub fn reason(&self) -> &'static str {
        match self {
            Self::InvalidInertia => "invalid_inertia",
            Self::InvalidSpeedScale { .. } => "invalid_speed_scale",
            Self::InvalidInsertionAxis => "invalid_insertion_axis",
            Self::InvalidLoadMass { .. } => "invalid_load_mass",
            Self::LoadMismatch { .. } => "load_mismatch",
            Self::InvalidUnloadDuration { .. } => "invalid_unload_duration",
            Self::InvalidThresholds(_) => "invalid_thresholds",
            Self::InvalidPoseCount { .. } => "invalid_pose_count",
            Self::NonFinitePose { .. } => "non_finite_pose",
            Self::PoseOutsideLimits { .. } => "pose_outside_limits",
            Self::PoseNearSingularity { .. } => "pose_near_singularity",
            Self::Collision { .. } => "collision",
            Self::WrongMode { .. } => "wrong_mode",
            Self::StopLatched { .. } => "stop_latched",
            Self::FaultLatched { .. } => "fault_latched",
            Self::NothingLatched => "nothing_latched",
            Self::NotEnabled => "not_enabled",
            Self::EnablingHeldByOther { .. } => "enabling_held_by_other",
            Self::EnablingExpired { .. } => "enabling_expired",
            Self::CalibrationMissing => "calibration_missing",
            Self::CalibrationForOtherLoads => "calibration_for_other_loads",
            Self::CalibrationNotValid { .. } => "calibration_not_valid",
            Self::ResidualNotVerified => "residual_not_verified",
            Self::ResidualTooHigh { .. } => "residual_too_high",
            Self::NotAtStandstill { .. } => "not_at_standstill",
            Self::StageOrder { .. } => "stage_order",
            Self::NothingPending => "nothing_pending",
            Self::FitFailed => "fit_failed",
            Self::NotFastened => "not_fastened",
            Self::Fastened => "fastened",
            Self::NoPayloadWeight => "no_payload_weight",
            Self::DataNotFresh { .. } => "data_not_fresh",
            Self::KinematicMismatch { .. } => "kinematic_mismatch",
            Self::Busy => "busy",
            Self::NoAnswer { .. } => "no_answer",
            Self::CellStopped => "cell_stopped",
        }
    }

    /// The command's field the refusal is about, where one applies.
    pub fn field(&self) -> Option<&'static str> {
        use featherlift_core::settings::SettingsError as E;
        match self {
            Self::InvalidInertia => Some("inertia_kg_m2"),
            Self::InvalidSpeedScale { .. } => Some("speed_scale"),
            Self::InvalidInsertionAxis => Some("axis_in_tool"),
            Self::InvalidLoadMass { .. } => Some("mass_kg"),
            Self::InvalidUnloadDuration { .. } => Some("duration_s"),
            Self::InvalidThresholds(
                E::NotFinite { field, .. }
                | E::OutOfRange { field, .. }
                | E::OutOfRangeOrNegative { field, .. },
            ) => Some(field),
            Self::InvalidThresholds(E::NotLess { lower_field, .. }) => Some(lower_field),
            Self::InvalidPoseCount { .. }
            | Self::NonFinitePose { .. }
            | Self::PoseOutsideLimits { .. }
            | Self::PoseNearSingularity { .. } => Some("poses"),
            Self::Collision { index: Some(_), .. } => Some("poses"),
            _ => None,
        }
    }
}

/// Every reason, one sample each (tests and documentation).
pub fn sample_reasons() -> Vec<Refused> {
    use super::snapshot::{CellMode, FaultCause, StopCause};
    use featherlift_core::geometry::ShapeName;
    use featherlift_core::settings::SettingsError;
    vec![
        Refused::InvalidInertia,
        Refused::InvalidSpeedScale { value: 2.0 },
        Refused::InvalidInsertionAxis,
        Refused::InvalidLoadMass {
            slot: "payload",
            mass_kg: -1.0,
            max_kg: 400.0,
        },
        Refused::LoadMismatch {
            declared_kg: 100.0,
            measured_kg: 140.0,
            tolerance_kg: 5.0,
        },
        Refused::InvalidUnloadDuration { value_s: 2.0 },
        Refused::InvalidThresholds(SettingsError::OutOfRange {
            field: "force_max_n",
            value: 9000.0,
            min: 0.0,
            max: 7200.0,
        }),
        Refused::InvalidPoseCount {
            count: 2,
            min: 6,
            max: 24,
        },
        Refused::NonFinitePose { index: 3 },
        Refused::PoseOutsideLimits { index: 4 },
        Refused::PoseNearSingularity {
            index: 1,
            condition: 900.0,
            hold_condition: 500.0,
        },
        Refused::Collision {
            index: Some(2),
            shape: ShapeName::new("payload"),
            obstacle: ShapeName::new("structure"),
            distance_m: 0.02,
            margin_m: 0.05,
        },
        Refused::WrongMode {
            command: "start_guiding",
            allowed: "Idle",
            mode: CellMode::Verifying,
        },
        Refused::StopLatched {
            cause: StopCause::ForceLimit {
                force_n: 130.0,
                limit_n: 120.0,
            },
        },
        Refused::FaultLatched {
            cause: FaultCause::SensorLinkLost,
        },
        Refused::NothingLatched,
        Refused::NotEnabled,
        Refused::EnablingHeldByOther { holder_id: 7 },
        Refused::EnablingExpired { ago_ms: 340.0 },
        Refused::CalibrationMissing,
        Refused::CalibrationForOtherLoads,
        Refused::CalibrationNotValid {
            r: 0.9,
            sigma_n: 3.2,
        },
        Refused::ResidualNotVerified,
        Refused::ResidualTooHigh {
            force_n: 12.0,
            limit_n: 10.0,
            torque_nm: 1.0,
            limit_nm: 2.0,
        },
        Refused::NotAtStandstill {
            speed_m_per_s: 0.012,
        },
        Refused::StageOrder { needed: "fixture" },
        Refused::NothingPending,
        Refused::FitFailed,
        Refused::NotFastened,
        Refused::Fastened,
        Refused::NoPayloadWeight,
        Refused::DataNotFresh { what: "sensor" },
        Refused::KinematicMismatch {
            position_mm: 3.0,
            rotation_deg: 0.05,
            likely_cause: "robot geometry",
        },
        Refused::Busy,
        Refused::NoAnswer { waited_ms: 500 },
        Refused::CellStopped,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn every_reason_is_distinct_and_snake_case() {
        let samples = sample_reasons();
        let reasons: HashSet<_> = samples.iter().map(Refused::reason).collect();
        assert_eq!(
            reasons.len(),
            samples.len(),
            "a reason is missing or repeated"
        );
        for r in reasons {
            assert!(r.chars().all(|c| c.is_ascii_lowercase() || c == '_'), "{r}");
        }
    }
}
