//! The session with the server: sign-in, the start-up reads (health, robot model, settings,
//! loads), the telemetry WebSocket with reconnect, the control lease and its heartbeat, and the
//! protective stop.
//!
//! Everything here is asynchronous; no `RefCell` borrow of the app is held across an `await`.

use super::api::{self, ApiError, path};
use super::app::{App, Link, notice};
use super::dom;
use crate::i18n::{T, tr, tr_args};
use featherlift_core::kinematics::model::RobotModel;
use featherlift_protocol::Health;
use featherlift_protocol::auth::{DemoAccounts, LoginRequest, LoginResponse, Role, SessionInfo};
use featherlift_protocol::lease::{HeartbeatRequest, LeaseGrant};
use featherlift_protocol::loads::LoadList;
use featherlift_protocol::motion::StopRequest;
use featherlift_protocol::settings::Settings;
use featherlift_protocol::telemetry::{ClientMessage, SimStructure, TelemetryFrame};
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::spawn_local;
use web_sys::{MessageEvent, WebSocket};

/// Shared handle of the app.
pub type AppRc = Rc<RefCell<App>>;

/// Telemetry frames per second asked of the server.
pub const TELEMETRY_RATE_HZ: f64 = 30.0;

/// At start: resume a session if the cookie is still valid, else show the sign-in form.
pub fn boot(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        match api::get::<SessionInfo>(path::SESSION).await {
            Ok(session) => signed_in(&app, session).await,
            Err(_) => {
                show_signin(true);
                show_demo_accounts(&app).await;
            }
        }
    });
}

async fn show_demo_accounts(app: &AppRc) {
    let Ok(demo) = api::get::<DemoAccounts>(path::DEMO_ACCOUNTS).await else {
        return;
    };
    if demo.accounts.is_empty() {
        return;
    }
    let list: Vec<String> = demo
        .accounts
        .iter()
        .map(|a| format!("{} / {} ({})", a.username, a.password, a.role.as_str()))
        .collect();
    let lang = app.borrow().lang;
    dom::set_text(
        "signin-demo",
        &tr_args(lang, T::DemoAccounts, &[&list.join(", ")]),
    );
}

/// Shows or hides the sign-in overlay.
pub fn show_signin(visible: bool) {
    dom::show("signin", visible);
    if visible {
        dom::set_body_data("role", "none");
    }
}

/// Signs in with the form's user name and password.
pub fn sign_in(app: &AppRc, username: String, password: String) {
    let app = app.clone();
    spawn_local(async move {
        let lang = app.borrow().lang;
        match api::post::<_, LoginResponse>(path::SESSION, &LoginRequest { username, password })
            .await
        {
            Ok(login) => {
                api::set_token(Some(login.token));
                dom::set_text("signin-error", "");
                signed_in(&app, login.session).await;
            }
            Err(e) => dom::set_text(
                "signin-error",
                &tr_args(lang, T::SignInFailed, &[&e.text(lang)]),
            ),
        }
    });
}

/// Signs out: releases the lease, ends the session, shows the form.
pub fn sign_out(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        if api::has_lease() {
            let _ = api::send("DELETE", path::LEASE, None).await;
        }
        let _ = api::send("DELETE", path::SESSION, None).await;
        api::set_token(None);
        api::set_lease_id(None);
        show_demo_accounts(&app).await;
        {
            let mut a = app.borrow_mut();
            a.cell.session = None;
            a.cell.holds_lease = false;
            if let Some(ws) = a.cell.socket.take() {
                ws.set_onclose(None);
                let _ = ws.close();
            }
        }
        show_signin(true);
    });
}

