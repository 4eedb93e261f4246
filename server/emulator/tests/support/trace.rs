//! A flight recorder for the wire scenarios: while a test waits on the cell, [`Trace::observe`]
//! keeps the last seconds of the cell's view (every distinct snapshot, the per-cycle recording
//! ring) next to what the emulated controller applied and the simulation's ground truth, so that
//! an unexpected stop can be explained from numbers instead of guessed at.
//!
//! ```text
//!  poll (2 ms) ─▶ observe: snapshot (by robot sequence), drain_recording ─▶ bounded rings
//!  on a stop  ─▶ dump(window): one row per robot cycle, cell (record + nearest snapshot) joined
//!                with the emulator's applied command and sim truth of the same cycle (by time)
//! ```

use super::{Applied, WireRig};
use featherlift_cell::control::{CellSnapshot, RecordSample};
use std::collections::VecDeque;
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// The cell's recent history as the test saw it.
pub struct Trace {
    keep: Duration,
    snapshots: VecDeque<(Instant, CellSnapshot)>,
    records: VecDeque<RecordSample>,
    scratch: Vec<RecordSample>,
}

impl Trace {
    /// Keeps the last `keep` of history.
    pub fn new(keep: Duration) -> Self {
        Self {
            keep,
            snapshots: VecDeque::new(),
            records: VecDeque::new(),
            scratch: Vec::with_capacity(4096),
        }
    }

    /// Takes `snapshot` (when it is a new cycle) and everything recorded since the last call.
    pub fn observe(&mut self, rig: &WireRig, snapshot: &CellSnapshot) {
        let now = rig.now();
        if self
            .snapshots
            .back()
            .is_none_or(|(_, s)| s.robot_sequence != snapshot.robot_sequence)
        {
            self.snapshots.push_back((now, *snapshot));
        }
        self.scratch.clear();
        rig.handle.drain_recording(&mut self.scratch, usize::MAX);
        self.records.extend(self.scratch.iter().copied());
        let keep_ns = self.keep.as_nanos() as u64;
        let newest_ns = self.records.back().map_or(0, |r| r.timestamp_ns);
        while self
            .records
            .front()
            .is_some_and(|r| newest_ns.saturating_sub(r.timestamp_ns) > keep_ns)
        {
            self.records.pop_front();
        }
        while self
            .snapshots
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) > self.keep)
        {
            self.snapshots.pop_front();
        }
    }

    /// The snapshot published for `sequence`, or the latest before it.
    fn snapshot_at(&self, sequence: u64) -> Option<&CellSnapshot> {
        self.snapshots
            .iter()
            .rev()
            .map(|(_, s)| s)
            .find(|s| s.robot_sequence <= sequence)
    }

    /// One row per recorded cycle over the last `window` before the newest record: the cell's
    /// raw and external wrench, commanded twist and its change (acceleration), mode and
    /// supervisor, counters and compute time; and of the emulated cycle that produced that
    /// robot state, whether the controller applied a new command, the sensor's true motion and
    /// the simulation's contact, hand and fastening forces.
    pub fn dump(&self, rig: &WireRig, window: Duration) -> String {
        let applied = rig.applied_since(rig.started);
        let newest_ns = self.records.back().map_or(0, |r| r.timestamp_ns);
        let from_ns = newest_ns.saturating_sub(window.as_nanos() as u64);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "seq t_ms | raw_Fz_s ext_F_tool(x,y,z) | cmd_vz_mm/s cmd_az | mode en rf sf lim | rebases late_cyc us \
             | emu: applied_ms step_us new_cmd true_vz_mm/s true_az | contact_Fz hand_Fz fasten_Fz in_contact pins z_mm"
        );
        let mut prev: Option<&RecordSample> = None;
        for r in self.records.iter().filter(|r| r.timestamp_ns >= from_ns) {
            let t_ms = r.timestamp_ns as f64 * 1e-6;
            let cmd_vz = r.commanded_twist_in_base.linear.z;
            let cmd_az = prev.map_or(0.0, |p| {
                let dt = (r.timestamp_ns - p.timestamp_ns).max(1) as f64 * 1e-9;
                (cmd_vz - p.commanded_twist_in_base.linear.z) / dt
            });
            prev = Some(r);
            let raw = r.raw_wrench_in_sensor.map_or(f64::NAN, |w| w.force.z);
            let ext = r
                .external_wrench_in_tool
                .map_or([f64::NAN; 3], |w| [w.force.x, w.force.y, w.force.z]);
            let _ = write!(
                out,
                "{} {t_ms:.1} | {raw:.2} ({:.2},{:.2},{:.2}) | {:.3} {cmd_az:.3} | ",
                r.robot_sequence,
                ext[0],
                ext[1],
                ext[2],
                cmd_vz * 1e3
            );
            if let Some(s) = self.snapshot_at(r.robot_sequence) {
                let _ = write!(
                    out,
                    "{} {} {} {} {} {:?} | {} {} {:.0} | ",
                    short_mode(s),
                    u8::from(s.supervisor.enabling),
                    u8::from(s.supervisor.robot_fresh),
                    u8::from(s.supervisor.sensor_fresh),
                    u8::from(s.supervisor.within_limits),
                    s.motion_limit,
                    s.counters.late_reply_rebases,
                    s.counters.late_cycles,
                    s.timing.last_us
                );
            }
            let at = rig.clock_origin + Duration::from_nanos(r.timestamp_ns);
            let _ = writeln!(out, "{}", emulated_cycle(&applied, at, rig.clock_origin));
        }
        out
    }
}

/// The emulated cycle whose `<Rob>` the cell received at `received_at`: the last applied
/// command before it, its predecessors for the sensor's true velocity and acceleration.
fn emulated_cycle(applied: &[Applied], received_at: Instant, origin: Instant) -> String {
    let i = applied.partition_point(|a| a.at <= received_at);
    if i < 3 {
        return "emu: -".into();
    }
    let [a0, a1, a2] = [&applied[i - 3], &applied[i - 2], &applied[i - 1]];
    let z = |a: &Applied| a.truth.base_from_sensor.translation.z;
    let dt = |a: &Applied, b: &Applied| {
        (b.truth.time_ns.saturating_sub(a.truth.time_ns)).max(1) as f64 * 1e-9
    };
    let v1 = (z(a1) - z(a0)) / dt(a0, a1);
    let v2 = (z(a2) - z(a1)) / dt(a1, a2);
    let accel = (v2 - v1) / dt(a1, a2);
    let new_command = a2.axes_deg != a1.axes_deg;
    let t = &a2.truth;
    let applied_ms = a2.at.duration_since(origin).as_secs_f64() * 1e3;
    format!(
        "emu: {applied_ms:.1} {:.0} {} {:.3} {accel:.3} | {:.2} {:.2} {:.2} {} {} {:.2}",
        a2.step.as_secs_f64() * 1e6,
        u8::from(new_command),
        v2 * 1e3,
        t.contact_on_part_in_base.force.z,
        t.hand_on_part_in_base.force.z,
        t.fastening_on_part_in_base.force.z,
        u8::from(t.in_contact),
        u8::from(t.pins_engaged),
        t.base_from_sensor.translation.z * 1e3
    )
}

fn short_mode(s: &CellSnapshot) -> &'static str {
    use featherlift_cell::control::CellMode;
    match s.mode {
        CellMode::HandGuiding { .. } => "guide",
        CellMode::ProtectiveStop { .. } => "STOP",
        CellMode::Idle => "idle",
        _ => "other",
    }
}
