//! The force-following settings, changed under a two-person rule.
//!
//! ```text
//!  PUT /api/settings (engineer) ─▶ safety bounds ─▶ physical rules ─▶ not moving, no lease held
//!     ─▶ 202 SettingsProposal {id, checksum} (replaces an older one; nothing applied yet)
//!  POST /api/settings/confirm {proposal_id, checksum} (a second engineer, or any engineer at a
//!     cell-side station) ─▶ the same checks again ─▶ applied, recorded, audited ─▶ 200 Settings
//!  DELETE /api/settings/proposal (engineer) ─▶ withdrawn
//! ```

use super::control::at_station;
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth};
use super::library::{thresholds_of, wire_settings};
use super::session::actor;
use crate::state::{AppState, lock};
use crate::store::{audit, records};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use featherlift_cell::control::CellCommand;
use featherlift_core::Thresholds;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use featherlift_protocol::settings::{
    ConfirmSettings, Settings, SettingsHistory, SettingsProposal,
};

/// `GET /api/settings`.
pub async fn get_settings(State(state): State<AppState>, _auth: Auth) -> Json<Settings> {
    Json(wire_settings(&lock(&state.thresholds)))
}

/// The checks a change passes when proposed and again when confirmed: the safety bounds, the
/// physical rules, the cell not moving, no lease held.
fn admissible(state: &AppState, s: &Settings) -> ApiResult<Thresholds> {
    // The bounds first: a value beyond the risk assessment's bound is named as such.
    state.safety_bounds.check(s).map_err(|e| {
        let params = featherlift_protocol::Params {
            value: Some(e.value),
            limit: Some(e.bound),
            side: Some(if e.side == "below" { "lower" } else { "upper" }.to_owned()),
            ..Default::default()
        };
        ApiError::new(
            StatusCode::BAD_REQUEST,
            ErrorCode::OutsideSafetyBounds,
            e.to_string(),
        )
        .field(e.field)
        .params(params)
    })?;
    let new = thresholds_of(s)?;
    let mode = crate::telemetry::frame::wire_mode(&state.cell.handle.snapshot().mode);
    if mode.is_active() {
        return Err(ApiError::conflict(
            ErrorCode::UnsafeWhileMoving,
            format!(
                "settings cannot change while the cell is {}; stop first",
                super::refusal_params::wire_mode_kind(&mode)
            ),
        )
        .params(featherlift_protocol::Params {
            mode: Some(super::refusal_params::wire_mode_kind(&mode).to_owned()),
            ..Default::default()
        }));
    }
    if let Some(lease) = state.lease.current() {
        return Err(ApiError::conflict(
            ErrorCode::Conflict,
            format!(
                "settings cannot change while {} holds the control lease; nothing changed: ask \
                 them to release it first",
                lease.username
            ),
        )
        .reason("lease_held")
        .params(featherlift_protocol::Params::named(lease.username.clone())));
    }
    Ok(new)
}

/// `PUT /api/settings` (engineer): proposes the change (202); nothing applies until confirmed.
pub async fn put_settings(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<Settings>,
) -> ApiResult<(StatusCode, Json<SettingsProposal>)> {
    auth.require(&[Role::Engineer], "propose a settings change")?;
    admissible(&state, &body)?;
    let proposal = {
        let mut slot = lock(&state.settings_proposal);
        let proposal = SettingsProposal {
            id: slot.as_ref().map_or(1, |p| p.id + 1),
            settings: body,
            checksum: body.checksum(),
            proposed_by: auth.session.username.clone(),
            proposed_at_unix_ms: crate::store::now_unix_ms(),
        };
        *slot = Some(proposal.clone());
        proposal
    };
    let detail = serde_json::json!({
        "proposal_id": proposal.id,
        "checksum": proposal.checksum,
        "new": proposal.settings,
    })
    .to_string();
    let event = AppState::event(
        &actor(&auth),
        "settings",
        "settings_proposed",
        "ok".into(),
        detail,
    );
    if let Err(e) = state.audit(event).await {
        *lock(&state.settings_proposal) = None;
        return Err(e);
    }
    Ok((StatusCode::ACCEPTED, Json(proposal)))
}

