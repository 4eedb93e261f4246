//! The HTTP guard every request passes, API and static files alike:
//!
//! - **Host**: a `Host` (or HTTP/2 authority) whose name is not in `http.allowed_hosts` (default:
//!   the listen address, `localhost`, `127.0.0.1`, `::1`) is refused with 421
//!   `host_not_allowed`; this closes DNS rebinding, where a foreign name resolves to the cell.
//!   The port is not compared. A request without any Host (only possible in-process) passes.
//! - **Origin**: a state-changing request (any method but GET, HEAD, OPTIONS) whose `Origin` —
//!   or, without one, whose `Referer`'s origin — is neither the server's own (its scheme,
//!   `https://` over TLS, plus the request's allowed Host) nor listed in `http.allowed_origins` is refused
//!   with 403 `origin_not_allowed`; `Origin: null` is refused. A request with neither header
//!   passes: browsers always send `Origin` on cross-origin state-changing requests (and on
//!   same-origin `fetch`), so the missing header marks a non-browser client (the scenario
//!   client, curl, scripts), which cross-site request forgery cannot drive. The telemetry
//!   WebSocket's upgrade (a GET) checks its Origin itself.
//! - **Response headers** on everything: a Content-Security-Policy that allows scripts from the
//!   server only (no inline script; `'wasm-unsafe-eval'` for the HMI's module) and no framing,
//!   `X-Content-Type-Options: nosniff`, `X-Frame-Options: DENY`, `Referrer-Policy: no-referrer`;
//!   over HTTPS also `Strict-Transport-Security` (a year).

use crate::api::error::ApiError;
use crate::config::HttpConfig;
use crate::state::AppState;
use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use featherlift_protocol::ErrorCode;

/// The host names allowed by default besides the listen address.
pub const DEFAULT_HOSTS: [&str; 3] = ["localhost", "127.0.0.1", "::1"];

/// The name part of a `Host` value (`name`, `name:port`, `[v6]:port`), lower case.
fn host_name(host: &str) -> String {
    let host = host.trim();
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or(rest)
    } else {
        match host.rsplit_once(':') {
            Some((name, port)) if port.chars().all(|c| c.is_ascii_digit()) => name,
            _ => host,
        }
    };
    name.to_ascii_lowercase()
}

/// True when the name of `host` is one the server answers to.
pub fn host_allowed(http: &HttpConfig, host: &str) -> bool {
    let name = host_name(host);
    if !http.allowed_hosts.is_empty() {
        return http.allowed_hosts.iter().any(|h| host_name(h) == name);
    }
    let listen = http.listen.ip();
    (!listen.is_unspecified() && listen.to_string() == name)
        || DEFAULT_HOSTS.contains(&name.as_str())
}

/// The `scheme://authority` of a URL, if it has one.
fn origin_of_url(url: &str) -> Option<&str> {
    let (scheme, rest) = url.split_once("://")?;
    let end = rest.find(['/', '?', '#']).unwrap_or(rest.len());
    Some(&url[..scheme.len() + 3 + end])
}

/// True when `origin` is the server's own (for the request's `host`) or listed.
pub fn origin_allowed(http: &HttpConfig, origin: &str, host: Option<&str>) -> bool {
    let origin = origin.trim_end_matches('/');
    if http
        .allowed_origins
        .iter()
        .any(|o| o.trim_end_matches('/').eq_ignore_ascii_case(origin))
    {
        return true;
    }
    let Some(host) = host else { return false };
    let scheme = if http.tls.is_some() {
        "https://"
    } else {
        "http://"
    };
    origin
        .strip_prefix(scheme)
        .is_some_and(|authority| authority.eq_ignore_ascii_case(host))
}

fn header_text(headers: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

/// Why a request is refused before any handler sees it.
fn refusal(
    http: &HttpConfig,
    method: &Method,
    headers: &HeaderMap,
    host: Option<&str>,
) -> Option<ApiError> {
    if let Some(host) = host
        && !host_allowed(http, host)
    {
        return Some(ApiError::new(
            StatusCode::MISDIRECTED_REQUEST,
            ErrorCode::HostNotAllowed,
            format!(
                "host {:?} is not one this server answers to (http.allowed_hosts)",
                host_name(host)
            ),
        ));
    }
    if matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS) {
        return None;
    }
    let origin = match header_text(headers, header::ORIGIN) {
        Some(origin) => Some(origin.to_owned()),
        None if headers.contains_key(header::ORIGIN) => Some(String::new()),
        None => {
            header_text(headers, header::REFERER).map(|r| origin_of_url(r).unwrap_or("").to_owned())
        }
    }?;
    if origin_allowed(http, &origin, host) {
        return None;
    }
    Some(ApiError::new(
        StatusCode::FORBIDDEN,
        ErrorCode::OriginNotAllowed,
        format!(
            "origin {origin:?} may not change anything here (the server's own origin or http.allowed_origins)"
        ),
    ))
}

