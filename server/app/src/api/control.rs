//! The control lease, guiding, unload, protective stop and reset, re-tare, and the simulated
//! cell's virtual hand (the enabling heartbeat is in [`super::enabling`]).

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth};
use super::session::actor;
use crate::state::{Actor, AppState, lock};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use featherlift_cell::control::{CellCommand, GuidingSubMode as CellSubMode};
use featherlift_cell::sim::HandAction;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use featherlift_protocol::lease::{LeaseGrant, LeaseStatus};
use featherlift_protocol::motion::{
    CommandAccepted, GuidingStart, GuidingSubMode, StopRequest, UnloadStart, VirtualHand,
    VirtualHandAck,
};
use nalgebra::Vector3;
use std::time::Duration;

/// The role that holds the lease and commands motion.
pub(super) const OPERATOR: &[Role] = &[Role::Operator];

/// The lease as `session_id` sees it.
pub(super) fn status(state: &AppState, session_id: u64) -> LeaseStatus {
    let lease = state.lease.current();
    let snapshot = state.cell.handle.snapshot();
    LeaseStatus {
        holder: lease.as_ref().map(|l| l.username.clone()),
        held_by_you: lease.as_ref().is_some_and(|l| l.session_id == session_id),
        enabling: snapshot.supervisor.enabling && snapshot.enabling_holder.is_some(),
        lease_timeout_ms: state.lease.timeout().as_millis() as u64,
    }
}

/// Checks role and lease of a motion-affecting request.
pub fn leased(state: &AppState, auth: &Auth, action: &str) -> ApiResult<()> {
    auth.require(OPERATOR, action)?;
    state
        .lease
        .check(auth.session.id, auth.lease_token.as_deref())?;
    Ok(())
}

/// Ends the lease of `session_id` if it holds it (release, sign-out, revocation): the enabling
/// is released (the arm stands still), a sequence in progress is latched in a protective stop
/// (so whoever holds the lease next cannot resume it by enabling), and the loss is audited.
pub async fn end_lease(state: &AppState, session_id: u64, actor: &Actor, event: &str) {
    if state.lease.release(session_id).is_some() {
        let _ = state
            .cell_command(CellCommand::ReleaseEnable {
                holder_id: session_id,
            })
            .await;
        let stopped = crate::telemetry::sampler::in_sequence(&state.cell.handle.snapshot().mode)
            && state
                .protective_stop_by(format!("{} (lease ended: {event})", actor.username))
                .await
                .is_ok();
        let _ = state
            .audit(AppState::event(
                actor,
                "lease",
                event,
                "ok".into(),
                serde_json::json!({ "protective_stop": stopped }).to_string(),
            ))
            .await;
    }
}

/// `GET /api/lease`.
pub async fn get_lease(State(state): State<AppState>, auth: Auth) -> Json<LeaseStatus> {
    Json(status(&state, auth.session.id))
}

/// True when the request comes from a cell-side station (`[stations] allowed`); an in-process
/// request (no socket address) is the cell computer itself.
pub fn at_station(state: &AppState, auth: &Auth) -> bool {
    auth.source
        .parse::<std::net::IpAddr>()
        .map_or(true, |address| {
            state
                .config
                .stations
                .allows(address, auth.client_certificate_sha256.as_ref())
        })
}

/// Refuses `action` unless the request comes from a cell-side station (`[stations] allowed`).
/// An in-process request (no socket address) is the cell computer itself.
pub fn require_station(state: &AppState, auth: &Auth, action: &str) -> ApiResult<()> {
    if at_station(state, auth) {
        return Ok(());
    }
    let stations = &state.config.stations;
    let address = &auth.source;
    let listed: Vec<String> = stations.allowed.iter().map(|n| n.to_string()).collect();
    let client = match &auth.client_certificate_sha256 {
        Some(c) => format!(
            "{address} with certificate {}",
            crate::config::short_fingerprint(c)
        ),
        None if stations.wants_client_certificates() => format!("{address} without a certificate"),
        None => address.clone(),
    };
    Err(ApiError::new(
        StatusCode::FORBIDDEN,
        ErrorCode::StationNotAllowed,
        format!(
            "{action} only from a cell-side station: {client} is not in [stations] allowed ({}); \
             from here you may watch and send STOP",
            listed.join(", ")
        ),
    ))
}