async fn signed_in(app: &AppRc, session: SessionInfo) {
    let role = session.role;
    dom::set_body_data("role", role.as_str());
    show_signin(false);
    app.borrow_mut().cell.session = Some(session);
    let health = api::get::<Health>(path::HEALTH).await;
    let robot = api::get::<RobotModel>(path::ROBOT).await;
    let settings = api::get::<Settings>(path::SETTINGS).await;
    let loads = api::get::<LoadList>(path::LOADS).await;
    {
        let mut a = app.borrow_mut();
        a.cell.simulated = health.as_ref().map(|h| h.simulated).unwrap_or(false);
        if let Ok(h) = &health
            && !h.simulated
            && h.cell_fifo_priority.is_none()
        {
            a.log_event(
                "warning: the cell thread runs on normal scheduling (no SCHED_FIFO): a loaded \
                 server can delay the robot's answers",
            );
        }
        match robot {
            Ok(model) => a.cell.robot = Some(model),
            Err(e) => a.log_event(&format!("robot model unavailable: {e}")),
        }
        if let Ok(s) = settings {
            a.set_settings(s);
        }
        a.cell.loads = loads.ok();
    }
    fetch_structure(app).await;
    dom::show(
        "hand",
        app.borrow().cell.simulated && role != Role::Supervisor,
    );
    connect_telemetry(app);
}

/// How often the simulated structure is read again (it can be moved, brought in or taken out), ms.
pub const STRUCTURE_REFRESH_MS: f64 = 5000.0;

/// Reads where the simulated cell's structure is (`GET /api/sim/structure`) and draws it there,
/// in place of the stand-in guessed from the first pose. Only on the simulated cell; a refusal
/// leaves the drawing as it is.
async fn fetch_structure(app: &AppRc) {
    {
        let mut a = app.borrow_mut();
        if !a.cell.simulated || a.cell.structure_fetch_in_flight {
            return;
        }
        a.cell.structure_fetch_in_flight = true;
        a.cell.structure_fetched_ms = Some(dom::now_ms());
    }
    let answer = api::get::<SimStructure>(path::SIM_STRUCTURE).await;
    let mut a = app.borrow_mut();
    a.cell.structure_fetch_in_flight = false;
    if let Ok(s) = answer
        && let Some(structure) =
            crate::telemetry_scene::structure_from_face(&s.face_pose_in_base, s.half_extent_mm)
    {
        a.cell.structure = Some(structure);
        a.cell.sim_structure = Some(s);
    }
}

/// Reads the simulated structure again when [`STRUCTURE_REFRESH_MS`] have passed.
pub fn refresh_structure(app: &AppRc, now_ms: f64) {
    let due = {
        let a = app.borrow();
        a.cell.simulated
            && a.cell.session.is_some()
            && a.cell
                .structure_fetched_ms
                .is_some_and(|t| now_ms - t >= STRUCTURE_REFRESH_MS)
    };
    if due {
        let app = app.clone();
        spawn_local(async move { fetch_structure(&app).await });
    }
}

fn socket_url() -> Option<String> {
    let location = web_sys::window()?.location();
    let scheme = if location.protocol().ok()? == "https:" {
        "wss"
    } else {
        "ws"
    };
    Some(format!(
        "{scheme}://{}{}",
        location.host().ok()?,
        path::TELEMETRY
    ))
}

/// Opens the telemetry socket; on close, retries every second while signed in.
pub fn connect_telemetry(app: &AppRc) {
    let Some(url) = socket_url() else { return };
    let Ok(ws) = WebSocket::new(&url) else { return };
    app.borrow_mut().cell.link = Link::Connecting;
    let w = ws.clone();
    let on_open = Closure::<dyn FnMut()>::new(move || {
        if let Ok(text) = serde_json::to_string(&ClientMessage {
            rate_hz: TELEMETRY_RATE_HZ,
        }) {
            let _ = w.send_with_str(&text);
        }
    });
    ws.set_onopen(Some(on_open.as_ref().unchecked_ref()));
    on_open.forget();
    let a = app.clone();
    let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |e: MessageEvent| {
        let Some(text) = e.data().as_string() else {
            return;
        };
        match serde_json::from_str::<TelemetryFrame>(&text) {
            Ok(frame) => a.borrow_mut().apply_frame(frame),
            Err(err) => {
                web_sys::console::warn_1(&format!("telemetry frame not understood: {err}").into())
            }
        }
    });
    ws.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    on_message.forget();
    let a = app.clone();
    let on_close = Closure::<dyn FnMut()>::new(move || {
        let signed_in = {
            let mut app = a.borrow_mut();
            app.cell.link = Link::Lost;
            app.cell.socket = None;
            app.cancel_holds();
            app.cell.session.is_some()
        };
        if signed_in {
            let a = a.clone();
            let retry = Closure::once_into_js(move || connect_telemetry(&a));
            if let Some(w) = web_sys::window() {
                let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(
                    retry.unchecked_ref(),
                    1000,
                );
            }
        }
    });
    ws.set_onclose(Some(on_close.as_ref().unchecked_ref()));
    on_close.forget();
    app.borrow_mut().cell.socket = Some(ws);
}

