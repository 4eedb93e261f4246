//! # featherlift-protocol
//!
//! The JSON wire types between the Featherlift server and its clients (the browser HMI and
//! headless API clients). Builds for wasm32 so the HMI decodes exactly what the server encodes.
//!
//! Units on the wire are the technician's: millimetres, degrees, newtons, newton-metres,
//! milliseconds; every field name carries its unit. Poses are `[x, y, z]` mm plus KUKA
//! `[A, B, C]` degrees (Z-Y'-X''), in the robot base frame.
//!
//! How a client talks to the server:
//! - REST under `/api/…` (see `GET /api/openapi.json`): request and response bodies are the
//!   structs of this crate; every request body rejects unknown fields.
//! - Authentication: `POST /api/session` answers a [`auth::LoginResponse`] and sets the
//!   `featherlift_session` cookie (HttpOnly, SameSite=Strict). Headless clients may send the token
//!   as `Authorization: Bearer <token>` instead. Tokens never travel in URLs.
//! - Motion-affecting commands also carry the control lease id in the [`lease::LEASE_HEADER`]
//!   header (see [`lease`]).
//! - Telemetry: a WebSocket at `/api/telemetry` (see [`telemetry`] for the frame format).
//! - Every refusal is an [`ErrorBody`] with a stable [`ErrorCode`].

pub mod assembly;
pub mod auth;
pub mod calibration;
pub mod codes;
pub mod collision;
pub mod error;
pub mod lease;
pub mod loads;
pub mod motion;
pub mod params;
pub mod settings;
pub mod telemetry;

pub use error::{ErrorBody, ErrorCode, ErrorDetail};
pub use params::Params;

/// A point or vector in millimetres, `[x, y, z]`.
pub type Mm3 = [f64; 3];

/// A force in newtons and a torque in newton-metres, each `[x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct WireWrench {
    /// Force, N.
    pub force_n: [f64; 3],
    /// Torque, N·m.
    pub torque_nm: [f64; 3],
}

/// A pose in the robot base frame: position in mm, orientation as KUKA A, B, C in degrees.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct WirePose {
    /// Position `[x, y, z]`, mm.
    pub position_mm: [f64; 3],
    /// KUKA `[A, B, C]` (rotation about Z, then Y', then X''), degrees.
    pub abc_deg: [f64; 3],
}

/// `GET /api/health`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Health {
    /// Always `"ok"` when the server answers.
    pub status: String,
    /// The server's version.
    pub version: String,
    /// True when the cell is simulated (the virtual hand exists only then).
    pub simulated: bool,
    /// True when the store is writable and the audit trail is healthy.
    pub store_ok: bool,
    /// The SCHED_FIFO priority the cell thread runs at; `null` when it runs on normal
    /// scheduling (the system refused real-time priority, or none is configured), where the
    /// host's load can delay the robot's answers.
    #[serde(default)]
    pub cell_fifo_priority: Option<u8>,
    /// The audit trail's newest row: its sequence number and MAC. A copy kept elsewhere (a
    /// supervisor's log, an assembly record) shows a truncated or replaced trail: the trail
    /// must still hold that row with that MAC. `null` before the first row.
    #[serde(default)]
    pub audit_head: Option<AuditHead>,
}

/// The newest row of the audit trail at some moment.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AuditHead {
    /// Its sequence number (the first row is 1).
    pub seq: i64,
    /// Its MAC (HMAC-SHA256 under the cell's audit key, over its fields and the previous
    /// row's MAC), 64 hex digits.
    pub hash: String,
}

/// True when every number is finite (used by both sides to check bodies).
pub fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}