/// `POST /api/lease` (operator, at a station): acquire.
pub async fn acquire(State(state): State<AppState>, auth: Auth) -> ApiResult<Json<LeaseGrant>> {
    auth.require(OPERATOR, "hold the control lease")?;
    require_station(&state, &auth, "the control lease is taken")?;
    let a = actor(&auth);
    match state.lease.acquire(auth.session.id, &auth.session.username) {
        Ok((lease, fresh)) => {
            if fresh
                && let Err(e) = state
                    .audit(AppState::event(
                        &a,
                        "lease",
                        "lease_acquire",
                        "ok".into(),
                        String::new(),
                    ))
                    .await
            {
                state.lease.release(auth.session.id);
                return Err(e);
            }
            Ok(Json(LeaseGrant {
                lease_id: lease.lease_id,
                status: status(&state, auth.session.id),
            }))
        }
        Err(e) => Err(e.into()),
    }
}

/// `DELETE /api/lease` (holder): release.
pub async fn release(State(state): State<AppState>, auth: Auth) -> ApiResult<StatusCode> {
    auth.require(OPERATOR, "release the control lease")?;
    state
        .lease
        .check(auth.session.id, auth.lease_token.as_deref())?;
    end_lease(&state, auth.session.id, &actor(&auth), "lease_release").await;
    Ok(StatusCode::NO_CONTENT)
}

fn sub_mode(m: &GuidingSubMode) -> ApiResult<CellSubMode> {
    Ok(match m {
        GuidingSubMode::Free => CellSubMode::Free,
        GuidingSubMode::TranslationOnly => CellSubMode::TranslationOnly,
        GuidingSubMode::RotationOnly => CellSubMode::RotationOnly,
        GuidingSubMode::Locks { locks } => {
            CellSubMode::Locks(crate::telemetry::frame::cell_locks(locks))
        }
        GuidingSubMode::Insertion { axis_in_tool: a } => {
            if !featherlift_protocol::all_finite(a) {
                return Err(ApiError::invalid("insertion axis_in_tool must be finite"));
            }
            CellSubMode::Insertion {
                axis_in_tool: Vector3::new(a[0], a[1], a[2]),
            }
        }
    })
}

/// `POST /api/guiding/start` (holder).
pub async fn guiding_start(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<GuidingStart>,
) -> ApiResult<Json<CommandAccepted>> {
    leased(&state, &auth, "start guiding")?;
    let speed_scale = body.speed_scale.unwrap_or(1.0);
    let cmd = CellCommand::StartGuiding {
        sub_mode: sub_mode(&body.sub_mode)?,
        speed_scale,
    };
    let detail = serde_json::to_string(&body).unwrap_or_default();
    Ok(Json(
        state
            .command(&actor(&auth), "guiding_start", cmd, detail)
            .await?,
    ))
}

