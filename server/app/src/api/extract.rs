//! Request extractors: the signed-in session ([`Auth`]), the lease header, typed path
//! parameters ([`ApiPath`]) and JSON bodies ([`ApiJson`]), each refusing with the API's error
//! format.

use super::error::ApiError;
use crate::auth::{SESSION_COOKIE, Session};
use crate::config::HttpConfig;
use crate::state::AppState;
use axum::extract::rejection::{JsonRejection, PathRejection};
use axum::extract::{ConnectInfo, FromRequest, FromRequestParts, RawPathParams, Request};
use axum::http::StatusCode;
use axum::http::request::Parts;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use std::net::{IpAddr, SocketAddr};

/// The token of a request: the session cookie, else `Authorization: Bearer`.
pub fn token_of(parts: &Parts) -> Option<String> {
    let headers = &parts.headers;
    for cookie in headers.get_all(axum::http::header::COOKIE) {
        let Ok(text) = cookie.to_str() else { continue };
        for pair in text.split(';') {
            if let Some((name, value)) = pair.trim().split_once('=')
                && name == SESSION_COOKIE
                && !value.is_empty()
            {
                return Some(value.to_owned());
            }
        }
    }
    let auth = headers
        .get(axum::http::header::AUTHORIZATION)?
        .to_str()
        .ok()?;
    auth.strip_prefix("Bearer ").map(|t| t.trim().to_owned())
}

/// The client's address (for the audit trail, the login limiter and the stations): the
/// connection's peer, or, when the peer is one of `http.trusted_proxies`, the rightmost
/// `X-Forwarded-For` entry that is not itself a trusted proxy (each proxy appends the address it
/// saw, so the entries left of it are the client's own claims). "local" for an in-process call.
pub fn source_of(parts: &Parts, http: &HttpConfig) -> String {
    let Some(peer) = parts
        .extensions
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0.ip().to_canonical())
    else {
        return "local".to_owned();
    };
    if !http.trusts_proxy(peer) {
        return peer.to_string();
    }
    let forwarded = parts
        .headers
        .get_all("x-forwarded-for")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .collect::<Vec<_>>();
    let mut client = peer;
    for entry in forwarded.iter().rev() {
        match entry.parse::<IpAddr>() {
            Ok(address) if http.trusts_proxy(address.to_canonical()) => client = address,
            Ok(address) => return address.to_canonical().to_string(),
            // An entry that is no address: the chain cannot be followed past it.
            Err(_) => break,
        }
    }
    client.to_canonical().to_string()
}

/// A request from a signed-in session.
#[derive(Debug, Clone)]
pub struct Auth {
    /// The session.
    pub session: Session,
    /// The token it came with.
    pub token: String,
    /// The lease header, if sent.
    pub lease_token: Option<String>,
    /// The client address.
    pub source: String,
    /// The SHA-256 of the client certificate the connection presented over HTTPS, if any.
    pub client_certificate_sha256: Option<[u8; 32]>,
}

/// The client certificate of an HTTPS connection, as a request extension (set by the TLS
/// acceptor on every request of the connection).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClientCertificate {
    /// The SHA-256 of the certificate (DER); `None` when the client sent none.
    pub sha256: Option<[u8; 32]>,
}

/// The client certificate's fingerprint of the request in `parts`, if one was presented.
pub fn client_certificate_of(parts: &Parts) -> Option<[u8; 32]> {
    parts
        .extensions
        .get::<ClientCertificate>()
        .and_then(|c| c.sha256)
}

impl Auth {
    /// Refuses unless the session's role is one of `roles`.
    pub fn require(&self, roles: &[Role], action: &str) -> Result<(), ApiError> {
        if roles.contains(&self.session.role) {
            Ok(())
        } else {
            let allowed: Vec<&str> = roles.iter().map(|r| r.as_str()).collect();
            Err(ApiError::forbidden(
                self.session.role.as_str(),
                action,
                &allowed.join(", "),
            ))
        }
    }
}

impl FromRequestParts<AppState> for Auth {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let token = token_of(parts).ok_or_else(ApiError::unauthenticated)?;
        let session = state
            .sessions
            .touch(&token)
            .ok_or_else(ApiError::unauthenticated)?;
        let lease_token = parts
            .headers
            .get(featherlift_protocol::lease::LEASE_HEADER)
            .and_then(|v| v.to_str().ok())
            .map(str::to_owned);
        Ok(Auth {
            session,
            token,
            lease_token,
            source: source_of(parts, &state.config.http),
            client_certificate_sha256: client_certificate_of(parts),
        })
    }
}

/// A JSON body; syntax, type and unknown-field errors become `malformed_body` (400), an
/// oversized body `body_too_large` (413).
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiJson<T>(pub T);

impl<T, S> FromRequest<S> for ApiJson<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match axum::Json::<T>::from_request(req, state).await {
            Ok(axum::Json(value)) => Ok(ApiJson(value)),
            Err(rejection) => Err(json_rejection(rejection)),
        }
    }
}

fn json_rejection(rejection: JsonRejection) -> ApiError {
    let status = rejection.status();
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        return ApiError::new(
            status,
            ErrorCode::BodyTooLarge,
            "the request body is larger than the server accepts (http.max_body_bytes)",
        );
    }
    let status = if status == StatusCode::UNSUPPORTED_MEDIA_TYPE {
        status
    } else {
        StatusCode::BAD_REQUEST
    };
    ApiError::new(status, ErrorCode::MalformedBody, rejection.body_text())
}

/// Typed path parameters (`ApiPath(id): ApiPath<i64>`); a segment that does not parse as its
/// type answers 400 `invalid_path` naming the parameter, the value and the type.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiPath<T>(pub T);

impl<T, S> FromRequestParts<S> for ApiPath<T>
where
    T: serde::de::DeserializeOwned + Send,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        match axum::extract::Path::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Path(value)) => Ok(ApiPath(value)),
            Err(rejection) => {
                let raw = RawPathParams::from_request_parts(parts, state).await.ok();
                Err(path_rejection(&rejection, raw.as_ref()))
            }
        }
    }
}

fn path_rejection(rejection: &PathRejection, raw: Option<&RawPathParams>) -> ApiError {
    use axum::extract::path::ErrorKind;
    let PathRejection::FailedToDeserializePathParams(failed) = rejection else {
        return ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            ErrorCode::Internal,
            rejection.body_text(),
        );
    };
    let key_of = |value: &str| {
        raw.and_then(|params| params.iter().find(|(_, v)| *v == value))
            .map_or_else(|| "?".to_owned(), |(k, _)| k.to_owned())
    };
    let message = match failed.kind() {
        ErrorKind::ParseErrorAtKey {
            key,
            value,
            expected_type,
        } => bad_segment(key, value, expected_type),
        ErrorKind::ParseError {
            value,
            expected_type,
        }
        | ErrorKind::ParseErrorAtIndex {
            value,
            expected_type,
            ..
        } => bad_segment(&key_of(value), value, expected_type),
        _ => failed.body_text(),
    };
    ApiError::new(StatusCode::BAD_REQUEST, ErrorCode::InvalidPath, message)
}

fn bad_segment(key: &str, value: &str, expected_type: &str) -> String {
    let what = if expected_type.starts_with('i') || expected_type.starts_with('u') {
        format!("an integer ({expected_type})")
    } else {
        expected_type.to_owned()
    };
    format!("path parameter {key} must be {what}; got {value:?}")
}
