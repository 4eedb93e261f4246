//! The enabling (hold-to-run) heartbeat, `POST /api/lease/heartbeat`: the press is an edge.
//!
//! ```text
//!   {"enabling": true, "press": true}  the button went down ─▶ AcquireEnable (audited)
//!   {"enabling": true}                 still held          ─▶ EnablingHeartbeat: kept, or
//!                                        409 enabling_lapsed (nothing changes; the first
//!                                        refusal after the enabling ended is audited)
//!   {"enabling": false}                released            ─▶ ReleaseEnable if held (audited)
//! ```
//! Every heartbeat also keeps the lease. A lapsed enabling (the browser stalled for more than
//! the cell's 200 ms, a stop revoked it) never comes back by itself: only a new press takes it
//! again (HG-2), so the technician is told to release the button and press it again.

use super::control::{OPERATOR, status};
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth};
use super::session::actor;
use crate::lease::EnablingEnd;
use crate::state::{Actor, AppState};
use axum::Json;
use axum::extract::State;
use featherlift_cell::control::{CellCommand, RefusalCode};
use featherlift_protocol::ErrorCode;
use featherlift_protocol::lease::{HeartbeatRequest, LeaseStatus};
use std::time::Duration;

/// `POST /api/lease/heartbeat` (holder): keeps the lease; a press takes the cell's enabling, a
/// plain `enabling: true` keeps an enabling that is still alive, `false` releases it.
pub async fn heartbeat(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<HeartbeatRequest>,
) -> ApiResult<Json<LeaseStatus>> {
    auth.require(OPERATOR, "send the enabling heartbeat")?;
    if body.press && !body.enabling {
        return Err(ApiError::invalid(
            "press: true needs enabling: true (a press is the enabling button going down)",
        )
        .field("press"));
    }
    let id = auth.session.id;
    state.lease.heartbeat(id, auth.lease_token.as_deref())?;
    let a = actor(&auth);
    match (body.enabling, body.press) {
        (true, true) => {
            super::control::require_station(&state, &auth, "the enabling is pressed")?;
            press(&state, &a, id).await?
        }
        (true, false) => keep(&state, &a, id).await?,
        (false, _) => release(&state, &a, id).await?,
    }
    Ok(Json(status(&state, id)))
}

async fn press(state: &AppState, a: &Actor, id: u64) -> ApiResult<()> {
    state
        .command(
            a,
            "enabling_on",
            CellCommand::AcquireEnable { holder_id: id },
            r#"{"press":true}"#.into(),
        )
        .await?;
    state.lease.enabling_kept(id);
    Ok(())
}

async fn keep(state: &AppState, a: &Actor, id: u64) -> ApiResult<()> {
    match state
        .cell_command(CellCommand::EnablingHeartbeat { holder_id: id })
        .await
    {
        Ok(_) => {
            state.lease.enabling_kept(id);
            Ok(())
        }
        Err(r)
            if matches!(
                r.code,
                RefusalCode::EnablingExpired | RefusalCode::NotEnabled
            ) =>
        {
            let end = state.lease.enabling_lapse(id).unwrap_or(EnablingEnd {
                since_last_beat: None,
                first_report: false,
            });
            let e = lapsed(end, state.cell.enabling_timeout);
            if end.first_report {
                audit_lapse(state, a, &e, end).await;
            }
            Err(e)
        }
        Err(r) => Err(r.into()),
    }
}

async fn release(state: &AppState, a: &Actor, id: u64) -> ApiResult<()> {
    state.lease.enabling_released(id);
    if state.cell.handle.snapshot().enabling_holder == Some(id) {
        state
            .command(
                a,
                "enabling_off",
                CellCommand::ReleaseEnable { holder_id: id },
                String::new(),
            )
            .await?;
    }
    Ok(())
}

/// The 409 for a plain heartbeat that found no live enabling.
fn lapsed(end: EnablingEnd, timeout: Duration) -> ApiError {
    let timeout_ms = timeout.as_millis();
    let params = end
        .since_last_beat
        .map_or_else(featherlift_protocol::Params::default, |since| {
            featherlift_protocol::Params::over(since.as_millis() as f64, timeout_ms as f64, "ms")
        });
    let (reason, message) = match end.since_last_beat {
        Some(since) if since > timeout => (
            "timed_out",
            format!(
                "the enabling lapsed {} ms ago (no heartbeat reached the cell for {} ms, more than \
             its {timeout_ms} ms); nothing moves: release the enabling button and press it again",
                (since - timeout).as_millis(),
                since.as_millis(),
            ),
        ),
        Some(since) => (
            "ended_by_cell",
            format!(
                "the enabling ended {} ms after its last heartbeat (a stop or the cell ended it); \
             nothing moves: release the enabling button and press it again",
                since.as_millis(),
            ),
        ),
        None => (
            "not_held",
            "the enabling is not held (it was released, or never pressed under this lease); \
                 nothing moves: release the enabling button and press it again"
                .to_owned(),
        ),
    };
    ApiError::conflict(ErrorCode::EnablingLapsed, message)
        .params(params)
        .reason(reason)
}

/// Audits the first refused heartbeat after an enabling ended (not the ones that follow).
async fn audit_lapse(state: &AppState, a: &Actor, e: &ApiError, end: EnablingEnd) {
    let detail = serde_json::json!({
        "since_last_beat_ms": end.since_last_beat.map(|d| d.as_millis() as u64),
        "message": e.message,
    })
    .to_string();
    let event = AppState::event(
        a,
        "command",
        "enabling_lapsed",
        format!("refused:{}", e.code),
        detail,
    );
    if let Err(err) = state.audit(event).await {
        tracing::error!(code = %err.code, "could not audit the enabling lapse");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn end(since_ms: Option<u64>) -> EnablingEnd {
        EnablingEnd {
            since_last_beat: since_ms.map(Duration::from_millis),
            first_report: true,
        }
    }

    #[test]
    fn the_lapse_message_says_how_long_ago_and_what_to_do() {
        let timeout = Duration::from_millis(200);
        let e = lapsed(end(Some(550)), timeout);
        assert_eq!(e.status, axum::http::StatusCode::CONFLICT);
        assert_eq!(e.code, "enabling_lapsed");
        assert!(
            e.message.starts_with("the enabling lapsed 350 ms ago"),
            "{}",
            e.message
        );
        assert!(
            e.message.contains("for 550 ms, more than its 200 ms"),
            "{}",
            e.message
        );
        for since in [Some(550), Some(30), None] {
            let m = lapsed(end(since), timeout).message;
            assert!(
                m.ends_with("release the enabling button and press it again"),
                "{m}"
            );
        }
        assert!(lapsed(end(Some(30)), timeout).message.contains("a stop"));
        // The reason tells a stalled page (a lapse) from an enabling a stop ended.
        let reason = |since| lapsed(end(since), timeout).reason;
        assert_eq!(reason(Some(550)).as_deref(), Some("timed_out"));
        assert_eq!(reason(Some(30)).as_deref(), Some("ended_by_cell"));
        assert_eq!(reason(None).as_deref(), Some("not_held"));
        assert!(lapsed(end(None), timeout).message.contains("not held"));
    }
}
