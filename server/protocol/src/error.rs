//! Refusals: `{ "error": { "code", "message", "field"?, "reason"?, "params"? } }` with a stable
//! snake_case code.
//!
//! A refused request changes nothing. The code is for programs (it never changes meaning), the
//! message is for people (what was wrong, the value, what is allowed, in English); `field`,
//! `reason` and `params` carry the same facts as data, so a program writes its own sentence in
//! its own language without reading the message.

use crate::params::Params;
use serde::{Deserialize, Serialize};

/// An API refusal: `{ "error": { "code", "message", "field"?, "reason"?, "params"? } }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ErrorBody {
    /// The error itself.
    pub error: ErrorDetail,
}

/// A stable machine-readable code and a precise human-readable message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ErrorDetail {
    /// Stable code, snake_case, e.g. `lease_held_by_other` (see [`ErrorCode`]; the cell's own
    /// refusal codes such as `stop_latched` or `not_enabled` also appear here).
    pub code: String,
    /// What was wrong and what is allowed, in English.
    pub message: String,
    /// The request's field the refusal is about (a body field such as `speed_scale`, a path
    /// parameter, a setting), where one applies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// The precise rule that refused, stable snake_case, where a code has several (e.g.
    /// `invalid_argument` with `invalid_speed_scale`, `wrong_mode` with `nothing_latched`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The values: what was given or measured, the limit or range, the unit.
    #[serde(default, skip_serializing_if = "Params::is_empty")]
    pub params: Params,
}

impl ErrorBody {
    /// Builds a body from a code and a message.
    pub fn new(code: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            error: ErrorDetail {
                code: code.into(),
                message: message.into(),
                field: None,
                reason: None,
                params: Params::default(),
            },
        }
    }
}

macro_rules! codes {
    ($($(#[$doc:meta])* $variant:ident => $text:literal,)*) => {
        /// The server's own stable error codes (the cell adds its refusal codes, see
        /// [`ErrorDetail::code`]).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum ErrorCode { $($(#[$doc])* $variant,)* }

        impl ErrorCode {
            /// Every code, for documentation and tests.
            pub const ALL: &'static [ErrorCode] = &[$(ErrorCode::$variant,)*];

            /// The stable snake_case text.
            pub fn as_str(self) -> &'static str {
                match self { $(ErrorCode::$variant => $text,)* }
            }
        }
    };
}

codes! {
    /// No valid session (missing, expired or revoked token).
    Unauthenticated => "unauthenticated",
    /// The session's role may not do this.
    Forbidden => "forbidden",
    /// Wrong user name or password.
    BadCredentials => "bad_credentials",
    /// Too many failed logins; wait.
    TooManyAttempts => "too_many_attempts",
    /// Every password hasher is busy with other sign-ins; try again in a moment.
    TooManyLogins => "too_many_logins",
    /// The body is not valid JSON for this endpoint (syntax, types, unknown fields).
    MalformedBody => "malformed_body",
    /// The body is larger than the limit.
    BodyTooLarge => "body_too_large",
    /// A number is NaN or infinite, or a value is out of its allowed range.
    InvalidValue => "invalid_value",
    /// A path parameter does not parse as its type (e.g. a non-integer id); the message names
    /// the parameter and the value.
    InvalidPath => "invalid_path",
    /// No such object.
    NotFound => "not_found",
    /// Another session holds the control lease.
    LeaseHeldByOther => "lease_held_by_other",
    /// This command needs the control lease and the caller does not hold it.
    LeaseRequired => "lease_required",
    /// The lease id in the request header is missing or stale.
    LeaseTokenInvalid => "lease_token_invalid",
    /// A heartbeat asked to keep an enabling (hold-to-run) that is not alive any more (it
    /// lapsed, was released, or a stop ended it): nothing changed; release the button and press
    /// it again (`press: true`).
    EnablingLapsed => "enabling_lapsed",
    /// The change is not safe while the arm is guided or moving.
    UnsafeWhileMoving => "unsafe_while_moving",
    /// The request conflicts with the current state (e.g. a session already open).
    Conflict => "conflict",
    /// A calibration decision named a result that is not the one waiting for a decision (older,
    /// already decided, or unknown): nothing changed; read the pending result and decide that.
    StaleCalibration => "stale_calibration",
    /// A settings confirmation named a proposal that is not the one waiting (replaced,
    /// withdrawn, applied, or never made), or another checksum: nothing changed.
    StaleSettingsProposal => "stale_settings_proposal",
    /// The engineer who proposed a settings change confirmed it away from a cell-side station:
    /// a second engineer confirms it, or the proposer at a station.
    SecondPersonRequired => "second_person_required",
    /// Only on the simulated cell.
    SimulationOnly => "simulation_only",
    /// The store could not make the record durable; nothing was acknowledged.
    StoreUnavailable => "store_unavailable",
    /// The Origin (or Referer) of a state-changing request or a WebSocket upgrade is neither
    /// the server's own nor in `http.allowed_origins`.
    OriginNotAllowed => "origin_not_allowed",
    /// Taking the control lease or pressing the enabling from an address that is not a
    /// cell-side station (`[stations] allowed`); from there one may watch and send STOP.
    StationNotAllowed => "station_not_allowed",
    /// A setting outside its hard bound in `config/safety-bounds.toml` (the risk assessment's):
    /// nothing changed; the message names the field, the value and the bound.
    OutsideSafetyBounds => "outside_safety_bounds",
    /// The request's Host is not one of the names the server answers to (`http.allowed_hosts`).
    HostNotAllowed => "host_not_allowed",
    /// A request to the telemetry WebSocket route that is not a valid WebSocket upgrade.
    UpgradeRequired => "upgrade_required",
    /// Something unexpected failed on the server (logged there).
    Internal => "internal",
    /// The session's recording cannot be read: recording is off, or its file is gone or
    /// unreadable.
    RecordingUnavailable => "recording_unavailable",
}
