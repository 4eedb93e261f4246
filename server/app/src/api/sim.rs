//! The technician's physical acts on the simulated cell, over HTTP: taking the fixture off the
//! sensor and mounting it, taking the payload off the fixture, clamping it on, fastening the seated part to the structure, opening the clamps; and
//! where the simulated structure stands. Simulation only: on the real drivers every route
//! answers 404 `simulation_only` (a person does these things at a real cell).
//!
//! Data flow: request ─▶ simulation check ─▶ role + lease ([`leased`]) ─▶ arm at standstill
//! ─▶ [`SimControl`] request (takes effect at the next simulated cycle) ─▶ wait until the
//! simulation's ground truth shows it ─▶ audit (`sim_*` events, refusals too) ─▶
//! [`SimActAck`] with the cell's flags.

use super::control::leased;
use super::error::{ApiError, ApiResult};
use super::extract::Auth;
use super::session::actor;
use crate::cellhost::{SimWorld, seated_face_from_load};
use crate::state::AppState;
use crate::telemetry::frame::{sim_flags, wire_pose};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use featherlift_cell::sim::{LoadSlot, SimControl};
use featherlift_protocol::ErrorCode;
use featherlift_protocol::telemetry::{SimActAck, SimPin, SimStructure};
use std::time::{Duration, Instant};

/// How long an act may take to show in the simulation (a few cycles; generous for a loaded
/// machine).
const SETTLE: Duration = Duration::from_secs(2);

fn simulation(state: &AppState) -> ApiResult<(SimControl, SimWorld)> {
    match (&state.cell.sim, &state.cell.sim_world) {
        (Some(sim), Some(world)) => Ok((sim.clone(), world.clone())),
        _ => Err(ApiError::new(
            StatusCode::NOT_FOUND,
            ErrorCode::SimulationOnly,
            "the technician's acts exist only on the simulated cell (the drivers are real: a person does this)",
        )),
    }
}

/// One act: checks, the request, the wait for its effect, the audit.
async fn act(
    state: &AppState,
    auth: &Auth,
    event: &str,
    what: &str,
    request: impl FnOnce(&SimControl, &SimWorld) -> Result<(), ApiError>,
    done: fn(&SimControl) -> bool,
) -> ApiResult<Json<SimActAck>> {
    let (sim, world) = simulation(state)?;
    leased(state, auth, what)?;
    let a = actor(auth);
    let checked = if state.cell.handle.snapshot().supervisor.standstill {
        request(&sim, &world)
    } else {
        Err(ApiError::conflict(
            ErrorCode::UnsafeWhileMoving,
            format!("cannot {what} while the arm moves: wait for standstill"),
        ))
    };
    if let Err(e) = checked {
        let result = format!("refused:{}", e.code);
        let _ = state
            .audit(AppState::event(
                &a,
                "command",
                event,
                result,
                e.message.clone(),
            ))
            .await;
        return Err(e);
    }
    let start = Instant::now();
    while !done(&sim) {
        if start.elapsed() > SETTLE {
            return Err(ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                ErrorCode::Internal,
                format!(
                    "the simulated cell did not show the act ({what}) within {} s",
                    SETTLE.as_secs()
                ),
            ));
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let flags = sim_flags(&sim.truth());
    let detail = serde_json::to_string(&flags).unwrap_or_default();
    let seq = state
        .audit(AppState::event(&a, "command", event, "ok".into(), detail))
        .await?;
    Ok(Json(SimActAck {
        audit_seq: seq,
        sim: flags,
    }))
}

/// `POST /api/sim/payload/remove` (holder): the payload off the fixture and out of the cell
/// (before the fixture calibration).
pub async fn payload_remove(
    State(state): State<AppState>,
    auth: Auth,
) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_payload_remove",
        "take the payload off the fixture",
        |sim, _| {
            if sim.truth().fastened {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the payload is fastened to the structure: open the clamps instead",
                ));
            }
            sim.unmount(LoadSlot::Payload);
            Ok(())
        },
        |s| {
            let t = s.truth();
            !t.payload_on_arm && t.base_from_payload.is_none()
        },
    )
    .await
}

/// `POST /api/sim/fixture/remove` (holder): the fixture off the sensor (before the offset
/// stage, which calibrates the sensor with nothing mounted). Refused while the part is clamped
/// on it.
pub async fn fixture_remove(
    State(state): State<AppState>,
    auth: Auth,
) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_fixture_remove",
        "take the fixture off",
        |sim, _| {
            if sim.truth().payload_on_arm {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the part is clamped on the fixture: take the part off first",
                ));
            }
            if sim.loads()[LoadSlot::Fixture as usize].is_none() {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "there is no fixture on the sensor",
                ));
            }
            sim.unmount(LoadSlot::Fixture);
            Ok(())
        },
        |s| s.loads()[LoadSlot::Fixture as usize].is_none(),
    )
    .await
}

