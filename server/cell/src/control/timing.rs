//! The timing watchdogs of the cell: robot gaps and sensor-sample age (standstill, then a
//! protective stop in the motion modes), the compute time of each answered cycle into the
//! histogram and the counters, and the overrun budget (`TimingLimits::overrun_stop_cycles` late
//! cycles in a row latch a protective stop in the motion modes; an on-time cycle restarts the
//! count).

use super::controller::Controller;
use super::snapshot::{CYCLE_HISTOGRAM_BUCKETS, CycleTiming, StopCause};
use super::supervisor::SampleVerdict;
use std::time::Duration;

impl Controller {
    /// Robot wait timed out: count it, and stop if the gap is long while active. The gap is
    /// the waits added up, or the wall time since the last state arrived when that is longer
    /// (each wait begins only after the previous cycle's work).
    pub(crate) fn on_robot_gap(&mut self, waited_ms: u64, since_last_state: Option<Duration>) {
        self.counters.robot_gaps += 1;
        self.robot_fresh = false;
        self.now_ns = self
            .now_ns
            .saturating_add(waited_ms.saturating_mul(1_000_000));
        if let Some(prev) = self.robot {
            if let Some(since) = since_last_state {
                let since_ns = u64::try_from(since.as_nanos()).unwrap_or(u64::MAX);
                self.now_ns = self.now_ns.max(prev.timestamp_ns.saturating_add(since_ns));
            }
            let gap = self.now_ns.saturating_sub(prev.timestamp_ns);
            if let (_, Some(cause)) = self.freshness.robot_gap(gap)
                && self.mode.is_active()
            {
                self.latch(cause);
            }
        }
    }

    /// A state arrived but could not be used.
    pub(crate) fn on_malformed_state(&mut self) {
        self.robot_fresh = false;
    }

    /// Sensor health faults, robot gaps and the newest sample's age: standstill or a stop.
    pub(crate) fn check_data(&mut self) {
        if let Some(cause) = self.sensor.fault.take() {
            self.latch(cause);
        }
        self.check_sensor_loss();
        if let Some(cause) = self.robot_gap_stop.take()
            && self.mode.is_active()
        {
            self.latch(cause);
        }
        match self
            .freshness
            .sample(self.sensor.newest.as_ref(), self.now_ns)
        {
            SampleVerdict::Fresh => self.sensor_fresh = true,
            SampleVerdict::Stale { .. } => {
                self.sensor_fresh = false;
                self.counters.sensor_stale += 1;
            }
            SampleVerdict::Expired { age_ns } => {
                self.sensor_fresh = false;
                self.counters.sensor_stale += 1;
                if self.mode.is_active() {
                    self.latch(StopCause::SensorStale {
                        age_ms: age_ns.map(|a| a as f64 * 1e-6),
                    });
                }
            }
        }
    }

    /// Records the compute time of the cycle just answered.
    pub(crate) fn end_cycle(&mut self, compute: Duration) {
        let us = compute.as_secs_f64() * 1e6;
        self.counters.cycles += 1;
        if us > self.compute_budget_us {
            self.counters.late_cycles += 1;
            self.late_streak = self.late_streak.saturating_add(1);
        } else {
            self.late_streak = 0;
        }
        if self.overrun_stop_cycles > 0
            && self.late_streak >= self.overrun_stop_cycles
            && self.mode.is_active()
        {
            self.latch(StopCause::Overrun {
                consecutive: self.late_streak,
                budget_us: self.compute_budget_us,
                last_us: us,
            });
        }
        self.timing.last_us = us;
        self.timing.max_us = self.timing.max_us.max(us);
        self.timing.sum_us += us;
        let bounds = CycleTiming::bucket_upper_us();
        let bucket = bounds
            .iter()
            .position(|b| us <= *b)
            .unwrap_or(CYCLE_HISTOGRAM_BUCKETS - 1);
        self.timing.histogram[bucket] += 1;
    }

    pub(crate) fn count_recording_drop(&mut self) {
        self.counters.recording_drops += 1;
    }
}
