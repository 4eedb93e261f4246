//! REST calls to the server: JSON in, JSON out, refusals as [`ApiError`].
//!
//! The browser sends the session cookie by itself (same origin); the bearer token from the login
//! answer is sent too, and the control lease id rides in [`LEASE_HEADER`] once granted. Every
//! endpoint path the HMI uses is in [`path`], in one place.

use featherlift_protocol::ErrorBody;
use featherlift_protocol::lease::LEASE_HEADER;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::cell::RefCell;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{Headers, Request, RequestCredentials, RequestInit, Response};

/// The endpoints.
pub mod path {
    pub const SESSION: &str = "/api/session";
    pub const DEMO_ACCOUNTS: &str = "/api/demo-accounts";
    pub const HEALTH: &str = "/api/health";
    pub const ROBOT: &str = "/api/robot";
    pub const SETTINGS: &str = "/api/settings";
    pub const SETTINGS_PROPOSAL: &str = "/api/settings/proposal";
    pub const SETTINGS_CONFIRM: &str = "/api/settings/confirm";
    pub const LOADS: &str = "/api/loads";
    pub const LOADS_MOUNTED: &str = "/api/loads/mounted";
    pub const LEASE: &str = "/api/lease";
    pub const HEARTBEAT: &str = "/api/lease/heartbeat";
    pub const STOP: &str = "/api/stop";
    pub const RESET: &str = "/api/reset";
    pub const CAL_START: &str = "/api/calibration/start";
    pub const CAL_RESULT: &str = "/api/calibration/result";
    pub const CAL_ACCEPT: &str = "/api/calibration/accept";
    pub const CAL_REJECT: &str = "/api/calibration/reject";
    pub const CAL_VERIFY: &str = "/api/calibration/verify";
    pub const RETARE: &str = "/api/retare";
    pub const GUIDE_START: &str = "/api/guiding/start";
    pub const GUIDE_STOP: &str = "/api/guiding/stop";
    pub const UNLOAD_FASTENED: &str = "/api/unload/fastened";
    pub const UNLOAD_START: &str = "/api/unload/start";
    pub const UNLOAD_PAUSE: &str = "/api/unload/pause";
    pub const UNLOAD_RESUME: &str = "/api/unload/resume";
    pub const UNLOAD_ABORT: &str = "/api/unload/abort";
    pub const SIM_HAND: &str = "/api/sim/hand";
    pub const SIM_PAYLOAD_REMOVE: &str = "/api/sim/payload/remove";
    pub const SIM_FIXTURE_REMOVE: &str = "/api/sim/fixture/remove";
    pub const SIM_FIXTURE_MOUNT: &str = "/api/sim/fixture/mount";
    pub const SIM_PAYLOAD_CLAMP: &str = "/api/sim/payload/clamp";
    pub const SIM_FASTEN: &str = "/api/sim/fasten";
    pub const SIM_CLAMPS_OPEN: &str = "/api/sim/clamps/open";
    pub const SIM_STRUCTURE: &str = "/api/sim/structure";
    pub const TELEMETRY: &str = "/api/telemetry";
}

/// A refused or failed call.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ApiError {
    /// HTTP status (0 when the request never got an answer).
    pub status: u16,
    /// The server's stable code, or `network` / `bad_answer`.
    pub code: String,
    /// What was wrong (the server's English sentence).
    pub message: String,
    /// The field it is about, where the server named one.
    pub field: Option<String>,
    /// The precise rule, where the server named one.
    pub reason: Option<String>,
    /// The values.
    pub params: Box<featherlift_protocol::Params>,
}

impl ApiError {
    /// The refusal in `lang`, written from its code and values.
    pub fn text(&self, lang: crate::i18n::Lang) -> String {
        crate::causes::refusal(
            lang,
            &crate::causes::Refusal {
                code: &self.code,
                reason: self.reason.as_deref(),
                field: self.field.as_deref(),
                params: &self.params,
                message: &self.message,
            },
        )
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.message, self.code)
    }
}