/// `POST /api/sim/fixture/mount` (holder): the configured fixture mounted on the sensor
/// (declare it first with `PUT /api/loads/mounted`, so the cell expects the weight).
pub async fn fixture_mount(
    State(state): State<AppState>,
    auth: Auth,
) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_fixture_mount",
        "mount the fixture",
        |sim, world| {
            let Some(fixture) = world.fixture.clone() else {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the simulated cell has no fixture (sim.fixture is not set)",
                ));
            };
            if sim.loads()[LoadSlot::Fixture as usize].is_some() {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the fixture is on the sensor already",
                ));
            }
            sim.mount(LoadSlot::Fixture, fixture);
            Ok(())
        },
        |s| s.loads()[LoadSlot::Fixture as usize].is_some(),
    )
    .await
}

/// `POST /api/sim/payload/clamp` (holder): the configured payload clamped onto the fixture
/// (declare it first with `PUT /api/loads/mounted`, so the cell expects the weight).
pub async fn payload_clamp(
    State(state): State<AppState>,
    auth: Auth,
) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_payload_clamp",
        "clamp the payload on the fixture",
        |sim, world| {
            let Some(payload) = world.clamped_payload.clone() else {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the simulated cell has no payload (sim.payload is not set)",
                ));
            };
            let truth = sim.truth();
            if truth.fastened || (truth.base_from_payload.is_some() && !truth.payload_on_arm) {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the payload is on the structure, not on the fixture: it cannot be clamped on again here",
                ));
            }
            sim.mount(LoadSlot::Payload, payload);
            Ok(())
        },
        |s| s.truth().payload_on_arm,
    )
    .await
}

/// `POST /api/sim/fasten` (holder): fastens the part to the structure; refused (409) unless it
/// is seated on its locating pins.
pub async fn fasten(State(state): State<AppState>, auth: Auth) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_fasten",
        "fasten the part",
        |sim, _| {
            sim.fasten()
                .map_err(|e| ApiError::conflict(ErrorCode::Conflict, e.to_string()))
        },
        |s| s.truth().fastened,
    )
    .await
}

/// `POST /api/sim/clamps/open` (holder): opens the fixture's clamps; a fastened part stays on
/// the structure. Refused unless the part is fastened (an unfastened part would fall).
pub async fn clamps_open(State(state): State<AppState>, auth: Auth) -> ApiResult<Json<SimActAck>> {
    act(
        &state,
        &auth,
        "sim_clamps_open",
        "open the clamps",
        |sim, _| {
            let truth = sim.truth();
            if !truth.payload_on_arm {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "there is no payload clamped on the fixture",
                ));
            }
            if !truth.fastened {
                return Err(ApiError::conflict(
                    ErrorCode::Conflict,
                    "the part is not fastened to the structure: opening the clamps would drop it",
                ));
            }
            sim.release_payload();
            Ok(())
        },
        |s| !s.truth().payload_on_arm,
    )
    .await
}

/// `GET /api/sim/structure` (any signed-in user): the simulated structure as configured.
pub async fn structure(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<SimStructure>> {
    let (_, world) = simulation(&state)?;
    let Some(s) = world.structure else {
        return Err(ApiError::not_found(
            "a simulated structure (the cell has no payload configured)",
        ));
    };
    let seated = world
        .clamped_payload
        .as_ref()
        .map(|p| wire_pose(&(s.base_from_face * seated_face_from_load(&p.load))));
    let payload_in_tool = world
        .clamped_payload
        .as_ref()
        .map(|p| wire_pose(&(world.sensor_from_tool.inverse() * p.sensor_from_load)));
    Ok(Json(SimStructure {
        face_pose_in_base: wire_pose(&s.base_from_face),
        half_extent_mm: [s.half_extent_m.x * 1000.0, s.half_extent_m.y * 1000.0],
        pins: s
            .pins
            .iter()
            .map(|p| SimPin {
                position_on_face_mm: [
                    p.position_on_face_m.x * 1000.0,
                    p.position_on_face_m.y * 1000.0,
                ],
                radius_mm: p.radius_m * 1000.0,
                length_mm: p.length_m * 1000.0,
                chamfer_mm: p.chamfer_m * 1000.0,
            })
            .collect(),
        payload_seated_pose_in_base: seated,
        payload_in_tool,
    }))
}
