//! The server's own counters (telemetry, logins, commands, store), read at scrape time.

use super::encode::{counter, gauge};
use crate::state::AppState;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::DescriptorEncoder;
use std::sync::atomic::Ordering;

/// The server's counters as read at scrape time.
#[derive(Debug)]
pub struct ServerCollector {
    clients: u64,
    frames_sent: u64,
    clients_dropped: u64,
    logins_failed: u64,
    commands_ok: u64,
    commands_refused: u64,
    store_writes: u64,
    store_refused: u64,
    store_healthy: bool,
    /// Recording: messages written, and 1 while it writes (0 when off or failed).
    recording: (u64, bool),
}

impl ServerCollector {
    /// Reads the counters now.
    pub fn read(state: &AppState) -> Self {
        let m = &state.metrics;
        let load = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
        let (store_writes, store_refused) = state.store.counts();
        Self {
            clients: load(&m.clients),
            frames_sent: load(&m.frames_sent),
            clients_dropped: load(&m.clients_dropped),
            logins_failed: load(&m.logins_failed),
            commands_ok: load(&m.commands_ok),
            commands_refused: load(&m.commands_refused),
            store_writes,
            store_refused,
            store_healthy: state.store.is_healthy(),
            recording: state.recorder.as_ref().map_or((0, false), |r| {
                (
                    r.stats.messages.load(Ordering::Relaxed),
                    !r.stats.failed.load(Ordering::Relaxed),
                )
            }),
        }
    }
}

impl Collector for ServerCollector {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        gauge(
            &mut enc,
            "featherlift_telemetry_clients",
            "Telemetry WebSocket clients connected",
            i64::try_from(self.clients).unwrap_or(i64::MAX),
        )?;
        for (name, help, value) in [
            (
                "featherlift_telemetry_frames_sent",
                "Telemetry frames sent",
                self.frames_sent,
            ),
            (
                "featherlift_telemetry_clients_dropped",
                "Telemetry clients disconnected by the server",
                self.clients_dropped,
            ),
            (
                "featherlift_logins_failed",
                "Refused logins",
                self.logins_failed,
            ),
            (
                "featherlift_commands_accepted",
                "Commands the cell accepted, through the API",
                self.commands_ok,
            ),
            (
                "featherlift_commands_refused",
                "Commands the cell refused, through the API",
                self.commands_refused,
            ),
            (
                "featherlift_store_writes",
                "Committed store writes",
                self.store_writes,
            ),
            (
                "featherlift_store_refused",
                "Store writes refused (queue full or writer gone)",
                self.store_refused,
            ),
            (
                "featherlift_recording_messages",
                "Messages written to this run's recording",
                self.recording.0,
            ),
        ] {
            counter(&mut enc, name, help, value)?;
        }
        gauge(
            &mut enc,
            "featherlift_store_healthy",
            "1 while the store is healthy",
            i64::from(self.store_healthy),
        )?;
        gauge(
            &mut enc,
            "featherlift_recording_active",
            "1 while the run is being recorded (0: recording off, or a write failed)",
            i64::from(self.recording.1),
        )
    }
}
