//! Motion commands: guiding, unload, protective stop and reset, and the simulated cell's
//! virtual hand. Every one but the protective stop needs the control lease
//! ([`crate::lease::LEASE_HEADER`]).

use serde::{Deserialize, Serialize};

/// How guiding maps the hand wrench to motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GuidingSubMode {
    /// All six axes follow the hand.
    Free,
    /// Translation only.
    TranslationOnly,
    /// Rotation about the tool centre point only.
    RotationOnly,
    /// Any subset of the six axes locked.
    Locks {
        /// The locks.
        locks: crate::settings::WireAxisLocks,
    },
    /// Pin locating: translation only along one tool axis.
    Insertion {
        /// The insertion direction in the tool frame (any non-zero length).
        axis_in_tool: [f64; 3],
    },
}

/// `POST /api/guiding/start`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct GuidingStart {
    /// The sub-mode.
    pub sub_mode: GuidingSubMode,
    /// Fraction of the speed limits, 0 < s ≤ 1 (default 1).
    #[serde(default)]
    pub speed_scale: Option<f64>,
}

/// `POST /api/unload/start`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct UnloadStart {
    /// Ramp duration, s (5..=600).
    pub duration_s: f64,
}

/// `POST /api/stop` (any signed-in user; always works).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StopRequest {
    /// Why (for the audit trail), ≤ 200 characters.
    #[serde(default)]
    pub reason: String,
}

/// `POST /api/sim/hand` (simulation only, operator with lease): push the part with a wrench at
/// a point for a while, as a technician's hands would. All zero lets go.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct VirtualHand {
    /// Force in the robot base frame, N (each |f| <= 2000).
    pub force_in_base_n: [f64; 3],
    /// A free torque in the robot base frame, N·m (each |t| <= 500; default zero).
    #[serde(default)]
    pub torque_in_base_nm: [f64; 3],
    /// Where the force acts, in the outermost load's own frame (payload, else fixture), mm
    /// (each |p| <= 3000).
    pub point_in_load_mm: [f64; 3],
    /// How long, ms (1..=60000).
    pub duration_ms: u64,
}

/// A successful command: the cell's mode right after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CommandAccepted {
    /// The cell's mode after the command, as in [`crate::telemetry::Mode`].
    pub mode: crate::telemetry::Mode,
    /// The audit-trail sequence number of the durable record of this command.
    pub audit_seq: i64,
}

/// The answer to `POST /api/sim/hand`: the audit-trail sequence number of the act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct VirtualHandAck {
    /// The audit-trail sequence number of the durable record of the push.
    pub audit_seq: i64,
}

#[cfg(test)]
mod float_round_trip_tests {
    use super::UnloadStart;

    /// A number that decodes must re-encode to the same number (no silent loss between client
    /// and server): serde_json's default float parser can land one ulp off on long mantissas
    /// (`4111111111111250` re-encodes as `4111111111111250.0`, which the default parser reads
    /// as 4111111111111249.5).
    #[test]
    fn a_decoded_number_re_encodes_to_itself() {
        for text in [
            r#"{"duration_s": 4111111111111250}"#,
            r#"{"duration_s": 41111111111111111250}"#,
            r#"{"duration_s": 5.000000000000001}"#,
            r#"{"duration_s": 0.30000000000000004}"#,
            r#"{"duration_s": 123456789012345678901234567890}"#,
        ] {
            let first: UnloadStart = serde_json::from_str(text).unwrap();
            let again: UnloadStart =
                serde_json::from_str(&serde_json::to_string(&first).unwrap()).unwrap();
            assert_eq!(
                first.duration_s.to_bits(),
                again.duration_s.to_bits(),
                "{text}"
            );
        }
    }
}
