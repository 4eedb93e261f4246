//! The variables of the `Featherlift` object: one table of name, OPC UA type, description (with
//! units and frame) and how the value is read from the telemetry frame.
//!
//! ```text
//!   TelemetryFrame (telemetry::sampler::current_frame) ──VARIABLES[i].read──▶ DataValue
//! ```
//! A value the telemetry does not have (no robot state yet; the external wrench before a
//! calibration) is published as NaN with status `BadWaitingForInitialData`, never as a number
//! that looks measured.

use featherlift_protocol::WireWrench;
use featherlift_protocol::telemetry::{Mode, TelemetryFrame};
use opcua::types::{DataTypeId, DataValue, StatusCode, Variant};

/// The OPC UA type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `String`.
    Text,
    /// `Boolean`.
    Flag,
    /// `Int64`.
    Integer,
    /// `Double`.
    Number,
    /// `Double[n]`.
    Numbers(u32),
}

impl Kind {
    /// The data type node.
    pub fn data_type(self) -> DataTypeId {
        match self {
            Kind::Text => DataTypeId::String,
            Kind::Flag => DataTypeId::Boolean,
            Kind::Integer => DataTypeId::Int64,
            Kind::Number | Kind::Numbers(_) => DataTypeId::Double,
        }
    }

    /// The array length, for arrays.
    pub fn array_length(self) -> Option<u32> {
        match self {
            Kind::Numbers(n) => Some(n),
            _ => None,
        }
    }
}

/// One variable of the `Featherlift` object.
#[derive(Debug, Clone, Copy)]
pub struct Spec {
    /// Browse and display name (and the last part of the node id, `Featherlift.<name>`).
    pub name: &'static str,
    /// Its type.
    pub kind: Kind,
    /// What it is, with units and frame.
    pub description: &'static str,
    /// Its value in a frame.
    pub read: fn(&TelemetryFrame) -> DataValue,
}

/// Every variable, in browse order.
pub const VARIABLES: [Spec; 12] = [
    Spec {
        name: "Mode",
        kind: Kind::Text,
        description: "The cell's mode: disconnected, idle, calibrating, verifying, hand_guiding, \
                      unloading, protective_stop or fault",
        read: |f| text(mode_name(&f.mode)),
    },
    Spec {
        name: "StopCause",
        kind: Kind::Text,
        description: "Code of the latched protective stop or fault (e.g. force_limit, requested, \
                      sensor_stale); empty when none is latched",
        read: |f| text(stop_cause(&f.mode)),
    },
    Spec {
        name: "ExternalForceN",
        kind: Kind::Numbers(3),
        description: "External force on the tool after gravity compensation, tool frame, X Y Z, N",
        read: |f| numbers(f.external_wrench_in_tool.map(|w| w.force_n)),
    },
    Spec {
        name: "ExternalForceMagnitudeN",
        kind: Kind::Number,
        description: "Magnitude of ExternalForceN, N",
        read: |f| number(f.external_wrench_in_tool.map(|w| norm(w.force_n))),
    },
    Spec {
        name: "ExternalTorqueNm",
        kind: Kind::Numbers(3),
        description: "External torque about the tool centre point after gravity compensation, \
                      tool frame, X Y Z, N·m",
        read: |f| numbers(f.external_wrench_in_tool.map(|w: WireWrench| w.torque_nm)),
    },
    Spec {
        name: "ExternalTorqueMagnitudeNm",
        kind: Kind::Number,
        description: "Magnitude of ExternalTorqueNm, N·m",
        read: |f| number(f.external_wrench_in_tool.map(|w| norm(w.torque_nm))),
    },
    Spec {
        name: "ToolPoseMm",
        kind: Kind::Numbers(6),
        description: "Tool pose in the robot base frame: X, Y, Z in mm, then A, B, C in degrees \
                      (KUKA convention: about Z, then Y', then X'')",
        read: |f| {
            numbers(f.tool_pose_in_base.map(|p| {
                let (x, a) = (p.position_mm, p.abc_deg);
                [x[0], x[1], x[2], a[0], a[1], a[2]]
            }))
        },
    },
    Spec {
        name: "JointsDeg",
        kind: Kind::Numbers(6),
        description: "Measured joint angles A1..A6, degrees (robot model convention)",
        read: |f| numbers(f.joints_deg),
    },
    Spec {
        name: "LeaseHolder",
        kind: Kind::Text,
        description: "User name holding the control lease; empty when nobody holds it",
        read: |f| text(f.lease_holder.as_deref().unwrap_or("")),
    },
    Spec {
        name: "CalibrationValid",
        kind: Kind::Flag,
        description: "True when an accepted calibration matches the mounted loads and the \
                      residual at rest is below Fmin",
        read: |f| DataValue::new_now(f.supervisor.calibration_valid),
    },
    Spec {
        name: "AssemblySessionId",
        kind: Kind::Integer,
        description: "Record id of the open assembly session (ids start at 1); 0 when none is open",
        read: |f| DataValue::new_now(f.open_assembly_id.unwrap_or(0)),
    },
    Spec {
        name: "SettingsChecksum",
        kind: Kind::Text,
        description: "SHA-256 of the force-following settings in force, hex (as GET /api/settings \
                      and the telemetry report it)",
        read: |f| text(&f.settings_checksum),
    },
];

