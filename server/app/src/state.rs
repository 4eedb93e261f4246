//! The server's shared state and the one path every cell command takes:
//! check → cell thread → durable audit row → answer.
//!
//! ```text
//!   handler ─▶ AppState::command(actor, event, CellCommand)
//!               ├─ cell (queued; the answer awaited up to CELL_ANSWER_DEADLINE, not blocking)
//!               ├─ audit row (writer thread, synchronous=FULL) — the command is acknowledged
//!               │  only after this commit; if it fails after motion started, the arm is stopped
//!               └─ CommandAccepted { mode, audit_seq } or the refusal
//! ```

use crate::api::error::{ApiError, ApiResult};
use crate::auth::{HashPool, LoginLimiter, Sessions};
use crate::cellhost::CellHost;
use crate::config::Config;
use crate::lease::LeaseManager;
use crate::metrics::Metrics;
use crate::store::Store;
use crate::store::audit::{self, AuditEvent};
use axum::extract::ws::Utf8Bytes;
use featherlift_cell::control::{CellCommand, CommandAck, Refusal, Refused};
use featherlift_core::Thresholds;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::DemoAccount;
use featherlift_protocol::motion::CommandAccepted;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// An open assembly session.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenAssembly {
    /// Record id.
    pub id: i64,
    /// The operator who opened it.
    pub operator: String,
    /// Peak external force, N.
    pub peak_force_n: f64,
    /// Peak external torque, N·m.
    pub peak_torque_nm: f64,
    /// The unload curve so far.
    pub unload_curve: Vec<featherlift_protocol::assembly::UnloadPoint>,
    /// Protective stops seen when it opened.
    pub stops_at_start: u64,
}

/// Who asked, for the audit trail.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Actor {
    /// User name.
    pub username: String,
    /// Role.
    pub role: String,
    /// Client address.
    pub source: String,
}

/// Everything the handlers share.
pub struct Shared {
    /// The configuration.
    pub config: Config,
    /// The store.
    pub store: Store,
    /// Sessions.
    pub sessions: Sessions,
    /// Login limiter.
    pub limiter: LoginLimiter,
    /// The password hashers (bounded; see [`HashPool`]).
    pub hasher: HashPool,
    /// The control lease.
    pub lease: LeaseManager,
    /// The cell.
    pub cell: CellHost,
    /// The latest telemetry frame, as JSON text.
    pub telemetry: watch::Receiver<Utf8Bytes>,
    /// Counters for /metrics.
    pub metrics: Metrics,
    /// The thresholds in force.
    pub thresholds: Mutex<Thresholds>,
    /// The settings change waiting for its confirmation.
    pub settings_proposal: Mutex<Option<featherlift_protocol::settings::SettingsProposal>>,
    /// The settings' hard bounds (`[safety] bounds`).
    pub safety_bounds: crate::safety_bounds::SafetyBounds,
    /// Demo accounts shown on the login page (simulation only).
    pub demo_accounts: Vec<DemoAccount>,
    /// The open assembly session.
    pub assembly: Mutex<Option<OpenAssembly>>,
    /// The stored id of the calibration waiting for a decision.
    pub pending_calibration: Mutex<Option<i64>>,
    /// Who asked for the last protective stop ("name (role)"), shown with a requested stop.
    pub stop_requested_by: Mutex<Option<String>>,
    /// The run's recorder (None: `[store] recording = false`).
    pub recorder: Option<crate::recording::Recorder>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("store", &self.store)
            .finish_non_exhaustive()
    }
}

/// The axum state: a cheap clone of the shared state.
#[derive(Debug, Clone)]
pub struct AppState(pub Arc<Shared>);

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

/// Locks a mutex, ignoring poisoning (the data are plain values).
pub fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn starts_motion(cmd: &CellCommand) -> bool {
    matches!(
        cmd,
        CellCommand::AcquireEnable { .. }
            | CellCommand::StartCalibration { .. }
            | CellCommand::StartVerification
            | CellCommand::StartGuiding { .. }
            | CellCommand::StartUnload { .. }
            | CellCommand::ResumeUnload
            | CellCommand::ResetStop
    )
}