/// Takes the control lease.
pub fn take_lease(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        match api::post::<_, LeaseGrant>(path::LEASE, &serde_json::json!({})).await {
            Ok(grant) => {
                api::set_lease_id(Some(grant.lease_id));
                let mut a = app.borrow_mut();
                a.cell.holds_lease = true;
                a.cell.lease_seen = false;
                a.cell.heartbeat_last_ms = None;
                a.log_event("control taken");
            }
            Err(e) => app.borrow_mut().refused("lease", &e),
        }
    });
}

/// Releases the control lease.
pub fn release_lease(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        app.borrow_mut().cancel_holds();
        let _ = api::send("DELETE", path::LEASE, None).await;
        api::set_lease_id(None);
        let mut a = app.borrow_mut();
        a.cell.holds_lease = false;
        a.log_event("control released");
    });
}

/// Starts the lease heartbeat's worker; its answers go to [`heartbeat_answered`].
pub fn start_lease_worker(app: &AppRc) {
    let a = app.clone();
    let started = super::lease_worker::start(move |beat| heartbeat_answered(&a, beat));
    if !started {
        web_sys::console::warn_1(
            &"lease worker unavailable: heartbeats from the main thread".into(),
        );
    }
}

/// One heartbeat's answer from the worker: the statistics, and a lost lease.
pub fn heartbeat_answered(app: &AppRc, beat: super::lease_worker::Beat) {
    let now = dom::now_ms();
    let mut a = app.borrow_mut();
    if beat.rtt_ms > a.cell.heartbeat_max_rtt_ms {
        a.cell.heartbeat_max_rtt_ms = beat.rtt_ms;
        dom::set_body_data("hbMaxRttMs", &format!("{:.0}", beat.rtt_ms));
    }
    if let Some(last) = a.cell.heartbeat_last_ms {
        let gap = now - last;
        if gap > a.cell.heartbeat_max_gap_ms {
            a.cell.heartbeat_max_gap_ms = gap;
            dom::set_body_data("hbMaxGapMs", &format!("{gap:.0}"));
        }
    }
    a.cell.heartbeat_last_ms = Some(now);
    if super::lease_worker::lapse_notice(&beat) {
        let (message, reason) = (
            beat.message.clone().unwrap_or_default(),
            beat.reason.clone(),
        );
        enabling_lapsed(&mut a, message, reason.as_deref());
    }
    if let Some(code) = beat.code.filter(|_| !beat.ok)
        && matches!(
            code.as_str(),
            "lease_required" | "lease_token_invalid" | "unauthenticated"
        )
        && a.cell.holds_lease
    {
        api::set_lease_id(None);
        a.cell.holds_lease = false;
        a.cancel_holds();
        // Written here, in the page's language: a local code, so it is shown as it is.
        let e = ApiError {
            status: 0,
            code: format!("lease_lost:{code}"),
            message: tr(a.lang, T::LeaseLost).to_string(),
            ..Default::default()
        };
        a.refused("lease", &e);
    }
}

/// The enabling ended while the button is held: nothing moves until the technician releases
/// the button and presses it again; the card says so. A lapse (no heartbeat reached the cell in
/// time: the page or the network stalled) is counted on the page (`data-enabling-lapses`), so
/// tests and tooling see each one; an enabling the cell ended (a latched stop) is not a lapse.
fn enabling_lapsed(a: &mut App, message: String, reason: Option<&str>) {
    if reason != Some(crate::hold::ENDED_BY_CELL) {
        a.cell.enabling_lapses += 1;
        dom::set_body_data("enablingLapses", &a.cell.enabling_lapses.to_string());
    }
    let e = ApiError {
        status: 409,
        code: crate::hold::ENABLING_LAPSED.into(),
        message,
        ..Default::default()
    };
    let card = a.card;
    a.refused(card, &e);
}

