//! Assembly sessions and their traceability records. One session is open at a time; only the
//! operator who opened it may add steps or finish it. Every write is acknowledged only once it
//! is durable.

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath, Auth};
use super::session::actor;
use crate::recording::channels::SessionMark;
use crate::state::{AppState, OpenAssembly, lock};
use crate::store::{audit, records};
use axum::Json;
use axum::extract::State;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::assembly::{
    AssemblyAck, AssemblyFinish, AssemblyList, AssemblyRecord, AssemblyStart, AssemblyStep,
};
use featherlift_protocol::auth::Role;

fn text_ok(field: &str, text: &str, max: usize) -> ApiResult<()> {
    let n = text.trim().chars().count();
    if n == 0 || n > max || text.chars().any(char::is_control) {
        return Err(ApiError::invalid(format!(
            "{field} must have 1..={max} printable characters"
        )));
    }
    Ok(())
}

/// `POST /api/assembly/start` (operator).
pub async fn start(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<AssemblyStart>,
) -> ApiResult<Json<AssemblyAck>> {
    auth.require(&[Role::Operator], "open assembly sessions")?;
    text_ok("structure_serial", &body.structure_serial, 80)?;
    text_ok("part_number", &body.part_number, 80)?;
    text_ok("part_serial", &body.part_serial, 80)?;
    if let Some(open) = lock(&state.assembly).as_ref() {
        return Err(ApiError::conflict(
            ErrorCode::Conflict,
            format!("assembly session {} is open; finish it first", open.id),
        ));
    }
    let settings = super::library::wire_settings(&lock(&state.thresholds));
    let operator = auth.session.username.clone();
    let mut record = AssemblyRecord {
        id: 0,
        operator: operator.clone(),
        structure_serial: body.structure_serial.clone(),
        part_number: body.part_number.clone(),
        part_serial: body.part_serial.clone(),
        started_at_unix_ms: crate::store::now_unix_ms(),
        finished_at_unix_ms: None,
        result: None,
        remarks: String::new(),
        calibration_id: None,
        settings_checksum: settings.checksum(),
        settings,
        peak_force_n: 0.0,
        peak_torque_nm: 0.0,
        unload_curve: Vec::new(),
        events: Vec::new(),
        software_version: env!("CARGO_PKG_VERSION").into(),
        audit_head: None,
    };
    let event = AppState::event(
        &actor(&auth),
        "assembly",
        "assembly_start",
        "ok".into(),
        serde_json::to_string(&body).unwrap_or_default(),
    );
    let (id, seq) = state
        .store
        .write(move |tx| {
            record.calibration_id = records::latest_accepted_calibration(tx)?;
            let id = records::insert_assembly(tx, &record)?;
            records::insert_assembly_event(tx, id, "start", "session opened")?;
            Ok((id, audit::append(tx, &event)?))
        })
        .await?;
    if let Some(recorder) = &state.recorder {
        recorder.mark(SessionMark::AssemblyOpen { assembly_id: id });
    }
    let stops = state.cell.handle.snapshot().counters.protective_stops;
    *lock(&state.assembly) = Some(OpenAssembly {
        id,
        operator,
        peak_force_n: 0.0,
        peak_torque_nm: 0.0,
        unload_curve: Vec::new(),
        stops_at_start: stops,
    });
    Ok(Json(AssemblyAck { id, audit_seq: seq }))
}

fn owned(state: &AppState, auth: &Auth, id: i64) -> ApiResult<OpenAssembly> {
    auth.require(&[Role::Operator], "record assembly steps")?;
    let open = lock(&state.assembly).clone();
    match open {
        Some(open) if open.id == id && open.operator == auth.session.username => Ok(open),
        Some(open) if open.id == id => Err(ApiError::forbidden(
            "operator",
            &format!("write to {}'s session", open.operator),
            "the operator who opened it",
        )),
        _ => Err(ApiError::conflict(
            ErrorCode::Conflict,
            format!("assembly session {id} is not open"),
        )),
    }
}

/// `POST /api/assembly/{id}/steps` (the operator of the open session).
pub async fn step(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(id): ApiPath<i64>,
    ApiJson(body): ApiJson<AssemblyStep>,
) -> ApiResult<Json<AssemblyAck>> {
    owned(&state, &auth, id)?;
    text_ok("text", &body.text, 500)?;
    let event = AppState::event(
        &actor(&auth),
        "assembly",
        "assembly_step",
        "ok".into(),
        serde_json::json!({ "id": id, "text": body.text }).to_string(),
    );
    let seq = state
        .store
        .write(move |tx| {
            records::insert_assembly_event(tx, id, "step", &body.text)?;
            audit::append(tx, &event)
        })
        .await?;
    Ok(Json(AssemblyAck { id, audit_seq: seq }))
}

/// `POST /api/assembly/{id}/finish` (the operator of the open session).
pub async fn finish(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(id): ApiPath<i64>,
    ApiJson(body): ApiJson<AssemblyFinish>,
) -> ApiResult<Json<AssemblyAck>> {
    let open = owned(&state, &auth, id)?;
    if body.remarks.chars().count() > 500 {
        return Err(ApiError::invalid(
            "remarks must have at most 500 characters",
        ));
    }
    let event = AppState::event(
        &actor(&auth),
        "assembly",
        "assembly_finish",
        "ok".into(),
        serde_json::to_string(&body).unwrap_or_default(),
    );
    let seq = state
        .store
        .write(move |tx| {
            records::insert_assembly_event(
                tx,
                id,
                "finish",
                &format!("{:?}", body.result).to_lowercase(),
            )?;
            let head = audit::append_head(tx, &event)?;
            let end = records::AssemblyEnd {
                result: body.result,
                remarks: &body.remarks,
                peaks: (open.peak_force_n, open.peak_torque_nm),
                unload_curve: &open.unload_curve,
                audit_head: &head,
            };
            records::finish_assembly(tx, id, &end)?;
            Ok(head.seq)
        })
        .await?;
    *lock(&state.assembly) = None;
    if let Some(recorder) = &state.recorder {
        recorder.mark(SessionMark::AssemblyFinished { assembly_id: id });
    }
    Ok(Json(AssemblyAck { id, audit_seq: seq }))
}

/// `GET /api/assembly`.
pub async fn list(State(state): State<AppState>, _auth: Auth) -> ApiResult<Json<AssemblyList>> {
    Ok(Json(AssemblyList {
        records: state
            .store
            .read(|c| records::list_assemblies(c, 200))
            .await?,
    }))
}

/// `GET /api/assembly/{id}`.
pub async fn get(
    State(state): State<AppState>,
    _auth: Auth,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<AssemblyRecord>> {
    state
        .store
        .read(move |c| records::get_assembly(c, id))
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::not_found(format!("assembly record {id}")))
}
