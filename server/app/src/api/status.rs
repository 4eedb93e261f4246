//! The state snapshot, the audit trail (engineer, supervisor) and `/metrics`.

use super::error::ApiResult;
use super::extract::Auth;
use crate::state::AppState;
use crate::store::audit::{self, AuditRow};
use axum::Json;
use axum::extract::State;
use axum::http::{HeaderMap, header};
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

/// `GET /metrics`: OpenMetrics text when the `Accept` header asks for it, else Prometheus text.
pub async fn metrics(State(state): State<AppState>, headers: HeaderMap) -> impl IntoResponse {
    let openmetrics = headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.contains("application/openmetrics-text"));
    let text = crate::metrics::render(&state, openmetrics);
    let content_type = if openmetrics {
        crate::metrics::OPENMETRICS_CONTENT_TYPE
    } else {
        crate::metrics::PROMETHEUS_CONTENT_TYPE
    };
    ([(header::CONTENT_TYPE, content_type)], text)
}
