//! Calibration: start a stage (poses planned here, visited by the cell), progress, result,
//! accept or reject (engineer, naming the pending result by its stored id), history. Results
//! are stored with their raw samples by the telemetry sampler the moment the cell finishes a
//! fit (see `telemetry::sampler`); from then on the telemetry frame names the pending id.

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth};
use super::session::actor;
use crate::state::{AppState, lock};
use crate::store::records;
use crate::telemetry::frame::{ServerView, cell_stage, telemetry_frame};
use axum::Json;
use axum::extract::State;
use featherlift_cell::control::{CalibrationStage, CellCommand, MAX_CALIBRATION_POSES};
use featherlift_core::geometry::PoseContext;
use featherlift_core::planning::{CalibrationPlanner, PlannerSettings};
use featherlift_protocol::ErrorCode;
use featherlift_protocol::Params;
use featherlift_protocol::auth::Role;
use featherlift_protocol::calibration::{
    CalibrationDecision, CalibrationHistory, CalibrationProgress, CalibrationResult,
    CalibrationStart, Decision, Stage,
};
use featherlift_protocol::motion::CommandAccepted;

/// Default number of poses of a fixture or payload stage.
pub const DEFAULT_POSES: usize = 8;

/// Tilts of 20..40 degrees from the start pose: enough spread for the fit, and (from the
/// flange-down start pose, A5 = 70 deg) well away from the wrist singularity, where the cell's
/// singularity hold would stop the automatic motion (the planner's default reaches 60 deg).
fn planner_settings() -> PlannerSettings {
    PlannerSettings {
        min_tilt_deg: 20.0,
        max_tilt_deg: 40.0,
        ..PlannerSettings::default()
    }
}

/// `POST /api/calibration/start` (holder).
pub async fn start(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<CalibrationStart>,
) -> ApiResult<Json<CommandAccepted>> {
    super::control::leased(&state, &auth, "run a calibration")?;
    let snapshot = state.cell.handle.snapshot();
    let Some(start) = snapshot.joints_rad else {
        return Err(ApiError::conflict(
            ErrorCode::Conflict,
            "no robot state yet: the cell is not connected",
        ));
    };
    let count = match (body.stage, body.pose_count) {
        (Stage::Offset, None | Some(1)) => 1,
        (Stage::Offset, Some(n)) => {
            return Err(
                ApiError::invalid(format!("the offset stage uses 1 pose, not {n}"))
                    .field("pose_count")
                    .params(Params {
                        count: Some(n.into()),
                        min: Some(1.0),
                        max: Some(1.0),
                        ..Params::default()
                    }),
            );
        }
        (_, None) => DEFAULT_POSES.min(MAX_CALIBRATION_POSES - 1),
        (_, Some(n)) if (3..MAX_CALIBRATION_POSES as u32).contains(&n) => n as usize,
        (_, Some(n)) => {
            return Err(ApiError::invalid(format!(
                "pose_count {n} is outside 3..={} (the park pose ends the stage)",
                MAX_CALIBRATION_POSES - 1
            ))
            .field("pose_count")
            .params(Params {
                count: Some(n.into()),
                min: Some(3.0),
                max: Some((MAX_CALIBRATION_POSES - 1) as f64),
                ..Params::default()
            }));
        }
    };
    let stage = cell_stage(body.stage);
    let mut poses = if stage == CalibrationStage::Offset {
        vec![start]
    } else {
        let (model, flange_from_sensor, down) = (
            state.cell.model.clone(),
            state.cell.flange_from_sensor,
            state.cell.down_in_base,
        );
        let carried = super::collision::mounted_shapes(&state).await?;
        let (scene, rule, flange_from_tool) = (
            state.cell.collision.scene.clone(),
            state.cell.admissibility,
            state.cell.flange_from_tool,
        );
        tokio::task::spawn_blocking(move || {
            let context = PoseContext {
                scene: &scene,
                carried: &carried,
                flange_from_tool,
            };
            let planner =
                CalibrationPlanner::new(&*model, flange_from_sensor, down, planner_settings())
                    .map_err(|e| e.to_string())?
                    .admitting(rule, context);
            planner
                .propose(&start, count)
                .map(|p| p.into_iter().map(|p| p.joints).collect::<Vec<_>>())
                .map_err(|e| e.to_string())
        })
        .await
        .map_err(|_| ApiError::conflict(ErrorCode::Internal, "the pose planner stopped"))?
        .map_err(|e| {
            ApiError::conflict(
                ErrorCode::Conflict,
                format!("no calibration poses from here: {e}"),
            )
        })?
    };
    // The fixture and payload stages end at the park pose, where the next load is mounted.
    if let Some(park) = state.cell.park_joints_rad
        && stage != CalibrationStage::Offset
        && poses
            .last()
            .is_none_or(|q| q.iter().zip(&park).any(|(a, b)| (a - b).abs() > 1e-6))
    {
        poses.push(park);
    }
    *lock(&state.pending_calibration) = None;
    let detail = serde_json::json!({ "stage": body.stage, "poses": poses.len() }).to_string();
    Ok(Json(
        state
            .command(
                &actor(&auth),
                "calibration_start",
                CellCommand::StartCalibration { stage, poses },
                detail,
            )
            .await?,
    ))
}

