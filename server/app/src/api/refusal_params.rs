//! The cell's refusals as data: each [`Refused`] reason's values as [`Params`] (and, for a
//! latched stop or fault, the message naming the decoded cause).

use crate::lease::LeaseError;
use crate::telemetry::causes::{fault_cause, pose_mismatch, stop_cause};
use featherlift_cell::control::{CellMode, Refused};
use featherlift_core::settings::SettingsError;
use featherlift_protocol::Params;
use featherlift_protocol::telemetry::Cause;

/// What the wire carries of a refusal besides its code and reason.
#[derive(Debug)]
pub struct Wire {
    /// The values.
    pub params: Params,
    /// A message replacing the cell's, when the server writes it better (a decoded cause).
    pub message: Option<String>,
}

/// The lease holder, named.
pub fn lease_holder(e: &LeaseError) -> Params {
    match e {
        LeaseError::HeldByOther { holder } => Params::named(holder.clone()),
        _ => Params::default(),
    }
}

/// A settings refusal's values: the value and its range, or the pair out of order.
pub fn settings_params(e: &SettingsError) -> Params {
    match *e {
        SettingsError::NotFinite { value, .. } => Params {
            value: Some(value),
            ..Params::default()
        },
        SettingsError::OutOfRange {
            value, min, max, ..
        } => Params {
            value: Some(value),
            min: Some(min),
            max: Some(max),
            ..Params::default()
        },
        SettingsError::OutOfRangeOrNegative { value, max, .. } => Params {
            value: Some(value),
            min: Some(0.0),
            max: Some(max),
            ..Params::default()
        },
        SettingsError::NotLess {
            lower,
            upper_field,
            upper,
            ..
        } => Params {
            value: Some(lower),
            limit: Some(upper),
            other: Some(upper_field.to_owned()),
            ..Params::default()
        },
    }
}

/// The snake_case name of a cell mode, as telemetry's `mode.kind`.
pub fn mode_kind(mode: &CellMode) -> &'static str {
    match mode {
        CellMode::Disconnected => "disconnected",
        CellMode::Idle => "idle",
        CellMode::Calibrating { .. } => "calibrating",
        CellMode::Verifying => "verifying",
        CellMode::HandGuiding { .. } => "hand_guiding",
        CellMode::Unloading { .. } => "unloading",
        CellMode::ProtectiveStop { .. } => "protective_stop",
        CellMode::Fault { .. } => "fault",
    }
}

/// The snake_case kind of a wire mode.
pub fn wire_mode_kind(mode: &featherlift_protocol::telemetry::Mode) -> &'static str {
    use featherlift_protocol::telemetry::Mode as M;
    match mode {
        M::Disconnected => "disconnected",
        M::Idle => "idle",
        M::Calibrating { .. } => "calibrating",
        M::Verifying => "verifying",
        M::HandGuiding { .. } => "hand_guiding",
        M::Unloading { .. } => "unloading",
        M::ProtectiveStop { .. } => "protective_stop",
        M::Fault { .. } => "fault",
    }
}

fn index(i: usize) -> Params {
    Params {
        index: Some(i as u64),
        ..Params::default()
    }
}

fn latched(cause: Cause, what: &str, then: &str) -> Wire {
    let message = format!("{what} is latched ({}); {then}", cause.message);
    let params = Params {
        name: Some(cause.code),
        ..cause.params
    };
    Wire {
        params,
        message: Some(message),
    }
}

