//! The API's refusals: an HTTP status plus `{ "error": { "code", "message" } }`.
//!
//! User errors are returned as they are; internal errors are logged once here and answered
//! with a generic message.

use crate::lease::LeaseError;
use crate::store::StoreError;
use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use featherlift_cell::control::{Refusal, RefusalCode};
use featherlift_protocol::{ErrorBody, ErrorCode};

/// A refused request.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// HTTP status.
    pub status: StatusCode,
    /// Stable code.
    pub code: String,
    /// Precise message.
    pub message: String,
}

impl ApiError {
    /// A refusal with one of the server's codes.
    pub fn new(status: StatusCode, code: ErrorCode, message: impl Into<String>) -> Self {
        Self {
            status,
            code: code.as_str().to_owned(),
            message: message.into(),
        }
    }

    /// 401.
    pub fn unauthenticated() -> Self {
        Self::new(
            StatusCode::UNAUTHORIZED,
            ErrorCode::Unauthenticated,
            "sign in first (no valid session: missing, expired or revoked)",
        )
    }

    /// 403 for a role.
    pub fn forbidden(role: &str, action: &str, allowed: &str) -> Self {
        Self::new(
            StatusCode::FORBIDDEN,
            ErrorCode::Forbidden,
            format!("role {role} may not {action}; allowed: {allowed}"),
        )
    }

    /// 400 for a value out of range.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, ErrorCode::InvalidValue, message)
    }

    /// 404.
    pub fn not_found(what: impl Into<String>) -> Self {
        Self::new(
            StatusCode::NOT_FOUND,
            ErrorCode::NotFound,
            format!("{} does not exist", what.into()),
        )
    }

    /// 409.
    pub fn conflict(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(ErrorBody::new(self.code, self.message))).into_response()
    }
}

impl From<Refusal> for ApiError {
    fn from(refusal: Refusal) -> Self {
        let status = match refusal.code {
            RefusalCode::InvalidArgument => StatusCode::BAD_REQUEST,
            RefusalCode::Busy | RefusalCode::NoAnswer | RefusalCode::CellStopped => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            _ => StatusCode::CONFLICT,
        };
        Self {
            status,
            code: refusal.code.as_str().to_owned(),
            message: refusal.message,
        }
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        if let StoreError::AssemblyOpen { .. } = e {
            return Self::conflict(ErrorCode::Conflict, e.to_string());
        }
        tracing::error!(error = %e, "store error");
        let message = match &e {
            StoreError::QueueFull { .. } => e.to_string(),
            _ => "the store could not make the record durable; nothing was acknowledged".to_owned(),
        };
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::StoreUnavailable,
            message,
        )
    }
}

impl From<LeaseError> for ApiError {
    fn from(e: LeaseError) -> Self {
        let code = match e {
            LeaseError::HeldByOther { .. } => ErrorCode::LeaseHeldByOther,
            LeaseError::NotHeld => ErrorCode::LeaseRequired,
            LeaseError::BadToken => ErrorCode::LeaseTokenInvalid,
        };
        Self::conflict(code, e.to_string())
    }
}

/// Handler result.
pub type ApiResult<T> = Result<T, ApiError>;