macro_rules! leased_command {
    ($(#[$doc:meta])* $name:ident, $event:literal, $action:literal, $cmd:expr) => {
        $(#[$doc])*
        pub async fn $name(State(state): State<AppState>, auth: Auth) -> ApiResult<Json<CommandAccepted>> {
            leased(&state, &auth, $action)?;
            Ok(Json(state.command(&actor(&auth), $event, $cmd, String::new()).await?))
        }
    };
}

leased_command!(
    /// `POST /api/guiding/stop` (holder).
    guiding_stop, "guiding_stop", "stop guiding", CellCommand::StopGuiding);
leased_command!(
    /// `POST /api/unload/pause` (holder).
    unload_pause, "unload_pause", "pause the unload", CellCommand::PauseUnload);
leased_command!(
    /// `POST /api/unload/resume` (holder).
    unload_resume, "unload_resume", "resume the unload", CellCommand::ResumeUnload);
leased_command!(
    /// `POST /api/unload/abort` (holder).
    unload_abort, "unload_abort", "abort the unload", CellCommand::AbortUnload);
leased_command!(
    /// `POST /api/unload/fastened` (holder): the part is fastened to the structure.
    confirm_fastened, "confirm_fastened", "confirm fastening", CellCommand::ConfirmFastened);
leased_command!(
    /// `POST /api/reset` (holder): clears a latched stop (re-arm only; nothing moves).
    reset, "reset_stop", "reset a protective stop", CellCommand::ResetStop);
leased_command!(
    /// `POST /api/retare` (holder): bumpless re-tare at verified standstill.
    retare, "retare", "re-tare", CellCommand::Retare);
leased_command!(
    /// `POST /api/calibration/verify` (holder): check the calibration at rest.
    verify, "verification_start", "verify the calibration", CellCommand::StartVerification);

/// `POST /api/unload/start` (holder).
pub async fn unload_start(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<UnloadStart>,
) -> ApiResult<Json<CommandAccepted>> {
    leased(&state, &auth, "start the unload")?;
    let detail = format!("{{\"duration_s\":{}}}", body.duration_s);
    Ok(Json(
        state
            .command(
                &actor(&auth),
                "unload_start",
                CellCommand::StartUnload {
                    duration_s: body.duration_s,
                },
                detail,
            )
            .await?,
    ))
}

/// `POST /api/stop`: any signed-in user, always; no lease, no role check, and also a session
/// that went idle while its page stayed open (audited under its user).
/// The body is optional; even an unreadable body stops the arm (the reason is then recorded as
/// unreadable).
pub async fn protective_stop(
    State(state): State<AppState>,
    stop_auth: crate::api::session::StopAuth,
    body: axum::body::Bytes,
) -> ApiResult<Json<CommandAccepted>> {
    let auth = stop_auth.auth;
    let reason = if body.is_empty() {
        String::new()
    } else {
        serde_json::from_slice::<StopRequest>(&body)
            .map(|b| b.reason)
            .unwrap_or_else(|_| "(unreadable reason)".to_owned())
    };
    let reason: String = reason.chars().take(200).collect();
    let detail = if stop_auth.idle_expired {
        serde_json::json!({ "reason": reason, "session_idle_expired": true })
    } else {
        serde_json::json!({ "reason": reason })
    }
    .to_string();
    let by = actor(&auth);
    *lock(&state.stop_requested_by) = Some(format!("{} ({})", by.username, by.role));
    Ok(Json(
        state
            .command(
                &actor(&auth),
                "protective_stop",
                CellCommand::ProtectiveStop,
                detail,
            )
            .await?,
    ))
}

/// `POST /api/sim/hand` (holder, simulation only).
pub async fn virtual_hand(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<VirtualHand>,
) -> ApiResult<Json<VirtualHandAck>> {
    let Some(sim) = state.cell.sim.clone() else {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            ErrorCode::SimulationOnly,
            "the virtual hand exists only on the simulated cell",
        ));
    };
    leased(&state, &auth, "use the virtual hand")?;
    let f = body.force_in_base_n;
    let t = body.torque_in_base_nm;
    let p = body.point_in_load_mm;
    let in_range = |v: &[f64; 3], max: f64| v.iter().all(|x| x.is_finite() && x.abs() <= max);
    if !in_range(&f, 2000.0)
        || !in_range(&t, 500.0)
        || !in_range(&p, 3000.0)
        || !(1..=60_000).contains(&body.duration_ms)
    {
        return Err(ApiError::invalid(
            "virtual hand: each |force| <= 2000 N, |torque| <= 500 N·m, |point| <= 3000 mm, duration 1..=60000 ms",
        ));
    }
    let action = HandAction::Wrench {
        point_in_load_m: Vector3::new(p[0], p[1], p[2]) / 1000.0,
        force_in_base_n: Vector3::new(f[0], f[1], f[2]),
        torque_in_base_n_m: Vector3::new(t[0], t[1], t[2]),
    };
    sim.set_hand(action, Some(Duration::from_millis(body.duration_ms)))
        .map_err(|e| ApiError::invalid(e.to_string()))?;
    let detail = serde_json::to_string(&body).unwrap_or_default();
    let seq = state
        .audit(AppState::event(
            &actor(&auth),
            "command",
            "virtual_hand",
            "ok".into(),
            detail,
        ))
        .await?;
    Ok(Json(VirtualHandAck { audit_seq: seq }))
}