/// The values of `r` on the wire.
pub fn wire(r: &Refused) -> Wire {
    use Refused as R;
    let params = match r {
        R::InvalidSpeedScale { value } => Params::range(*value, 0.0, 1.0, ""),
        R::InvalidLoadMass {
            slot,
            mass_kg,
            max_kg,
        } => Params {
            name: Some((*slot).to_owned()),
            ..Params::range(*mass_kg, 0.0, *max_kg, "kg")
        },
        R::LoadMismatch {
            declared_kg,
            measured_kg,
            tolerance_kg,
        } => Params {
            target: Some(*declared_kg),
            ..Params::over(*measured_kg, *tolerance_kg, "kg")
        },
        R::InvalidUnloadDuration { value_s } => Params::range(*value_s, 5.0, 600.0, "s"),
        R::InvalidThresholds(e) => settings_params(e),
        R::InvalidPoseCount { count, min, max } => Params {
            count: Some(*count as u64),
            min: Some(*min as f64),
            max: Some(*max as f64),
            ..Params::default()
        },
        R::NonFinitePose { index: i } | R::PoseOutsideLimits { index: i } => index(*i),
        R::PoseNearSingularity {
            index: i,
            condition,
            hold_condition,
        } => Params {
            value: Some(*condition),
            limit: Some(*hold_condition),
            ..index(*i)
        },
        R::Collision {
            index: i,
            shape,
            obstacle,
            distance_m,
            margin_m,
        } => Params {
            index: i.map(|i| i as u64),
            name: Some(shape.to_string()),
            other: Some(obstacle.to_string()),
            ..Params::over(distance_m * 1000.0, margin_m * 1000.0, "mm")
        },
        R::WrongMode {
            command,
            allowed,
            mode,
        } => Params {
            name: Some((*command).to_owned()),
            other: Some((*allowed).to_owned()),
            mode: Some(mode_kind(mode).to_owned()),
            ..Params::default()
        },
        R::StopLatched { cause } => {
            return latched(
                stop_cause(cause),
                "a protective stop",
                "reset it first (re-arm only)",
            );
        }
        R::FaultLatched { cause } => {
            return latched(fault_cause(cause), "a fault", "reset it first");
        }
        R::EnablingHeldByOther { holder_id } => Params {
            index: Some(*holder_id),
            ..Params::default()
        },
        R::EnablingExpired { ago_ms } => Params::over(*ago_ms, 200.0, "ms"),
        R::CalibrationNotValid { r, sigma_n } => Params {
            value: Some(*r),
            value2: Some(*sigma_n),
            unit2: Some("N".into()),
            ..Params::default()
        },
        R::ResidualTooHigh {
            force_n,
            limit_n,
            torque_nm,
            limit_nm,
        } => Params {
            value2: Some(*torque_nm),
            limit2: Some(*limit_nm),
            unit2: Some("N·m".into()),
            ..Params::over(*force_n, *limit_n, "N")
        },
        R::NotAtStandstill { speed_m_per_s } => Params {
            value: Some(speed_m_per_s * 1000.0),
            unit: Some("mm/s".into()),
            ..Params::default()
        },
        R::StageOrder { needed } => Params::named(*needed),
        R::DataNotFresh { what } => Params::named(*what),
        R::KinematicMismatch {
            position_mm,
            rotation_deg,
            ..
        } => pose_mismatch(*position_mm, *rotation_deg),
        R::NoAnswer { waited_ms } => Params {
            value: Some(*waited_ms as f64),
            unit: Some("ms".into()),
            ..Params::default()
        },
        R::InvalidInertia
        | R::InvalidInsertionAxis
        | R::NothingLatched
        | R::NotEnabled
        | R::CalibrationMissing
        | R::CalibrationForOtherLoads
        | R::ResidualNotVerified
        | R::NothingPending
        | R::FitFailed
        | R::NotFastened
        | R::Fastened
        | R::NoPayloadWeight
        | R::Busy
        | R::CellStopped => Params::default(),
    };
    Wire {
        params,
        message: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::error::ApiError;
    use featherlift_cell::control::{Refusal, StopCause, sample_reasons};

    #[test]
    fn every_cell_refusal_carries_its_reason_and_the_values_its_message_names() {
        for r in sample_reasons() {
            let e = ApiError::from(Refusal::from(r.clone()));
            assert_eq!(e.reason.as_deref(), Some(r.reason()), "{r:?}");
            use featherlift_protocol::codes::{REFUSAL_CODES, REFUSAL_REASONS};
            assert!(REFUSAL_REASONS.contains(&r.reason()), "{r:?} not listed");
            assert!(REFUSAL_CODES.contains(&e.code.as_str()), "{r:?} not listed");
            let digits = e.message.chars().any(|c| c.is_ascii_digit());
            assert!(
                !digits || !e.params.is_empty(),
                "{r:?}: the message has numbers the params lack: {}",
                e.message
            );
            assert!(
                !e.message.contains(" { "),
                "{r:?}: Debug output: {}",
                e.message
            );
        }
    }

    #[test]
    fn a_latched_stop_is_named_decoded() {
        let r = Refused::StopLatched {
            cause: StopCause::SensorOverload {
                status: 0x8002_0000,
                axis: 2,
                value: 18_000.0,
                range: 18_000.0,
            },
        };
        let e = ApiError::from(Refusal::from(r));
        assert_eq!(e.code, "stop_latched");
        assert_eq!(e.params.name.as_deref(), Some("sensor_overload"));
        assert_eq!(e.params.axis.as_deref(), Some("Fz"));
        assert!(
            e.message.contains("sensor overload: Fz 18000.0 N"),
            "{}",
            e.message
        );
        assert!(!e.message.contains("2147614720"), "{}", e.message);
    }
}
