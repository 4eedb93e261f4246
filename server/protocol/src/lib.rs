//! # featherlift-protocol
//!
//! The JSON wire types between the Featherlift server and its clients (the browser HMI and
//! headless API clients). Builds for wasm32 so the HMI decodes exactly what the server encodes.
//!
//! Units on the wire are the technician's: millimetres, degrees, newtons, newton-metres,
//! milliseconds; every field name carries its unit.

/// An API refusal: `{ "error": { "code", "message" } }`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorBody {
    /// The error itself.
    pub error: ErrorDetail,
}

/// A stable machine-readable code and a precise human-readable message.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorDetail {
    /// Stable code, snake_case, e.g. `lease_held_by_other`.
    pub code: String,
    /// What was wrong and what is allowed.
    pub message: String,
}