fn content_security_policy(host: Option<&str>) -> String {
    let sockets = host
        .filter(|h| {
            h.chars()
                .all(|c| c.is_ascii_alphanumeric() || ".-:[]".contains(c))
        })
        .map(|h| format!(" ws://{h} wss://{h}"))
        .unwrap_or_default();
    format!(
        "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self' 'unsafe-inline'; \
         img-src 'self' data:; connect-src 'self'{sockets}; worker-src 'self'; object-src 'none'; \
         base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
    )
}

/// The guard (see the module doc), as an axum middleware.
pub async fn guard(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let host = header_text(req.headers(), header::HOST)
        .map(str::to_owned)
        .or_else(|| req.uri().authority().map(|a| a.to_string()));
    let mut response = match refusal(
        &state.config.http,
        req.method(),
        req.headers(),
        host.as_deref(),
    ) {
        Some(refused) => {
            tracing::warn!(code = %refused.code, message = %refused.message, "request refused by the http guard");
            refused.into_response()
        }
        None => next.run(req).await,
    };
    let headers = response.headers_mut();
    if let Ok(csp) = HeaderValue::from_str(&content_security_policy(host.as_deref())) {
        headers.insert(header::CONTENT_SECURITY_POLICY, csp);
    }
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    headers.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    if state.config.http.tls.is_some() {
        headers.insert(
            header::STRICT_TRANSPORT_SECURITY,
            HeaderValue::from_static("max-age=31536000"),
        );
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn http(hosts: &[&str], origins: &[&str]) -> HttpConfig {
        HttpConfig {
            listen: "192.168.10.5:8080"
                .parse()
                .unwrap_or_else(|_| unreachable!()),
            static_dir: "static".into(),
            allowed_origins: origins.iter().map(|s| s.to_string()).collect(),
            allowed_hosts: hosts.iter().map(|s| s.to_string()).collect(),
            max_body_bytes: 1024,
            tls: None,
            trusted_proxies: Vec::new(),
        }
    }

    #[test]
    fn hosts_are_compared_by_name() {
        let default = http(&[], &[]);
        for ok in [
            "192.168.10.5:8080",
            "localhost:8080",
            "127.0.0.1",
            "[::1]:8080",
            "LOCALHOST",
        ] {
            assert!(host_allowed(&default, ok), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "192.168.10.6:8080",
            "localhost.evil",
        ] {
            assert!(!host_allowed(&default, bad), "{bad}");
        }
        let named = http(&["cell-1.plant.local"], &[]);
        assert!(host_allowed(&named, "cell-1.plant.local:8443"));
        assert!(
            !host_allowed(&named, "localhost"),
            "a configured list replaces the default"
        );
    }

    #[test]
    fn origins_are_the_servers_own_or_listed() {
        let c = http(&[], &["https://hmi.plant.local"]);
        let host = Some("127.0.0.1:8080");
        assert!(origin_allowed(&c, "http://127.0.0.1:8080", host));
        assert!(origin_allowed(&c, "https://hmi.plant.local/", host));
        assert!(
            !origin_allowed(&c, "http://127.0.0.1:9090", host),
            "another port is another origin"
        );
        assert!(!origin_allowed(&c, "http://evil.example", host));
        assert!(!origin_allowed(&c, "null", host));
        assert!(!origin_allowed(&c, "", host));
        assert_eq!(origin_of_url("http://a.b:1/x?y"), Some("http://a.b:1"));
    }

    #[test]
    fn only_state_changing_requests_need_an_allowed_origin() {
        let c = http(&[], &[]);
        let host = Some("127.0.0.1:8080");
        let mut headers = HeaderMap::new();
        assert!(
            refusal(&c, &Method::POST, &headers, host).is_none(),
            "no Origin, no Referer"
        );
        headers.insert(
            header::REFERER,
            HeaderValue::from_static("http://evil.example/page"),
        );
        assert_eq!(
            refusal(&c, &Method::POST, &headers, host).map(|e| e.code),
            Some("origin_not_allowed".to_owned())
        );
        headers.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://127.0.0.1:8080"),
        );
        assert!(
            refusal(&c, &Method::POST, &headers, host).is_none(),
            "Origin wins over Referer"
        );
        headers.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://evil.example"),
        );
        assert!(refusal(&c, &Method::GET, &headers, host).is_none());
        assert!(refusal(&c, &Method::DELETE, &headers, host).is_some());
        assert_eq!(
            refusal(&c, &Method::GET, &HeaderMap::new(), Some("evil.example")).map(|e| e.code),
            Some("host_not_allowed".to_owned())
        );
    }
}
