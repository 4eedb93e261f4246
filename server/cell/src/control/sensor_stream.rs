//! The force/torque stream's bookkeeping (rule FT-2): sequence numbers with wrapping arithmetic,
//! a sensor restart, and the loss rate over a sliding window.
//!
//! ```text
//!  sample ─▶ seqdiff = seq - last (wrapping, signed)
//!     seqdiff ≥ 1                  ─▶ accepted; seqdiff - 1 counted lost (and in the window)
//!     -backstep ≤ seqdiff < 1      ─▶ duplicate or reordered: dropped, counted out of order
//!     seqdiff < -backstep          ─▶ restart (the box rebooted): protective stop SensorRestart,
//!                                     the verified residual (the tare) and every old sample are
//!                                     invalid; the new sequence is followed from here on
//!  ─▶ health (status, finite) ─▶ newest sample, the cycle's window, averaging
//!  each cycle: lost / (delivered + lost) over the window > limit ─▶ protective stop SensorLoss
//! ```

use super::api::SpawnError;
use super::config::TimingLimits;
use super::controller::Controller;
use super::snapshot::StopCause;
use super::supervisor::sample_health;
use crate::driver::WrenchSample;

/// Sub-windows the loss window slides by.
const LOSS_BUCKETS: usize = 10;

/// Fewer records than this in a window are not judged (the stale rule covers a silent stream).
const LOSS_MIN_RECORDS: u64 = 20;

/// Delivered and lost records over the last `window`, in `LOSS_BUCKETS` sliding sub-windows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct LossWindow {
    /// (delivered, lost) per sub-window; `index` is the current one.
    buckets: [(u64, u64); LOSS_BUCKETS],
    index: usize,
    /// Sub-windows completed since the start (a verdict needs a whole window).
    completed: usize,
    bucket_start_ns: Option<u64>,
    bucket_ns: u64,
    /// The limit as a fraction (0 disables the rule).
    max_fraction: f64,
}

impl LossWindow {
    pub(crate) fn new(timing: &TimingLimits) -> Self {
        let window_ns = (timing.sensor_loss_window_ms * 1e6).max(0.0);
        Self {
            bucket_ns: (window_ns / LOSS_BUCKETS as f64) as u64,
            max_fraction: timing.sensor_loss_max_percent * 0.01,
            ..Self::default()
        }
    }

    fn count(&mut self, delivered: u64, lost: u64) {
        let b = &mut self.buckets[self.index];
        b.0 = b.0.saturating_add(delivered);
        b.1 = b.1.saturating_add(lost);
    }

    /// Empties the window (a new stream).
    fn clear(&mut self) {
        *self = Self {
            bucket_ns: self.bucket_ns,
            max_fraction: self.max_fraction,
            ..Self::default()
        };
    }

    /// Slides to `now_ns`; returns the loss in percent when it is above the limit.
    pub(crate) fn advance(&mut self, now_ns: u64) -> Option<f64> {
        if self.bucket_ns == 0 || self.max_fraction <= 0.0 {
            return None;
        }
        let start = *self.bucket_start_ns.get_or_insert(now_ns);
        let passed = now_ns.saturating_sub(start) / self.bucket_ns;
        if passed > 0 {
            for _ in 0..passed.min(LOSS_BUCKETS as u64) {
                self.index = (self.index + 1) % LOSS_BUCKETS;
                self.buckets[self.index] = (0, 0);
            }
            self.completed = self.completed.saturating_add(passed as usize);
            self.bucket_start_ns = Some(start + passed * self.bucket_ns);
        }
        if self.completed < LOSS_BUCKETS - 1 {
            return None;
        }
        let (delivered, lost) = self
            .buckets
            .iter()
            .fold((0u64, 0u64), |(d, l), b| (d + b.0, l + b.1));
        let total = delivered + lost;
        let fraction = lost as f64 / total.max(1) as f64;
        (total >= LOSS_MIN_RECORDS && fraction > self.max_fraction).then_some(fraction * 100.0)
    }

    /// The window's length, ms.
    pub(crate) fn window_ms(&self) -> f64 {
        (self.bucket_ns * LOSS_BUCKETS as u64) as f64 * 1e-6
    }

    /// The limit, percent.
    pub(crate) fn limit_percent(&self) -> f64 {
        self.max_fraction * 100.0
    }
}

