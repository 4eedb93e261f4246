//! The API's refusals: an HTTP status plus `{ "error": { "code", "message", "field"?, "reason"?,
//! "params"? } }`.
//!
//! User errors are returned as they are; internal errors are logged once here and answered
//! with a generic message.

use crate::lease::LeaseError;
use crate::store::StoreError;
use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use featherlift_cell::control::{Refusal, RefusalCode};
use featherlift_protocol::{ErrorBody, ErrorCode, ErrorDetail, Params};

/// A refused request.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// HTTP status.
    pub status: StatusCode,
    /// Stable code.
    pub code: String,
    /// Precise message.
    pub message: String,
    /// The request's field it is about, where one applies.
    pub field: Option<String>,
    /// The precise rule, where the code has several.
    pub reason: Option<String>,
    /// The values: given or measured, the limit or range, the unit.
    pub params: Box<Params>,
}

impl ApiError {
    /// A refusal with one of the server's codes.
    pub fn new(status: StatusCode, code: ErrorCode, message: impl Into<String>) -> Self {
        Self {
            status,
            code: code.as_str().to_owned(),
            message: message.into(),
            field: None,
            reason: None,
            params: Box::default(),
        }
    }

    /// The same refusal about `field`.
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// The same refusal with its values.
    pub fn params(mut self, params: Params) -> Self {
        self.params = Box::new(params);
        self
    }

    /// The same refusal naming its precise rule.
    pub fn reason(mut self, reason: impl Into<String>) -> Self {
        self.reason = Some(reason.into());
        self
    }

    /// 400 for `field` outside `min..=max` (in `unit`): names the field, the value and the range.
    pub fn out_of_range(field: &str, value: f64, min: f64, max: f64, unit: &str) -> Self {
        Self::invalid(format!(
            "{field} is {value} {unit}, allowed {min}..={max} {unit}"
        ))
        .field(field)
        .params(Params::range(value, min, max, unit))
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
        .params(Params {
            name: Some(role.to_owned()),
            other: Some(allowed.to_owned()),
            ..Params::default()
        })
    }

    /// 400 for a value out of range.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, ErrorCode::InvalidValue, message)
    }

    /// 404.
    pub fn not_found(what: impl Into<String>) -> Self {
        let what = what.into();
        Self::new(
            StatusCode::NOT_FOUND,
            ErrorCode::NotFound,
            format!("{what} does not exist"),
        )
        .params(Params::named(what))
    }

    /// 409.
    pub fn conflict(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code,
                message: self.message,
                field: self.field,
                reason: self.reason,
                params: *self.params,
            },
        };
        (self.status, Json(body)).into_response()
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
        let wire = super::refusal_params::wire(&refusal.reason);
        Self {
            status,
            code: refusal.code.as_str().to_owned(),
            message: wire.message.unwrap_or(refusal.message),
            field: refusal.reason.field().map(str::to_owned),
            reason: Some(refusal.reason.reason().to_owned()),
            params: Box::new(wire.params),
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
        let (code, params) = match &e {
            LeaseError::HeldByOther { .. } => (
                ErrorCode::LeaseHeldByOther,
                super::refusal_params::lease_holder(&e),
            ),
            LeaseError::NotHeld => (ErrorCode::LeaseRequired, Params::default()),
            LeaseError::BadToken => (ErrorCode::LeaseTokenInvalid, Params::default()),
        };
        Self::conflict(code, e.to_string()).params(params)
    }
}

/// Handler result.
pub type ApiResult<T> = Result<T, ApiError>;
