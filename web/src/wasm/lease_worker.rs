//! The lease heartbeat's own thread: `static/lease-worker.js`, a dedicated worker.
//!
//! The worker sends `POST /api/lease/heartbeat` every 100 ms while this page holds the lease,
//! whatever the main thread is doing (a long WebGL frame or shader compile cannot let the lease
//! lapse). The main thread tells it the lease ([`set_lease`], called by
//! [`super::api::set_lease_id`]) and confirms the hold-to-run every 100 ms ([`confirm_enabling`]);
//! the worker asks for enabling only while the last confirmation is younger than
//! [`ENABLING_VALID_MS`], so a frozen page still stops the arm. The worker sends `press: true`
//! on the first heartbeat after each press (a false → true change of the confirmation), plain
//! `enabling: true` after that, so a lapsed enabling is never taken again without a new press
//! (the same rule as [`crate::hold::EnablingEdge`]). Each answer comes back as a [`Beat`] to
//! [`super::session::heartbeat_answered`]; [`lapse_notice`] says when to tell the technician to
//! release and press again. Without worker support the main thread sends the heartbeats itself
//! (see [`super::session::heartbeat`]) with [`fallback_beat`] and [`fallback_answered`].

use crate::hold::{BeatAnswer, EnablingEdge};
use std::cell::RefCell;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use web_sys::{MessageEvent, Worker};

/// How long one confirmation of a held hold-to-run lets the worker ask for enabling, ms.
pub const ENABLING_VALID_MS: f64 = 300.0;

thread_local! {
    static WORKER: RefCell<Option<Worker>> = const { RefCell::new(None) };
    static EDGE: RefCell<EnablingEdge> = RefCell::new(EnablingEdge::default());
}

/// One heartbeat's answer, as the worker reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Beat {
    /// 2xx.
    pub ok: bool,
    /// The server's error code (or `network`) when not.
    pub code: Option<String>,
    /// The server's message when refused.
    pub message: Option<String>,
    /// The refusal's reason (`enabling_lapsed`: `timed_out`, `ended_by_cell`, `not_held`).
    pub reason: Option<String>,
    /// The beat carried `press: true`.
    pub press: bool,
    /// Round trip, ms.
    pub rtt_ms: f64,
}

/// Starts the worker; `on_beat` receives every answer. False when workers are unavailable.
pub fn start(mut on_beat: impl FnMut(Beat) + 'static) -> bool {
    let Ok(worker) = Worker::new("lease-worker.js") else {
        return false;
    };
    let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |e: MessageEvent| {
        let data = e.data();
        let get = |k: &str| js_sys::Reflect::get(&data, &k.into()).ok();
        if get("kind").and_then(|v| v.as_string()).as_deref() != Some("beat") {
            return;
        }
        on_beat(Beat {
            ok: get("ok").and_then(|v| v.as_bool()).unwrap_or(false),
            code: get("code").and_then(|v| v.as_string()),
            message: get("message").and_then(|v| v.as_string()),
            reason: get("reason").and_then(|v| v.as_string()),
            press: get("press").and_then(|v| v.as_bool()).unwrap_or(false),
            rtt_ms: get("rttMs").and_then(|v| v.as_f64()).unwrap_or(f64::NAN),
        });
    });
    worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    on_message.forget();
    WORKER.with(|w| *w.borrow_mut() = Some(worker));
    true
}

/// True when the worker runs.
pub fn running() -> bool {
    WORKER.with(|w| w.borrow().is_some())
}

fn post(fields: &[(&str, JsValue)]) {
    WORKER.with(|w| {
        if let Some(worker) = w.borrow().as_ref() {
            let msg = js_sys::Object::new();
            for (k, v) in fields {
                let _ = js_sys::Reflect::set(&msg, &(*k).into(), v);
            }
            let _ = worker.post_message(&msg);
        }
    });
}

/// The lease this page holds (None: stop beating).
pub fn set_lease(token: Option<&str>, lease_id: Option<&str>) {
    post(&[
        ("kind", "lease".into()),
        ("token", token.map_or(JsValue::NULL, JsValue::from_str)),
        ("leaseId", lease_id.map_or(JsValue::NULL, JsValue::from_str)),
    ]);
}

/// The hold-to-run is (still) held, or not; sent every 100 ms and on every press and release.
pub fn confirm_enabling(held: bool) {
    EDGE.with(|e| e.borrow_mut().confirm(held));
    post(&[
        ("kind", "enabling".into()),
        ("held", held.into()),
        ("validMs", ENABLING_VALID_MS.into()),
    ]);
}

fn answer(beat_ok: bool, code: Option<&str>) -> BeatAnswer<'_> {
    match code {
        _ if beat_ok => BeatAnswer::Ok,
        None | Some("network") => BeatAnswer::None,
        Some(code) => BeatAnswer::Refused(code),
    }
}

/// True when this answer of the worker's is the first `enabling_lapsed` since the button went
/// down: the page should tell the technician to release and press again.
pub fn lapse_notice(beat: &Beat) -> bool {
    EDGE.with(|e| {
        e.borrow_mut()
            .answered_elsewhere(beat.press, answer(beat.ok, beat.code.as_deref()))
    })
}

/// Without the worker: `(enabling, press)` for the heartbeat the main thread sends now, with
/// `held` whether a hold-to-run is held.
pub fn fallback_beat(held: bool) -> (bool, bool) {
    EDGE.with(|e| {
        let mut e = e.borrow_mut();
        e.confirm(held);
        e.beat()
    })
}

/// Without the worker: the answer to a heartbeat sent with `sent_press`; true when the page
/// should tell the technician to release and press again.
pub fn fallback_answered(sent_press: bool, result: &Result<(), super::api::ApiError>) -> bool {
    let code = result.as_ref().err().map(|e| {
        if e.status == 0 {
            "network"
        } else {
            e.code.as_str()
        }
    });
    EDGE.with(|e| {
        e.borrow_mut()
            .answered(sent_press, answer(result.is_ok(), code))
    })
}
