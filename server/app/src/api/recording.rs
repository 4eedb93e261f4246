//! `GET /api/assembly/{id}/recording.mcap` and `/recording.csv`: a session's recording, for the
//! operator who opened it, supervisors and engineers.
//!
//! ```text
//!  record (owner check) ─▶ Recorder::flush ─▶ run files, newest first ─▶ the one holding the
//!  session's open mark ─▶ export::write_mcap (the run up to the session's end) | write_csv
//! ```
//! Built on a blocking thread into an unlinked file (the run file is read as a stream, twice),
//! then streamed out.

use super::error::{ApiError, ApiResult};
use super::extract::{ApiPath, Auth};
use crate::recording::export::{self, Window};
use crate::state::AppState;
use crate::store::records;
use axum::body::Body;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use std::path::{Path, PathBuf};
use tokio_util::io::ReaderStream;

/// The two forms.
#[derive(Debug, Clone, Copy)]
enum Form {
    Mcap,
    Csv,
}

/// `GET /api/assembly/{id}/recording.mcap`.
pub async fn mcap(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    download(state, auth, id, Form::Mcap).await
}

/// `GET /api/assembly/{id}/recording.csv`.
pub async fn csv(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    download(state, auth, id, Form::Csv).await
}

async fn download(state: AppState, auth: Auth, id: i64, form: Form) -> ApiResult<Response> {
    auth.require(
        &[Role::Operator, Role::Supervisor, Role::Engineer],
        "download recordings",
    )?;
    let record = state
        .store
        .read(move |c| records::get_assembly(c, id))
        .await?
        .ok_or_else(|| ApiError::not_found(format!("assembly record {id}")))?;
    if auth.session.role == Role::Operator && record.operator != auth.session.username {
        return Err(ApiError::forbidden(
            "operator",
            &format!("download {}'s recording", record.operator),
            "the operator who opened the session, supervisor, engineer",
        ));
    }
    let built = tokio::task::spawn_blocking(move || build(&state, id, form))
        .await
        .map_err(|e| unavailable(format!("the export stopped: {e}")))??;
    let (content_type, extension) = match form {
        Form::Mcap => ("application/octet-stream", "mcap"),
        Form::Csv => ("text/csv; charset=utf-8", "csv"),
    };
    let disposition = format!("attachment; filename=\"assembly-{id}.{extension}\"");
    let length = built.metadata().map(|m| m.len()).unwrap_or_default();
    let body = Body::from_stream(ReaderStream::new(tokio::fs::File::from_std(built)));
    Ok((
        StatusCode::OK,
        [
            (header::CONTENT_TYPE, content_type.to_owned()),
            (header::CONTENT_DISPOSITION, disposition),
            (header::CONTENT_LENGTH, length.to_string()),
        ],
        body,
    )
        .into_response())
}

fn unavailable(message: String) -> ApiError {
    ApiError::new(
        StatusCode::SERVICE_UNAVAILABLE,
        ErrorCode::RecordingUnavailable,
        message,
    )
}

fn build(state: &AppState, id: i64, form: Form) -> ApiResult<std::fs::File> {
    let Some(recorder) = &state.recorder else {
        return Err(unavailable(format!(
            "assembly session {id} has no recording: recording is off ([store] recording = false)"
        )));
    };
    recorder.flush();
    let dir = state.config.store.recordings_dir();
    let (run, window) = find_session(&dir, id)?;
    let failed = |e: &dyn std::fmt::Display| unavailable(format!("assembly session {id}: {e}"));
    let input = || {
        std::fs::File::open(&run)
            .map(std::io::BufReader::new)
            .map_err(|e| failed(&e))
    };
    // Written to a file beside the runs, handed out open and unlinked at once: nothing is left
    // behind, whatever happens to the download.
    let path = dir.join(format!(
        ".export-{id}-{}-{}",
        std::process::id(),
        crate::store::now_unix_ms()
    ));
    let out = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&path)
        .map_err(|e| failed(&e))?;
    let _ = std::fs::remove_file(&path);
    let mut out = match form {
        Form::Mcap => export::write_mcap(input()?, window, std::io::BufWriter::new(out))
            .map_err(|e| failed(&e))?
            .into_inner()
            .map_err(|e| failed(&e.error().to_string()))?,
        Form::Csv => {
            let mut writer = std::io::BufWriter::new(out);
            export::write_csv(input()?, window, &mut writer).map_err(|e| failed(&e))?;
            writer
                .into_inner()
                .map_err(|e| failed(&e.error().to_string()))?
        }
    };
    std::io::Seek::rewind(&mut out).map_err(|e| failed(&e))?;
    Ok(out)
}

/// The run file holding session `id` (newest runs first) and the session's window in it.
fn find_session(dir: &Path, id: i64) -> ApiResult<(PathBuf, Window)> {
    for path in run_files(dir) {
        let Ok(file) = std::fs::File::open(&path) else {
            continue;
        };
        let window = export::window(std::io::BufReader::new(file), id)
            .map_err(|e| unavailable(format!("recording {} is unreadable: {e}", path.display())))?;
        if let Some(window) = window {
            return Ok((path, window));
        }
    }
    Err(unavailable(format!(
        "assembly session {id} is in no recording in {}",
        dir.display()
    )))
}
/// The run files in `dir`, newest first.
fn run_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("run-") && n.ends_with(".mcap"))
        })
        .collect();
    files.sort();
    files.reverse();
    files
}