/// `GET /api/settings/proposal`: the change waiting for confirmation (404 when none).
pub async fn get_proposal(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<SettingsProposal>> {
    lock(&state.settings_proposal)
        .clone()
        .map(Json)
        .ok_or_else(|| {
            ApiError::new(
                StatusCode::NOT_FOUND,
                ErrorCode::NotFound,
                "no settings change is waiting for confirmation",
            )
        })
}

/// `POST /api/settings/confirm` (engineer): applies the proposal it names, when sent by a
/// second engineer or at a cell-side station.
pub async fn confirm_settings(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<ConfirmSettings>,
) -> ApiResult<Json<Settings>> {
    auth.require(&[Role::Engineer], "confirm a settings change")?;
    let proposal = lock(&state.settings_proposal).clone();
    let Some(proposal) = proposal.filter(|p| p.id == body.proposal_id) else {
        return Err(ApiError::conflict(
            ErrorCode::StaleSettingsProposal,
            format!(
                "proposal {} is not the one waiting for confirmation; nothing changed: read \
                 GET /api/settings/proposal",
                body.proposal_id
            ),
        ));
    };
    if proposal.checksum != body.checksum {
        return Err(ApiError::conflict(
            ErrorCode::StaleSettingsProposal,
            format!(
                "checksum {} is not proposal {}'s ({}); nothing changed",
                body.checksum, proposal.id, proposal.checksum
            ),
        ));
    }
    if proposal.proposed_by == auth.session.username && !at_station(&state, &auth) {
        return Err(ApiError::new(
            StatusCode::FORBIDDEN,
            ErrorCode::SecondPersonRequired,
            format!(
                "{} proposed this change and may confirm it only at a cell-side station ({} is \
                 not one); a second engineer may confirm it from anywhere",
                proposal.proposed_by, auth.source
            ),
        ));
    }
    let new = admissible(&state, &proposal.settings)?;
    apply(&state, &auth, &proposal, new).await?;
    Ok(Json(proposal.settings))
}

/// Applies a confirmed proposal: the cell first, then the record and the audit (the cell's old
/// thresholds come back when the store cannot make them durable).
async fn apply(
    state: &AppState,
    auth: &Auth,
    proposal: &SettingsProposal,
    new: Thresholds,
) -> ApiResult<()> {
    let old = *lock(&state.thresholds);
    state
        .cell_command(CellCommand::SetThresholds(new))
        .await
        .map_err(ApiError::from)?;
    let (old_w, new_w) = (wire_settings(&old), proposal.settings);
    let detail = serde_json::json!({
        "proposal_id": proposal.id,
        "checksum": proposal.checksum,
        "proposed_by": proposal.proposed_by,
        "old": old_w,
        "new": new_w,
    })
    .to_string();
    let event = AppState::event(
        &actor(auth),
        "settings",
        "settings_change",
        "ok".into(),
        detail,
    );
    let user = format!(
        "{} (confirmed by {})",
        proposal.proposed_by, auth.session.username
    );
    let stored = state
        .store
        .write(move |tx| {
            records::insert_settings_change(tx, &user, &old_w, &new_w)?;
            audit::append(tx, &event)
        })
        .await;
    if let Err(e) = stored {
        let _ = state.cell_command(CellCommand::SetThresholds(old)).await;
        return Err(e.into());
    }
    *lock(&state.thresholds) = new;
    let mut slot = lock(&state.settings_proposal);
    if slot.as_ref().is_some_and(|p| p.id == proposal.id) {
        *slot = None;
    }
    Ok(())
}

/// `DELETE /api/settings/proposal` (engineer): withdraws the waiting change (404 when none).
pub async fn withdraw_proposal(State(state): State<AppState>, auth: Auth) -> ApiResult<StatusCode> {
    auth.require(&[Role::Engineer], "withdraw a settings change")?;
    let Some(proposal) = lock(&state.settings_proposal).take() else {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            ErrorCode::NotFound,
            "no settings change is waiting for confirmation",
        ));
    };
    let detail = serde_json::json!({ "proposal_id": proposal.id }).to_string();
    let event = AppState::event(
        &actor(&auth),
        "settings",
        "settings_withdrawn",
        "ok".into(),
        detail,
    );
    state.audit(event).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// `GET /api/settings/history`.
pub async fn settings_history(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<SettingsHistory>> {
    Ok(Json(SettingsHistory {
        changes: state
            .store
            .read(|c| records::settings_history(c, 200))
            .await?,
    }))
}
