//! Starting the cell thread: one dedicated OS thread per cell (no async runtime), with
//! SCHED_FIFO and locked memory when the system allows it, and a warning when it does not.
//!
//! `spawn` builds the channels and the [`CellLoop`](super::cell_loop::CellLoop), moves the loop
//! onto its thread and returns the [`CellHandle`]. The thread then runs `cycle()` until the
//! handle asks it to shut down.

use super::api::{CellHandle, SpawnError};
use super::cell_loop::{CellLoop, CycleOutcome};
use super::config::CellConfig;
use crate::driver::{RobotLink, WrenchSensor};
use std::sync::Arc;
use std::time::Duration;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

/// What the real-time set-up achieved (logged once at start, never in a cycle).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeSetup {
    /// SCHED_FIFO at this priority is active.
    pub fifo_priority: Option<u8>,
    /// mlockall(CURRENT | FUTURE) succeeded.
    pub memory_locked: bool,
    /// Why a requested step failed, for the log.
    pub warnings: Vec<String>,
}

/// Tries SCHED_FIFO for the calling thread and mlockall for the process, as configured.
pub fn configure_realtime(priority: Option<u8>, lock_memory: bool) -> RealtimeSetup {
    let mut setup = RealtimeSetup {
        fifo_priority: None,
        memory_locked: false,
        warnings: Vec::new(),
    };
    if let Some(priority) = priority {
        match fifo(priority) {
            Ok(()) => setup.fifo_priority = Some(priority),
            Err(reason) => setup.warnings.push(format!(
                "SCHED_FIFO priority {priority} not available ({reason}); the cell runs with normal scheduling"
            )),
        }
    }
    if lock_memory {
        let flags = rustix::mm::MlockAllFlags::CURRENT | rustix::mm::MlockAllFlags::FUTURE;
        match rustix::mm::mlockall(flags) {
            Ok(()) => setup.memory_locked = true,
            Err(e) => setup.warnings.push(format!(
                "mlockall failed ({e}); pages of the cell may be swapped out (raise RLIMIT_MEMLOCK or run with CAP_IPC_LOCK)"
            )),
        }
    }
    setup
}

fn fifo(priority: u8) -> Result<(), String> {
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| format!("{e:?}"))?;
    thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("{e:?}"))
}

/// Spawns the cell thread (see [`super::spawn_cell`]).
pub(crate) fn spawn(
    link: Box<dyn RobotLink>,
    sensor: Box<dyn WrenchSensor>,
    config: CellConfig,
) -> Result<CellHandle, SpawnError> {
    let name = config.name.clone();
    let (priority, lock_memory) = (config.realtime_priority, config.lock_memory);
    let (mut cell, handle) = CellLoop::new(link, sensor, config)?;
    let achieved = Arc::clone(&handle.realtime);
    let thread = std::thread::Builder::new().name(name.clone()).spawn(move || {
        let setup = configure_realtime(priority, lock_memory);
        for warning in &setup.warnings {
            tracing::warn!(cell = %name, "{warning}");
        }
        tracing::info!(cell = %name, fifo = ?setup.fifo_priority, locked = setup.memory_locked, "cell thread started");
        let _ = achieved.set(setup);
        loop {
            match cell.cycle() {
                CycleOutcome::Answered | CycleOutcome::NoState => {}
                CycleOutcome::LinkDown => std::thread::sleep(Duration::from_millis(10)),
                CycleOutcome::ShutDown => break,
            }
        }
        tracing::info!(cell = %name, "cell thread stopped");
    })?;
    if let Ok(mut slot) = handle.thread.lock() {
        *slot = Some(thread);
    }
    Ok(handle)
}