impl Controller {
    /// One sensor sample: sequence bookkeeping, restart, health, averaging (see the module doc).
    pub(crate) fn on_sample(&mut self, sample: &WrenchSample) {
        self.counters.sensor_samples += 1;
        if let Some(last) = self.sensor.last_sequence {
            let step = sample.sequence.wrapping_sub(last) as i32;
            if i64::from(step) < -i64::from(self.sensor_restart_backstep) {
                self.on_sensor_restart(last, sample.sequence);
            } else if step < 1 {
                self.counters.sensor_out_of_order += 1;
                return;
            } else {
                self.counters.sensor_lost += (step - 1) as u64;
                self.sensor.loss.count(0, (step - 1) as u64);
            }
        }
        self.sensor.last_sequence = Some(sample.sequence);
        self.sensor.loss.count(1, 0);
        if let Some(cause) = sample_health(sample, &self.supervision.sensor_range) {
            self.sensor.fault.get_or_insert(cause);
            return;
        }
        self.sensor.newest = Some(*sample);
        self.sensor.window.on_sample(sample);
        if let Some((sum, n)) = self.sensor.averaging.as_mut() {
            *sum = *sum + sample.wrench_in_sensor;
            *n += 1;
        }
    }

    /// The sequence jumped far back: the sensor restarted. Its zero may have moved, so the
    /// verified residual (the tare) is gone and nothing of the old stream is used again.
    fn on_sensor_restart(&mut self, from_sequence: u32, to_sequence: u32) {
        self.counters.sensor_restarts += 1;
        self.sensor.fault.get_or_insert(StopCause::SensorRestart {
            from_sequence,
            to_sequence,
        });
        self.sensor.newest = None;
        self.sensor.window.clear();
        self.sensor.averaging = None;
        self.sensor.loss.clear();
        self.book.residual = None;
        self.estimates.rest_in_sensor = None;
        self.lowpass.reset();
    }

    /// The loss-rate rule, once per cycle: a protective stop in the motion modes.
    pub(crate) fn check_sensor_loss(&mut self) {
        if let Some(lost_percent) = self.sensor.loss.advance(self.now_ns)
            && self.mode.is_active()
        {
            self.latch(StopCause::SensorLoss {
                lost_percent,
                limit_percent: self.sensor.loss.limit_percent(),
                window_ms: self.sensor.loss.window_ms(),
            });
        }
    }
}

/// The loss-rate rule's settings: a percentage in [0, 100] and a positive finite window.
pub(crate) fn validate_loss_rule(timing: &TimingLimits) -> Result<(), SpawnError> {
    let percent = timing.sensor_loss_max_percent;
    if !(0.0..=100.0).contains(&percent) {
        return Err(SpawnError::InvalidConfig {
            field: "timing.sensor_loss_max_percent",
            reason: format!("{percent} is not in [0, 100]"),
        });
    }
    let window_ms = timing.sensor_loss_window_ms;
    if !(window_ms > 0.0 && window_ms.is_finite()) {
        return Err(SpawnError::InvalidConfig {
            field: "timing.sensor_loss_window_ms",
            reason: format!("{window_ms} ms is not a finite positive time"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn window(percent: f64) -> LossWindow {
        LossWindow::new(&TimingLimits {
            sensor_loss_window_ms: 1000.0,
            sensor_loss_max_percent: percent,
            ..TimingLimits::default()
        })
    }

    /// Feeds 1 kHz records for `ms`, losing one in `lose_every`; returns the first verdict.
    fn feed(w: &mut LossWindow, from_ms: u64, ms: u64, lose_every: u64) -> Option<(u64, f64)> {
        for t in from_ms..from_ms + ms {
            if t % lose_every == 0 {
                w.count(0, 1);
            } else {
                w.count(1, 0);
            }
            if let Some(p) = w.advance(t * MS) {
                return Some((t, p));
            }
        }
        None
    }

    #[test]
    fn loss_at_four_percent_passes_and_ten_percent_stops_after_a_window() {
        let mut w = window(5.0);
        assert_eq!(feed(&mut w, 0, 3000, 25), None, "4 % is within 5 %");
        let mut w = window(5.0);
        let (at_ms, percent) = feed(&mut w, 0, 3000, 10).expect("10 % stops");
        assert!(
            (900..=1000).contains(&at_ms),
            "judged after a window: {at_ms}"
        );
        assert!((percent - 10.0).abs() < 1.0, "{percent}");
    }

    #[test]
    fn a_burst_after_clean_seconds_is_seen_within_the_window() {
        let mut w = window(5.0);
        assert_eq!(feed(&mut w, 0, 2000, u64::MAX), None);
        // 100 ms at 50 % loss: 50 of ~1000 in the window is 5 %, just more after a little longer.
        let (at_ms, _) = feed(&mut w, 2000, 1000, 2).expect("a dense burst stops");
        assert!(at_ms < 2200, "{at_ms}");
    }

    #[test]
    fn a_zero_limit_disables_the_rule() {
        let mut w = window(0.0);
        assert_eq!(feed(&mut w, 0, 3000, 2), None);
    }
}