thread_local! {
    static TOKEN: RefCell<Option<String>> = const { RefCell::new(None) };
    static LEASE_ID: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Remembers the bearer token of this page's session (memory only, never storage).
pub fn set_token(token: Option<String>) {
    TOKEN.with(|t| *t.borrow_mut() = token);
}

/// Remembers the lease id to send with motion commands, and tells the heartbeat worker.
pub fn set_lease_id(lease_id: Option<String>) {
    let token = TOKEN.with(|t| t.borrow().clone());
    super::lease_worker::set_lease(token.as_deref(), lease_id.as_deref());
    LEASE_ID.with(|l| *l.borrow_mut() = lease_id);
}

/// True when this page holds a lease id.
pub fn has_lease() -> bool {
    LEASE_ID.with(|l| l.borrow().is_some())
}

fn network(message: String) -> ApiError {
    ApiError {
        status: 0,
        code: "network".into(),
        message,
        ..Default::default()
    }
}

/// Sends `method path` with an optional JSON body; the answer's text on 2xx.
pub async fn send(method: &str, path: &str, body: Option<String>) -> Result<String, ApiError> {
    let js = |e: wasm_bindgen::JsValue| network(format!("{e:?}"));
    let headers = Headers::new().map_err(js)?;
    headers.set("accept", "application/json").map_err(js)?;
    if body.is_some() {
        headers
            .set("content-type", "application/json")
            .map_err(js)?;
    }
    if let Some(token) = TOKEN.with(|t| t.borrow().clone()) {
        headers
            .set("authorization", &format!("Bearer {token}"))
            .map_err(js)?;
    }
    if let Some(lease) = LEASE_ID.with(|l| l.borrow().clone()) {
        headers.set(LEASE_HEADER, &lease).map_err(js)?;
    }
    let init = RequestInit::new();
    init.set_method(method);
    init.set_headers(&headers);
    init.set_credentials(RequestCredentials::SameOrigin);
    if let Some(body) = &body {
        init.set_body(&wasm_bindgen::JsValue::from_str(body));
    }
    let request = Request::new_with_str_and_init(path, &init).map_err(js)?;
    let window = web_sys::window().ok_or_else(|| network("no window".into()))?;
    let answer = JsFuture::from(window.fetch_with_request(&request))
        .await
        .map_err(js)?;
    let response: Response = answer.dyn_into().map_err(js)?;
    let text = JsFuture::from(response.text().map_err(js)?)
        .await
        .map_err(js)?;
    let text = text.as_string().unwrap_or_default();
    if response.ok() {
        Ok(text)
    } else {
        let status = response.status();
        Err(match serde_json::from_str::<ErrorBody>(&text) {
            Ok(b) => ApiError {
                status,
                code: b.error.code,
                field: b.error.field,
                reason: b.error.reason,
                params: Box::new(b.error.params),
                message: b.error.message,
            },
            Err(_) => ApiError {
                status,
                code: "bad_answer".into(),
                message: format!(
                    "HTTP {status}: {}",
                    text.chars().take(200).collect::<String>()
                ),
                ..Default::default()
            },
        })
    }
}

/// `GET path` decoded as `R`.
pub async fn get<R: DeserializeOwned>(path: &str) -> Result<R, ApiError> {
    decode(&send("GET", path, None).await?)
}

/// `POST path` with `body`, the answer decoded as `R`.
pub async fn post<B: Serialize, R: DeserializeOwned>(path: &str, body: &B) -> Result<R, ApiError> {
    let body = serde_json::to_string(body).map_err(|e| ApiError {
        status: 0,
        code: "encode".into(),
        message: e.to_string(),
        ..Default::default()
    })?;
    decode(&send("POST", path, Some(body)).await?)
}

/// `PUT path` with `body`, the answer decoded as `R`.
pub async fn put<B: Serialize, R: DeserializeOwned>(path: &str, body: &B) -> Result<R, ApiError> {
    let body = serde_json::to_string(body).map_err(|e| ApiError {
        status: 0,
        code: "encode".into(),
        message: e.to_string(),
        ..Default::default()
    })?;
    decode(&send("PUT", path, Some(body)).await?)
}

/// `DELETE path`, ignoring the answer's content.
pub async fn delete(path: &str) -> Result<(), ApiError> {
    send("DELETE", path, None).await.map(|_| ())
}

/// `POST path` with `body`, ignoring the answer's content.
pub async fn command<B: Serialize>(path: &str, body: &B) -> Result<(), ApiError> {
    let body = serde_json::to_string(body).map_err(|e| ApiError {
        status: 0,
        code: "encode".into(),
        message: e.to_string(),
        ..Default::default()
    })?;
    send("POST", path, Some(body)).await.map(|_| ())
}

fn decode<R: DeserializeOwned>(text: &str) -> Result<R, ApiError> {
    let text = if text.trim().is_empty() { "null" } else { text };
    serde_json::from_str(text).map_err(|e| ApiError {
        status: 200,
        code: "bad_answer".into(),
        message: format!("cannot read the answer: {e}"),
        ..Default::default()
    })
}
