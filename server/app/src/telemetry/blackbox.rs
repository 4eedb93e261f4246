//! The last second before a protective stop, cycle by cycle.
//!
//! ```text
//!  cell recording (every cycle) ─▶ sampler drain ─▶ BlackBox (the last CYCLES, a ring)
//!     ─▶ a stop latched: StopCycles (one column per quantity, per-cycle counter differences)
//!     ─▶ assembly event `stop_cycles` of the open record
//! ```
//! The 60 Hz telemetry cannot show a one-cycle spike or which cycle a late state held; this can.
//! It lives on the server side, off the cell thread: the cell only fills its recording ring.

use featherlift_cell::control::RecordSample;
use featherlift_protocol::assembly::StopCycles;
use std::collections::VecDeque;

/// Cycles kept: one second at the 4 ms RSI cycle.
pub const CYCLES: usize = 250;

/// The newest [`CYCLES`] recorded cycles.
#[derive(Debug)]
pub struct BlackBox {
    ring: VecDeque<RecordSample>,
}

impl Default for BlackBox {
    fn default() -> Self {
        Self {
            ring: VecDeque::with_capacity(CYCLES + 1),
        }
    }
}

impl BlackBox {
    /// Keeps `cycles` (oldest first), dropping the oldest beyond [`CYCLES`].
    pub fn extend(&mut self, cycles: &[RecordSample]) {
        for c in cycles {
            if self.ring.len() == CYCLES {
                self.ring.pop_front();
            }
            self.ring.push_back(*c);
        }
    }

    /// The kept cycles as columns; counter columns are the differences to the cycle before
    /// (the first kept cycle has none: it is left out of them as 0).
    pub fn stop_cycles(&self) -> Option<StopCycles> {
        let last = self.ring.back()?;
        let mut out = StopCycles::default();
        let mut before = self.ring.front().map(|c| c.counters)?;
        for c in &self.ring {
            let k = c.counters;
            out.ipoc.push(c.robot_sequence);
            out.t_ms.push(round3(
                (c.timestamp_ns as f64 - last.timestamp_ns as f64) * 1e-6,
            ));
            let wrench = c.external_wrench_in_tool.filter(|w| w.is_finite());
            out.external_force_n
                .push(wrench.map(|w| round3(w.force.norm())));
            out.external_torque_nm
                .push(wrench.map(|w| round3(w.torque.norm())));
            out.commanded_speed_mm_per_s
                .push(round3(c.commanded_twist_in_base.linear.norm() * 1e3));
            out.sample_age_ms
                .push(c.sample_age_ns.map(|a| round3(a as f64 * 1e-6)));
            out.samples
                .push(k.sensor_samples.saturating_sub(before.sensor_samples));
            out.late_holds
                .push(k.robot_late_holds.saturating_sub(before.robot_late_holds));
            out.late_replies.push(
                k.late_reply_rebases
                    .saturating_sub(before.late_reply_rebases),
            );
            out.jolt.push(
                k.held_cycle_feedforward_cycles
                    .saturating_sub(before.held_cycle_feedforward_cycles),
            );
            before = k;
        }
        Some(out)
    }
}

fn round3(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

#[cfg(test)]
mod tests {
    use super::*;
    use featherlift_cell::control::Counters;
    use featherlift_core::{Twist, Wrench};
    use nalgebra::Vector3;

    fn cycle(i: u64, force_n: f64) -> RecordSample {
        RecordSample {
            robot_sequence: 1000 + 4 * i,
            timestamp_ns: i * 4_000_000,
            joints_rad: [0.0; 6],
            raw_wrench_in_sensor: None,
            external_wrench_in_tool: Some(Wrench::new(
                Vector3::new(force_n, 0.0, 0.0),
                Vector3::zeros(),
            )),
            commanded_twist_in_base: Twist::new(Vector3::new(0.02, 0.0, 0.0), Vector3::zeros()),
            unload_support_n: None,
            sample_age_ns: Some(300_000),
            counters: Counters {
                sensor_samples: 28 * i,
                // One late state held cycle 290.
                robot_late_holds: u64::from(i >= 290),
                ..Counters::default()
            },
        }
    }

    #[test]
    fn keeps_the_last_second_with_per_cycle_differences() {
        let mut box_ = BlackBox::default();
        assert!(box_.stop_cycles().is_none(), "nothing recorded yet");
        let cycles: Vec<_> = (0..300)
            .map(|i| cycle(i, if i == 295 { 31.0 } else { 18.0 }))
            .collect();
        // Drained in uneven batches, as the sampler does.
        for chunk in cycles.chunks(7) {
            box_.extend(chunk);
        }
        let c = box_.stop_cycles().unwrap();
        assert_eq!(c.ipoc.len(), CYCLES);
        assert_eq!(c.ipoc[0], 1000 + 4 * 50, "the oldest 50 were dropped");
        assert_eq!(c.t_ms[0], -996.0);
        assert_eq!(*c.t_ms.last().unwrap(), 0.0);
        // The one-cycle spike and the hold are in their own cycles.
        assert_eq!(c.external_force_n[245], Some(31.0));
        assert_eq!(c.external_force_n[244], Some(18.0));
        assert_eq!(c.late_holds.iter().sum::<u64>(), 1);
        assert_eq!(c.late_holds[240], 1);
        assert_eq!(c.samples[0], 0, "no cycle before the first kept");
        assert!(c.samples[1..].iter().all(|n| *n == 28));
        assert_eq!(c.commanded_speed_mm_per_s[0], 20.0);
        assert_eq!(c.sample_age_ms[0], Some(0.3));
    }
}
