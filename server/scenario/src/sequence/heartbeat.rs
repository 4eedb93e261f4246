//! The enabling hold-to-run of a scenario run, on a thread of its own: the technician presses
//! the enabling button once and holds it for the whole run.
//!
//! Data flow: [`Heartbeat::start`] ─▶ thread with a current-thread runtime ─▶
//! `POST /api/lease/heartbeat` every [`HEARTBEAT`] (`press: true` first, then held) ─▶
//! [`Heartbeat::stop`] joins it and tells how often the enabling was found lapsed.

use crate::ScenarioError;
use crate::client::Api;
use serde_json::json;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The heartbeat period of the enabling (the cell drops it after 200 ms without one).
const HEARTBEAT: Duration = Duration::from_millis(50);

/// The enabling hold-to-run on a thread of its own (so the steering, the recorder and the
/// server's work on the test's runtime never delay it): the button pressed once
/// (`press: true`), then held, a heartbeat every [`HEARTBEAT`] until stopped. When the cell finds
/// the enabling lapsed (a heartbeat came too late, e.g. on a stalled machine), the arm has
/// stopped; the technician releases the button and presses it again, as on the pendant. A
/// server that predates the `press` field (it refuses the field) is held with plain heartbeats.
pub(super) struct Heartbeat {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<u32>,
}

impl Heartbeat {
    pub(super) fn start(op: &Api) -> Result<Heartbeat, ScenarioError> {
        let api = op.on_own_connection()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| ScenarioError::Transport(format!("heartbeat runtime: {e}")))?;
        let thread = std::thread::Builder::new()
            .name("enabling-heartbeat".into())
            .spawn(move || runtime.block_on(hold_enabling(api, flag)))
            .map_err(|e| ScenarioError::Transport(format!("heartbeat thread: {e}")))?;
        Ok(Heartbeat { stop, thread })
    }

    /// Stops the heartbeat; how many times the enabling was found lapsed.
    pub(super) fn stop(self) -> u32 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or(0)
    }
}

async fn hold_enabling(op: Api, stop: Arc<AtomicBool>) -> u32 {
    let (mut press, mut with_press_field, mut lapses) = (true, true, 0);
    while !stop.load(Ordering::Relaxed) {
        let body = if with_press_field {
            json!({ "enabling": true, "press": press })
        } else {
            json!({ "enabling": true })
        };
        match op.post("/api/lease/heartbeat", Some(body)).await {
            Ok(_) => press = false,
            Err(ScenarioError::Api {
                status: 400 | 422,
                message,
                ..
            }) if with_press_field && message.contains("press") && !message.contains("needs") => {
                with_press_field = false;
            }
            Err(ScenarioError::Api { code, .. }) if code == "enabling_lapsed" => {
                lapses += 1;
                tracing::warn!("the enabling lapsed: released and pressed again");
                eprintln!("[enabling] lapsed (a late heartbeat): pressed again");
                press = true;
            }
            Err(e) => tracing::warn!(error = %e, "enabling heartbeat refused"),
        }
        tokio::time::sleep(HEARTBEAT).await;
    }
    lapses
}
