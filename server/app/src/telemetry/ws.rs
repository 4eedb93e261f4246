//! The telemetry WebSocket: authenticated at the upgrade (session cookie or bearer token),
//! Origin checked against the server's own origin and `http.allowed_origins`, small client
//! messages only (at most 10 per second), and latest-value delivery at the client's rate.
//!
//! ```text
//!   sampler ──watch (latest JSON text)──▶ per client: tick at its rate ─▶ send (timeout)
//!   client ──{"rate_hz": n}──▶ rate change;  anything else ─▶ close 1008
//! ```
//! A supervisor's open socket keeps the session alive (refreshing its idle timer once a
//! second); other roles' sockets end with the session.
//! A client that cannot keep up misses frames (watch keeps only the newest); a client whose
//! send does not complete within the timeout is dropped. Neither can delay the cell or the
//! other clients.

use crate::api::error::ApiError;
use crate::api::extract::token_of;
use crate::state::AppState;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{FromRequestParts, Request, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use featherlift_protocol::telemetry::{
    ClientMessage, DEFAULT_RATE_HZ, MAX_CLIENT_MESSAGE_BYTES, MAX_RATE_HZ,
};
use futures_util::{SinkExt, StreamExt};
use std::sync::atomic::Ordering;
use std::time::Duration;

const SEND_TIMEOUT: Duration = Duration::from_secs(2);
/// Most client messages per second; more closes the connection (1008).
const MAX_CLIENT_MESSAGES_PER_S: u32 = 10;

/// `GET /api/telemetry` (any signed-in user).
pub async fn upgrade(State(state): State<AppState>, req: Request) -> Response {
    let (mut parts, _body) = req.into_parts();
    let headers = parts.headers.clone();
    if let Some(origin) = headers.get(axum::http::header::ORIGIN) {
        let host = headers
            .get(axum::http::header::HOST)
            .and_then(|h| h.to_str().ok());
        let ok = origin
            .to_str()
            .is_ok_and(|o| crate::server::guard::origin_allowed(&state.config.http, o, host));
        if !ok {
            return ApiError::new(
                StatusCode::FORBIDDEN,
                ErrorCode::OriginNotAllowed,
                "this Origin may not open the telemetry WebSocket",
            )
            .into_response();
        }
    }
    let Some(session) = token_of(&parts).and_then(|t| state.sessions.touch(&t).map(|s| (t, s)))
    else {
        return ApiError::unauthenticated().into_response();
    };
    if state.metrics.clients.load(Ordering::Relaxed) as usize >= state.config.telemetry.max_clients
    {
        return ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::Conflict,
            "too many telemetry clients",
        )
        .into_response();
    }
    let ws = match WebSocketUpgrade::from_request_parts(&mut parts, &state).await {
        Ok(ws) => ws,
        Err(rejection) => {
            return ApiError::new(
                rejection.status(),
                ErrorCode::UpgradeRequired,
                format!(
                    "GET /api/telemetry is a WebSocket: {}",
                    rejection.body_text()
                ),
            )
            .into_response();
        }
    };
    ws.max_message_size(MAX_CLIENT_MESSAGE_BYTES)
        .max_frame_size(MAX_CLIENT_MESSAGE_BYTES)
        .max_write_buffer_size(256 * 1024)
        .on_upgrade(move |socket| serve(state, socket, session.0, session.1.role))
}

async fn close(
    socket: &mut futures_util::stream::SplitSink<WebSocket, Message>,
    code: u16,
    reason: &'static str,
) {
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: Utf8Bytes::from_static(reason),
        })))
        .await;
}

/// How often an open socket of a watching supervisor refreshes the session's idle timer.
const KEEP_ALIVE_PERIOD: Duration = Duration::from_secs(1);

/// True while the session of `token` is live; a supervisor's socket keeps it alive (the
/// supervisor watches without clicking), other roles' sockets only check it.
fn session_live(
    state: &AppState,
    token: &str,
    role: Role,
    last_refresh: &mut std::time::Instant,
) -> bool {
    if role == Role::Supervisor && last_refresh.elapsed() >= KEEP_ALIVE_PERIOD {
        *last_refresh = std::time::Instant::now();
        return state.sessions.touch(token).is_some();
    }
    state.sessions.peek(token).is_some()
}

async fn serve(state: AppState, socket: WebSocket, token: String, role: Role) {
    state.metrics.clients.fetch_add(1, Ordering::Relaxed);
    let (mut tx, mut rx) = socket.split();
    let mut frames = state.telemetry.clone();
    let mut rate_hz = DEFAULT_RATE_HZ;
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / rate_hz));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut first = true;
    let mut window = (std::time::Instant::now(), 0u32);
    let mut last_refresh = std::time::Instant::now();
    loop {
        tokio::select! {
            _ = ticker.tick() => {
                if !session_live(&state, &token, role, &mut last_refresh) {
                    close(&mut tx, 1008, "session ended").await;
                    break;
                }
                if !first && !frames.has_changed().unwrap_or(false) { continue; }
                first = false;
                let text = frames.borrow_and_update().clone();
                match tokio::time::timeout(SEND_TIMEOUT, tx.send(Message::Text(text))).await {
                    Ok(Ok(())) => { state.metrics.frames_sent.fetch_add(1, Ordering::Relaxed); }
                    _ => { state.metrics.clients_dropped.fetch_add(1, Ordering::Relaxed); break; }
                }
            }
            incoming = rx.next() => {
                if window.0.elapsed() >= Duration::from_secs(1) {
                    window = (std::time::Instant::now(), 0);
                }
                window.1 += 1;
                if window.1 > MAX_CLIENT_MESSAGES_PER_S {
                    close(&mut tx, 1008, "too many messages").await;
                    state.metrics.clients_dropped.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                match incoming {
                Some(Ok(Message::Text(text))) => match serde_json::from_str::<ClientMessage>(&text) {
                    Ok(m) if m.rate_hz.is_finite() && (1.0..=MAX_RATE_HZ).contains(&m.rate_hz) => {
                        rate_hz = m.rate_hz;
                        ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / rate_hz));
                        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
                    }
                    _ => {
                        close(&mut tx, 1008, "expected {\"rate_hz\": 1..=60}").await;
                        state.metrics.clients_dropped.fetch_add(1, Ordering::Relaxed);
                        break;
                    }
                },
                Some(Ok(Message::Ping(_) | Message::Pong(_))) => {}
                Some(Ok(Message::Binary(_))) => {
                    close(&mut tx, 1003, "text messages only").await;
                    break;
                }
                Some(Ok(Message::Close(_))) | None => break,
                Some(Err(_)) => {
                    state.metrics.clients_dropped.fetch_add(1, Ordering::Relaxed);
                    break;
                }
            }},
        }
    }
    state.metrics.clients.fetch_sub(1, Ordering::Relaxed);
}
