//! The sampler: one task that reads the cell's snapshot at `telemetry.sample_rate_hz`, builds
//! the frame once (JSON text shared by every client), and watches for events the server must
//! record: a finished calibration fit (stored with its raw samples), protective stops (audited
//! with their cause, added to the open assembly record), peaks and the unload curve of the open
//! assembly session, and the lease's heartbeat timeout (the lease ends, the enabling is
//! released, the arm stands still; a sequence in progress is latched in a protective stop, so
//! nothing resumes until the operator re-acquires, resets and re-arms). A store that stopped
//! taking writes latches a protective stop of any sequence in progress (fail closed).

use super::blackbox::BlackBox;
use super::frame::{
    ServerView, fit_summary, sim_flags, stop_cause, telemetry_frame, wire_stage, wire_wrench,
};
use crate::state::{AppState, lock};
use crate::store::audit::{self, AuditEvent};
use crate::store::records;
use axum::extract::ws::Utf8Bytes;
use featherlift_cell::control::{CellCommand, CellMode, CellSnapshot, RecordSample};
use featherlift_protocol::assembly::UnloadPoint;
use featherlift_protocol::calibration::{CalibrationResult, Decision, Verdict};
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::telemetry::TelemetryFrame;
use std::time::Duration;
use tokio::sync::watch;

/// The frame of the current snapshot.
pub fn current_frame(state: &AppState, frame: u64) -> TelemetryFrame {
    let view = ServerView {
        frame,
        simulated: state.cell.sim.is_some(),
        lease_holder: state.lease.current().map(|l| l.username),
        settings_checksum: crate::api::library::wire_settings(&lock(&state.thresholds)).checksum(),
        open_assembly_id: lock(&state.assembly).as_ref().map(|a| a.id),
        pending_calibration_id: *lock(&state.pending_calibration),
        sim: state.cell.sim.as_ref().map(|sim| sim_flags(&sim.truth())),
        stop_requested_by: lock(&state.stop_requested_by).clone(),
    };
    telemetry_frame(&state.cell.handle.snapshot(), &view)
}

/// Runs until `frames` has no receivers left or `stop` fires.
pub async fn run(
    state: AppState,
    frames: watch::Sender<Utf8Bytes>,
    mut stop: watch::Receiver<bool>,
) {
    let period = Duration::from_secs_f64(1.0 / state.config.telemetry.sample_rate_hz);
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut counter = 0u64;
    let mut last_stops = state.cell.handle.snapshot().counters.protective_stops;
    let mut last_unload_s = f64::NEG_INFINITY;
    let mut drained: Vec<RecordSample> = Vec::with_capacity(4096);
    let mut black_box = BlackBox::default();
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = stop.changed() => {
                // The last pass: a stop latched since the last tick (shutdown's) is audited.
                let snapshot = state.cell.handle.snapshot();
                if snapshot.counters.protective_stops > last_stops {
                    drained.clear();
                    state.cell.handle.drain_recording(&mut drained, 4096);
                    black_box.extend(&drained);
                    record_stop(&state, &snapshot, &black_box).await;
                }
                return;
            }
        }
        counter += 1;
        let frame = current_frame(&state, counter);
        let snapshot = state.cell.handle.snapshot();
        if let Ok(text) = serde_json::to_string(&frame) {
            frames.send_replace(Utf8Bytes::from(text));
        }
        drained.clear();
        state.cell.handle.drain_recording(&mut drained, 4096);
        black_box.extend(&drained);
        track_assembly(&state, &snapshot, &drained, &mut last_unload_s);
        if snapshot.counters.protective_stops > last_stops {
            last_stops = snapshot.counters.protective_stops;
            record_stop(&state, &snapshot, &black_box).await;
        }
        if snapshot.pending_calibration.is_some() && lock(&state.pending_calibration).is_none() {
            store_calibration(&state, &snapshot).await;
        }
        if !state.store.is_healthy() && in_sequence(&snapshot.mode) {
            tracing::error!("the store failed while the cell is in a sequence: protective stop");
            let _ = state
                .protective_stop_by("server (store failed)".into())
                .await;
        }
        if let Some(lease) = state.lease.expire(|id| state.sessions.is_alive(id)) {
            let _ = state
                .cell_command(CellCommand::ReleaseEnable {
                    holder_id: lease.session_id,
                })
                .await;
            let stopped = in_sequence(&snapshot.mode)
                && state
                    .protective_stop_by(format!("server ({}'s lease expired)", lease.username))
                    .await
                    .is_ok();
            let event = AuditEvent {
                username: lease.username.clone(),
                role: "operator".into(),
                ..AuditEvent::system(
                    "lease",
                    "lease_expired",
                    serde_json::json!({ "protective_stop": stopped }).to_string(),
                )
            };
            if state
                .store
                .write(move |tx| audit::append(tx, &event))
                .await
                .is_err()
            {
                tracing::error!("could not audit the lease expiry");
            }
            tracing::warn!(holder = %lease.username, "lease lost: no heartbeat; enabling released");
        }
    }
}

