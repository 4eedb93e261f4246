//! The state snapshot, the audit trail (engineer, supervisor) and `/metrics`.

use super::error::ApiResult;
use super::extract::Auth;
use crate::state::AppState;
use crate::store::audit::{self, AuditRow};
use axum::Json;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use featherlift_protocol::auth::Role;
use featherlift_protocol::telemetry::TelemetryFrame;

/// `GET /api/state`.
pub async fn state_snapshot(State(state): State<AppState>, _auth: Auth) -> Json<TelemetryFrame> {
    Json(crate::telemetry::sampler::current_frame(&state, 0))
}

/// `GET /api/audit` (engineer, supervisor): the newest 500 rows.
pub async fn audit_trail(
    State(state): State<AppState>,
    auth: Auth,
) -> ApiResult<Json<Vec<AuditRow>>> {
    auth.require(&[Role::Engineer, Role::Supervisor], "read the audit trail")?;
    Ok(Json(state.store.read(|c| audit::recent(c, 500)).await?))
}

/// `GET /metrics` (Prometheus text format).
pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    let text = crate::metrics::render(
        &state.metrics,
        &state.cell.handle.snapshot(),
        state.cell.handle.realtime().and_then(|r| r.fifo_priority),
        state.store.counts(),
        state.store.is_healthy(),
    );
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text)
}