/// Called every 100 ms and on every press and release: with the worker, confirms whether a
/// hold-to-run is held; without it, sends the lease heartbeat itself (`enabling` while held).
pub fn heartbeat(app: &AppRc) {
    if super::lease_worker::running() {
        let (holds, enabling) = {
            let a = app.borrow();
            (a.cell.holds_lease, a.enabling())
        };
        if holds {
            super::lease_worker::confirm_enabling(enabling);
        }
        return;
    }
    let (enabling, press) = {
        let mut a = app.borrow_mut();
        if !a.cell.holds_lease || a.cell.heartbeat_in_flight {
            return;
        }
        a.cell.heartbeat_in_flight = true;
        super::lease_worker::fallback_beat(a.enabling())
    };
    let sent = dom::now_ms();
    {
        let mut a = app.borrow_mut();
        if let Some(last) = a.cell.heartbeat_last_ms {
            let gap = sent - last;
            if gap > a.cell.heartbeat_max_gap_ms {
                a.cell.heartbeat_max_gap_ms = gap;
                dom::set_body_data("hbMaxGapMs", &format!("{gap:.0}"));
            }
        }
        a.cell.heartbeat_last_ms = Some(sent);
    }
    let app = app.clone();
    spawn_local(async move {
        let beat = HeartbeatRequest::new(enabling, press);
        let result = api::command(path::HEARTBEAT, &beat).await;
        let mut a = app.borrow_mut();
        if super::lease_worker::fallback_answered(beat.press, &result)
            && let Err(e) = &result
        {
            enabling_lapsed(&mut a, e.message.clone(), e.reason.as_deref());
        }
        a.cell.heartbeat_in_flight = false;
        let rtt = dom::now_ms() - sent;
        if rtt > a.cell.heartbeat_max_rtt_ms {
            a.cell.heartbeat_max_rtt_ms = rtt;
            dom::set_body_data("hbMaxRttMs", &format!("{rtt:.0}"));
        }
        if let Err(e) = result
            && matches!(
                e.code.as_str(),
                "lease_required" | "lease_token_invalid" | "unauthenticated"
            )
        {
            api::set_lease_id(None);
            a.cell.holds_lease = false;
            a.cancel_holds();
            a.refused("lease", &e);
        }
    });
}

/// The protective stop: sent at once, by anyone signed in, whatever else is going on.
pub fn protective_stop(app: &AppRc) {
    let lang = {
        let mut a = app.borrow_mut();
        a.cancel_holds();
        a.lang
    };
    if let Some(b) = dom::by_id("estop") {
        dom::set_class(&b, "sent", true);
    }
    spawn_local(async move {
        let body = StopRequest {
            reason: tr(lang, T::StopByHmi).to_string(),
        };
        let mut last: Option<ApiError> = None;
        // Retry a few times: a stop must not be lost to one dropped request.
        for _ in 0..3 {
            match api::command(path::STOP, &body).await {
                Ok(()) => {
                    last = None;
                    break;
                }
                Err(e) => last = Some(e),
            }
        }
        match last {
            None => {
                notice("");
                dom::set_text("stop-v", tr(lang, T::StopSent));
            }
            Some(e) => notice(&tr_args(lang, T::StopFailed, &[&e.to_string()])),
        }
        if let Some(b) = dom::by_id("estop") {
            dom::set_class(&b, "sent", false);
        }
    });
}

/// Runs `call` and reports its refusal on `card`'s status line.
pub fn run<F>(app: &AppRc, card: &'static str, call: F)
where
    F: std::future::Future<Output = Result<(), ApiError>> + 'static,
{
    let app = app.clone();
    spawn_local(async move {
        if let Err(e) = call.await {
            app.borrow_mut().refused(card, &e);
        } else {
            app.borrow_mut().card_status(card, "");
        }
    });
}