/// True while the cell runs a sequence that moves (or may move) the arm.
pub fn in_sequence(mode: &CellMode) -> bool {
    matches!(
        mode,
        CellMode::Calibrating { .. }
            | CellMode::Verifying
            | CellMode::HandGuiding { .. }
            | CellMode::Unloading { .. }
    )
}

/// The open session's peaks (over every cycle the cell recorded since the last tick, and the
/// snapshot's, so a full recording ring loses none) and its unload curve.
fn track_assembly(
    state: &AppState,
    s: &CellSnapshot,
    cycles: &[RecordSample],
    last_unload_s: &mut f64,
) {
    let mut open = lock(&state.assembly);
    let Some(open) = open.as_mut() else { return };
    (open.peak_force_n, open.peak_torque_nm) = raise_peaks(
        (open.peak_force_n, open.peak_torque_nm),
        cycles,
        s.external_wrench_in_tool,
    );
    match s.unload {
        Some(u) if u.elapsed_s >= *last_unload_s + 0.5 || u.elapsed_s < *last_unload_s => {
            *last_unload_s = u.elapsed_s;
            if open.unload_curve.len() < 4000 {
                open.unload_curve.push(UnloadPoint {
                    t_s: u.elapsed_s,
                    target_n: u.target_support_n,
                    measured_n: u.measured_support_n,
                });
            }
        }
        None => *last_unload_s = f64::NEG_INFINITY,
        _ => {}
    }
}

/// `peaks` (force N, torque N·m) raised by the external wrench (tool frame) of every recorded
/// cycle and of the snapshot; non-finite wrenches are skipped.
fn raise_peaks(
    peaks: (f64, f64),
    cycles: &[RecordSample],
    snapshot: Option<featherlift_core::Wrench>,
) -> (f64, f64) {
    cycles
        .iter()
        .filter_map(|r| r.external_wrench_in_tool)
        .chain(snapshot)
        .filter(|w| w.is_finite())
        .fold(peaks, |(f, m), w| {
            (f.max(w.force.norm()), m.max(w.torque.norm()))
        })
}

/// Audits the latched stop; with an assembly open, records it and the cycles before it
/// ([`BlackBox`]) as its events.
async fn record_stop(state: &AppState, s: &CellSnapshot, black_box: &BlackBox) {
    let cause = match &s.mode {
        featherlift_cell::control::CellMode::ProtectiveStop { cause } => Some(stop_cause(cause)),
        _ => s.last_stop.as_ref().map(stop_cause),
    };
    let Some(cause) = cause else { return };
    let detail = serde_json::to_string(&cause).unwrap_or_default();
    let event = AuditEvent::system("stop", "protective_stop_latched", detail);
    let open = lock(&state.assembly).as_ref().map(|a| a.id);
    let text = format!("{}: {}", cause.code, cause.message);
    let cycles = black_box
        .stop_cycles()
        .and_then(|c| serde_json::to_string(&c).ok());
    let written = state
        .store
        .write(move |tx| {
            if let Some(id) = open {
                records::insert_assembly_event(tx, id, "stop", &text)?;
                if let Some(cycles) = &cycles {
                    records::insert_assembly_event(tx, id, "stop_cycles", cycles)?;
                }
            }
            audit::append(tx, &event)
        })
        .await;
    if written.is_err() {
        tracing::error!("could not record a protective stop");
    }
}