/// The mode's name, as `/api/state` names it (`mode.kind`).
pub fn mode_name(mode: &Mode) -> &'static str {
    match mode {
        Mode::Disconnected => "disconnected",
        Mode::Idle => "idle",
        Mode::Calibrating { .. } => "calibrating",
        Mode::Verifying => "verifying",
        Mode::HandGuiding { .. } => "hand_guiding",
        Mode::Unloading { .. } => "unloading",
        Mode::ProtectiveStop { .. } => "protective_stop",
        Mode::Fault { .. } => "fault",
    }
}

/// The latched stop's or fault's cause code; empty when none is latched.
fn stop_cause(mode: &Mode) -> &str {
    match mode {
        Mode::ProtectiveStop { cause } | Mode::Fault { cause } => &cause.code,
        _ => "",
    }
}

fn text(s: &str) -> DataValue {
    DataValue::new_now(s)
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn number(value: Option<f64>) -> DataValue {
    match value {
        Some(v) => DataValue::new_now(v),
        None => DataValue::new_now_status(f64::NAN, StatusCode::BadWaitingForInitialData),
    }
}

fn numbers<const N: usize>(values: Option<[f64; N]>) -> DataValue {
    match values {
        Some(v) => DataValue::new_now(Variant::from(&v[..])),
        None => DataValue::new_now_status(
            Variant::from(&[f64::NAN; N][..]),
            StatusCode::BadWaitingForInitialData,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use featherlift_protocol::calibration::{Phase, Stage};
    use featherlift_protocol::motion::GuidingSubMode;
    use featherlift_protocol::telemetry::{Cause, UnloadPhase};

    #[test]
    fn every_mode_is_named_as_the_api_names_it() {
        let cause = Cause::new("force_limit", "", Default::default());
        let modes = [
            Mode::Disconnected,
            Mode::Idle,
            Mode::Calibrating {
                stage: Stage::Fixture,
                pose_index: 0,
                pose_count: 3,
                phase: Phase::Moving,
            },
            Mode::Verifying,
            Mode::HandGuiding {
                sub_mode: GuidingSubMode::Free,
                speed_scale: 1.0,
            },
            Mode::Unloading {
                phase: UnloadPhase::Ramping,
            },
            Mode::ProtectiveStop {
                cause: cause.clone(),
            },
            Mode::Fault { cause },
        ];
        for mode in &modes {
            let json = serde_json::to_value(mode).unwrap();
            assert_eq!(json["kind"], mode_name(mode), "{json}");
        }
        assert_eq!(stop_cause(&modes[6]), "force_limit");
        assert_eq!(stop_cause(&modes[1]), "");
    }

    #[test]
    fn names_are_unique_and_arrays_have_their_length() {
        let mut names: Vec<&str> = VARIABLES.iter().map(|v| v.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), VARIABLES.len());
        assert_eq!(
            numbers(Some([1.0, 2.0, 3.0])).status,
            Some(StatusCode::Good)
        );
        let missing = numbers::<6>(None);
        assert_eq!(missing.status, Some(StatusCode::BadWaitingForInitialData));
        let Some(Variant::Array(array)) = missing.value else {
            panic!("not an array: {missing:?}")
        };
        assert_eq!(array.values.len(), 6);
    }
}