/// `GET /api/calibration/progress`: 404 when no stage runs.
pub async fn progress(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<CalibrationProgress>> {
    let frame = telemetry_frame(&state.cell.handle.snapshot(), &ServerView::default());
    frame
        .calibration_progress
        .map(Json)
        .ok_or_else(|| ApiError::not_found("a running calibration stage"))
}

/// `GET /api/calibration/result`: the newest stored result (pending or decided).
pub async fn result(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<CalibrationResult>> {
    let newest = state
        .store
        .read(|c| records::calibration_history(c, 1))
        .await?;
    newest
        .into_iter()
        .next()
        .map(Json)
        .ok_or_else(|| ApiError::not_found("a calibration result"))
}

/// `GET /api/calibration/history`.
pub async fn history(
    State(state): State<AppState>,
    _auth: Auth,
) -> ApiResult<Json<CalibrationHistory>> {
    Ok(Json(CalibrationHistory {
        results: state
            .store
            .read(|c| records::calibration_history(c, 100))
            .await?,
    }))
}

/// The refusal of a decision on `given` while `pending` waits (409 `stale_calibration`).
fn stale(given: i64, pending: Option<i64>) -> ApiError {
    let waiting = match pending {
        Some(id) => format!("calibration result {id} is the one waiting for a decision"),
        None => "no stored calibration result is waiting for a decision".to_owned(),
    };
    ApiError::conflict(
        ErrorCode::StaleCalibration,
        format!("calibration result {given} is not pending: {waiting}; nothing was decided"),
    )
}

/// Accepts or rejects the pending result, which the body must name: checked against the
/// stored id of the fit the cell holds, then the cell decides, then the store records it.
async fn decide(
    state: AppState,
    auth: Auth,
    body: CalibrationDecision,
    decision: Decision,
) -> ApiResult<Json<CommandAccepted>> {
    let (verb, event, cmd) = match decision {
        Decision::Accepted => (
            "accept calibrations",
            "calibration_accept",
            CellCommand::AcceptCalibration,
        ),
        _ => (
            "reject calibrations",
            "calibration_reject",
            CellCommand::RejectCalibration,
        ),
    };
    auth.require(&[Role::Engineer], verb)?;
    let id = body.calibration_id;
    let pending = *lock(&state.pending_calibration);
    if pending != Some(id) {
        return Err(stale(id, pending));
    }
    let accepted = state
        .command(
            &actor(&auth),
            event,
            cmd,
            format!("{{\"calibration_id\":{id}}}"),
        )
        .await?;
    let by = auth.session.username.clone();
    // Accepted while an assembly session is open: the record names it from here on.
    let session = lock(&state.assembly).as_ref().map(|open| open.id);
    state
        .store
        .write(move |tx| {
            records::decide_calibration(tx, id, decision, &by)?;
            if let (Decision::Accepted, Some(session)) = (decision, session) {
                records::set_assembly_calibration(tx, session, id, &by)?;
            }
            Ok(())
        })
        .await?;
    let mut pending = lock(&state.pending_calibration);
    if *pending == Some(id) {
        *pending = None;
    }
    Ok(Json(accepted))
}

/// `POST /api/calibration/accept` (engineer): `{"calibration_id": id}` of the pending result.
pub async fn accept(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<CalibrationDecision>,
) -> ApiResult<Json<CommandAccepted>> {
    decide(state, auth, body, Decision::Accepted).await
}

/// `POST /api/calibration/reject` (engineer): `{"calibration_id": id}` of the pending result.
pub async fn reject(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<CalibrationDecision>,
) -> ApiResult<Json<CommandAccepted>> {
    decide(state, auth, body, Decision::Rejected).await
}