async fn store_calibration(state: &AppState, s: &CellSnapshot) {
    let Some(summary) = s.pending_calibration else {
        return;
    };
    let record = state.cell.handle.last_calibration();
    // The core's full fit of this stage (the record of the fit the summary came from).
    let core_fit = record
        .as_ref()
        .filter(|r| r.stage == summary.stage)
        .and_then(|r| r.result.as_ref())
        .and_then(|r| r.as_ref().ok());
    let residuals_n: Vec<f64> = core_fit
        .map(|r| r.quality.residuals.iter().map(|p| p.force_n).collect())
        .unwrap_or_default();
    let condition_number = core_fit
        .map(|r| r.quality.condition_number)
        .filter(|c| c.is_finite());
    let fit = fit_summary(&summary);
    let result = CalibrationResult {
        id: 0,
        stage: wire_stage(summary.stage),
        r: fit.r,
        sigma_n: fit.sigma_n,
        sigma_nm: fit.sigma_nm,
        mass_kg: fit.mass_kg,
        com_in_tool_mm: fit.com_in_tool_mm,
        offset_in_sensor: wire_wrench(&summary.offset_in_sensor),
        pose_count: fit.pose_count,
        residuals_n,
        condition_number,
        verdict: if summary.valid {
            Verdict::Valid
        } else {
            Verdict::Invalid
        },
        decision: Decision::Pending,
        decided_by: None,
        at_unix_ms: crate::store::now_unix_ms(),
        mounted: MountedLoads {
            fixture: s.mounted_loads.fixture,
            payload: s.mounted_loads.payload,
        },
    };
    let samples = serde_json::json!({
        "samples": record.as_ref().map(|r| serde_json::to_value(&r.samples).unwrap_or_default()),
        "fit": record.as_ref().and_then(|r| r.result.as_ref()).and_then(|r| r.as_ref().ok()).map(|r| serde_json::to_value(r).unwrap_or_default()),
    })
    .to_string();
    let detail = serde_json::to_string(&result).unwrap_or_default();
    let event = AuditEvent::system("calibration", "calibration_result", detail);
    let stored = state
        .store
        .write(move |tx| {
            let id = records::insert_calibration(tx, &result, &samples)?;
            audit::append(tx, &event)?;
            Ok(id)
        })
        .await;
    match stored {
        Ok(id) => *lock(&state.pending_calibration) = Some(id),
        Err(e) => tracing::error!(error = %e, "could not store the calibration result"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use featherlift_core::{Twist, Wrench};
    use nalgebra::Vector3;

    fn wrench(force_n: f64, torque_nm: f64) -> Wrench {
        Wrench {
            force: Vector3::new(force_n, 0.0, 0.0),
            torque: Vector3::new(0.0, 0.0, torque_nm),
        }
    }

    fn cycle(force_n: f64, torque_nm: f64) -> RecordSample {
        RecordSample {
            robot_sequence: 0,
            timestamp_ns: 0,
            joints_rad: [0.0; 6],
            raw_wrench_in_sensor: None,
            external_wrench_in_tool: Some(wrench(force_n, torque_nm)),
            commanded_twist_in_base: Twist::ZERO,
            unload_support_n: None,
            sample_age_ns: None,
            counters: Default::default(),
        }
    }

    #[test]
    fn a_one_cycle_spike_between_snapshots_is_the_peak_and_nan_is_skipped() {
        let snapshot = Some(wrench(12.0, 2.0));
        let cycles = [
            cycle(11.0, 2.5),
            cycle(21.5, 4.7),
            cycle(f64::NAN, 99.0),
            cycle(13.0, 2.1),
        ];
        let peaks = raise_peaks((0.0, 0.0), &cycles, snapshot);
        assert_eq!(
            peaks,
            (21.5, 4.7),
            "the spike the 60 Hz snapshot never showed"
        );
        // Peaks only rise, and a tick without records still counts the snapshot.
        assert_eq!(raise_peaks((30.0, 1.0), &[], snapshot), (30.0, 2.0));
        assert_eq!(raise_peaks((3.0, 1.0), &[], None), (3.0, 1.0));
    }
}
