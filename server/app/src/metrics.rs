//! Counters the server keeps itself, and the Prometheus text rendering of `/metrics`
//! (cell cycle-time histogram, late cycles, drops, stops, clients).

use featherlift_cell::control::{CYCLE_HISTOGRAM_BUCKETS, CellSnapshot, CycleTiming};
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

/// Server-side counters.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Telemetry clients connected now.
    pub clients: AtomicU64,
    /// Telemetry frames sent.
    pub frames_sent: AtomicU64,
    /// Telemetry clients dropped (send timeout, protocol violation, session end).
    pub clients_dropped: AtomicU64,
    /// Commands accepted by the cell.
    pub commands_ok: AtomicU64,
    /// Commands refused by the cell.
    pub commands_refused: AtomicU64,
    /// Logins refused.
    pub logins_failed: AtomicU64,
}

impl Metrics {
    /// Counts a command.
    pub fn command(&self, ok: bool) {
        let c = if ok {
            &self.commands_ok
        } else {
            &self.commands_refused
        };
        c.fetch_add(1, Ordering::Relaxed);
    }
}

fn counter(out: &mut String, name: &str, help: &str, value: u64) {
    let _ = writeln!(
        out,
        "# HELP {name} {help}\n# TYPE {name} counter\n{name} {value}"
    );
}

fn gauge(out: &mut String, name: &str, help: &str, value: f64) {
    let _ = writeln!(
        out,
        "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}"
    );
}

/// Renders every metric.
pub fn render(
    m: &Metrics,
    s: &CellSnapshot,
    cell_fifo_priority: Option<u8>,
    store: (u64, u64),
    store_healthy: bool,
) -> String {
    let mut out = String::with_capacity(4096);
    let bounds = CycleTiming::bucket_upper_us();
    let name = "featherlift_cycle_seconds";
    let _ = writeln!(
        out,
        "# HELP {name} Cell cycle compute time, from robot state to command.\n# TYPE {name} histogram"
    );
    let mut cumulative = 0u64;
    for (count, bound) in s
        .timing
        .histogram
        .iter()
        .zip(bounds.iter())
        .take(CYCLE_HISTOGRAM_BUCKETS)
    {
        cumulative += count;
        let le = if bound.is_finite() {
            format!("{}", bound / 1e6)
        } else {
            "+Inf".to_owned()
        };
        let _ = writeln!(out, "{name}_bucket{{le=\"{le}\"}} {cumulative}");
    }
    let _ = writeln!(out, "{name}_count {cumulative}");
    gauge(
        &mut out,
        "featherlift_cycle_max_seconds",
        "Largest cycle compute time since start.",
        s.timing.max_us / 1e6,
    );
    let c = &s.counters;
    counter(
        &mut out,
        "featherlift_cycles_total",
        "Robot cycles answered.",
        c.cycles,
    );
    counter(
        &mut out,
        "featherlift_late_cycles_total",
        "Cycles whose compute exceeded a quarter of the robot cycle.",
        c.late_cycles,
    );
    counter(
        &mut out,
        "featherlift_robot_gaps_total",
        "Robot state gaps.",
        c.robot_gaps,
    );
    counter(
        &mut out,
        "featherlift_robot_late_holds_total",
        "Robot states later than the hold gap: the cell began (or went on with) a controlled stop.",
        c.robot_late_holds,
    );
    counter(
        &mut out,
        "featherlift_sensor_stale_cycles_total",
        "Cycles with a stale sensor sample.",
        c.sensor_stale,
    );
    counter(
        &mut out,
        "featherlift_sensor_samples_total",
        "Force/torque samples received.",
        c.sensor_samples,
    );
    counter(
        &mut out,
        "featherlift_sensor_lost_total",
        "Force/torque samples lost (sequence gaps).",
        c.sensor_lost,
    );
    counter(
        &mut out,
        "featherlift_sensor_out_of_order_total",
        "Duplicate or out-of-order samples dropped.",
        c.sensor_out_of_order,
    );
    counter(
        &mut out,
        "featherlift_recording_drops_total",
        "Recording samples dropped (ring full).",
        c.recording_drops,
    );
    counter(
        &mut out,
        "featherlift_protective_stops_total",
        "Protective stops latched.",
        c.protective_stops,
    );
    counter(
        &mut out,
        "featherlift_cell_commands_total",
        "Commands received by the cell thread.",
        c.commands,
    );
    counter(
        &mut out,
        "featherlift_cell_refusals_total",
        "Commands refused by the cell thread.",
        c.refusals,
    );
    gauge(
        &mut out,
        "featherlift_cell_fifo_priority",
        "SCHED_FIFO priority of the cell thread; 0 on normal scheduling.",
        f64::from(cell_fifo_priority.unwrap_or(0)),
    );
    let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
    gauge(
        &mut out,
        "featherlift_telemetry_clients",
        "Telemetry WebSocket clients connected.",
        load(&m.clients) as f64,
    );
    counter(
        &mut out,
        "featherlift_telemetry_frames_sent_total",
        "Telemetry frames sent.",
        load(&m.frames_sent),
    );
    counter(
        &mut out,
        "featherlift_telemetry_clients_dropped_total",
        "Telemetry clients disconnected by the server.",
        load(&m.clients_dropped),
    );
    counter(
        &mut out,
        "featherlift_logins_failed_total",
        "Refused logins.",
        load(&m.logins_failed),
    );
    counter(
        &mut out,
        "featherlift_store_writes_total",
        "Committed store writes.",
        store.0,
    );
    counter(
        &mut out,
        "featherlift_store_refused_total",
        "Store writes refused (queue full or writer gone).",
        store.1,
    );
    gauge(
        &mut out,
        "featherlift_store_healthy",
        "1 while the store is healthy.",
        if store_healthy { 1.0 } else { 0.0 },
    );
    out
}