/// How long the server waits for the cell thread to take a command it has queued. The cell
/// takes it at its next cycle (4 ms), but on a loaded machine that can come later than the
/// handle's own wait of a few cycles, and a queued command still takes effect when the cell gets
/// to it: answering `no_answer` early would report as refused a stop, or a threshold change,
/// that then happens anyway (a 503 from `/api/stop` or `PUT /api/settings` under load).
pub const CELL_ANSWER_DEADLINE: Duration = Duration::from_secs(2);

/// How often a queued command's answer is looked for.
const CELL_ANSWER_POLL: Duration = Duration::from_millis(1);

impl AppState {
    /// Latches a protective stop that `by` asked for (a user "name (role)", or the server and
    /// why): the telemetry's requested-stop cause names it.
    pub async fn protective_stop_by(&self, by: String) -> Result<CommandAck, Refusal> {
        *lock(&self.stop_requested_by) = Some(by);
        self.cell_command(CellCommand::ProtectiveStop).await
    }

    /// Sends `cmd` to the cell thread and waits (asynchronously, up to [`CELL_ANSWER_DEADLINE`])
    /// for its answer.
    pub async fn cell_command(&self, cmd: CellCommand) -> Result<CommandAck, Refusal> {
        let pending = self.cell.handle.submit(cmd)?;
        let started = Instant::now();
        loop {
            if let Some(answer) = pending.try_answer() {
                return answer;
            }
            if started.elapsed() >= CELL_ANSWER_DEADLINE {
                tracing::error!(
                    waited_ms = started.elapsed().as_millis() as u64,
                    "the cell thread did not take a command"
                );
                return Err(Refused::NoAnswer {
                    waited_ms: started.elapsed().as_millis() as u64,
                }
                .into());
            }
            tokio::time::sleep(CELL_ANSWER_POLL).await;
        }
    }

    /// Appends an audit row; returns its sequence once durable.
    pub async fn audit(&self, event: AuditEvent) -> ApiResult<i64> {
        Ok(self
            .store
            .write(move |tx| audit::append(tx, &event))
            .await?)
    }

    /// The audit event of `actor` doing `event`.
    pub fn event(
        actor: &Actor,
        category: &'static str,
        event: &str,
        result: String,
        detail: String,
    ) -> AuditEvent {
        AuditEvent {
            username: actor.username.clone(),
            role: actor.role.clone(),
            source: actor.source.clone(),
            category,
            event: event.to_owned(),
            result,
            detail,
        }
    }

    /// The command path: refuses new motion while the store is unhealthy, sends `cmd`,
    /// records the outcome durably, then answers. A refusal is audited and changes nothing.
    pub async fn command(
        &self,
        actor: &Actor,
        event: &str,
        cmd: CellCommand,
        detail: String,
    ) -> ApiResult<CommandAccepted> {
        let motion = starts_motion(&cmd);
        if motion && !self.store.is_healthy() {
            return Err(ApiError::new(
                axum::http::StatusCode::SERVICE_UNAVAILABLE,
                ErrorCode::StoreUnavailable,
                "the store reported a failure: no new motion until it is healthy (fail closed)",
            ));
        }
        let category = if matches!(cmd, CellCommand::ProtectiveStop) {
            "stop"
        } else {
            "command"
        };
        let outcome = self.cell_command(cmd).await;
        let result = match &outcome {
            Ok(_) => "ok".to_owned(),
            Err(r) => format!("refused:{}", r.code.as_str()),
        };
        self.metrics.command(outcome.is_ok());
        let audited = self
            .audit(Self::event(actor, category, event, result, detail))
            .await;
        match (outcome, audited) {
            (Ok(ack), Ok(seq)) => Ok(CommandAccepted {
                mode: crate::telemetry::frame::wire_mode(&ack.mode),
                audit_seq: seq,
            }),
            (Err(refusal), _) => Err(refusal.into()),
            (Ok(_), Err(e)) => {
                if motion {
                    tracing::error!(
                        event,
                        "audit failed after a motion command: protective stop"
                    );
                    let _ = self
                        .protective_stop_by(format!("server (audit failed after {event})"))
                        .await;
                }
                Err(e)
            }
        }
    }
}
