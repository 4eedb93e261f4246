//! Pairing force/torque samples with the robot state of their time, not of their arrival.
//!
//! The sensor streams several samples per robot cycle (2–7 kHz against 250 Hz). Each robot state
//! closes a window: the samples received in `(previous state, this state]`, by their receive
//! time. The cell uses their mean. Samples that reach the cell a latency `L` after they were
//! taken were taken `L` earlier: the window is the cycle that ended `L` before the state, and the
//! models that need the samples' age add `L` (`SupervisionLimits::sensor_latency_s`). The cell
//! cannot wait for samples still under way: the state is answered now.
//!
//! - **Why the mean, not the newest.** Within a cycle the arm's acceleration is not constant: the
//!   robot ramps to each new target over the cycle and its servo follows, so the load's
//!   acceleration peaks after each new target and decays until the next. A sample at the end of
//!   the cycle sees the trough: with a 5 ms servo about 65 % of the mean acceleration, which on a
//!   140 kg load accelerating at 0.15 m/s² reads as 7 N of push. The mean over the cycle sees the
//!   mean, whatever the servo.
//! - **Why by time.** A sample that arrives late (a loaded network, a device thread without
//!   SCHED_FIFO) still belongs to the cycle it was taken in; one taken after the state belongs to
//!   the next window.
//!
//! A window with no sample keeps the previous mean (its newest sample's time then ages, and the
//! freshness rule stops the arm when it is too old). Allocation-free.

use crate::driver::WrenchSample;
use featherlift_core::Wrench;

/// Samples of one window: their sum, count and the newest of them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Accumulator {
    sum: Wrench,
    count: u32,
    newest: Option<WrenchSample>,
}

impl Accumulator {
    fn add(&mut self, sample: &WrenchSample) {
        self.sum = self.sum + sample.wrench_in_sensor;
        self.count += 1;
        self.newest = Some(*sample);
    }

    /// The mean, stamped with the newest sample's sequence, time and status.
    fn mean(&self) -> Option<WrenchSample> {
        let newest = self.newest?;
        (self.count > 0).then(|| WrenchSample {
            wrench_in_sensor: self.sum * (1.0 / f64::from(self.count)),
            ..newest
        })
    }
}

/// The window of the present robot state and the samples already past it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CycleWindow {
    end_ns: Option<u64>,
    current: Accumulator,
    next: Accumulator,
    mean: Option<WrenchSample>,
    /// Samples in the last closed window.
    last_count: u32,
}

impl CycleWindow {
    /// A robot state received at `state_ns`: its window ends there. Samples already held past
    /// the previous end and now inside this window move in.
    pub(crate) fn on_state(&mut self, state_ns: u64) {
        let end = state_ns;
        self.end_ns = Some(end);
        if self.next.newest.is_some_and(|s| s.timestamp_ns <= end) {
            let next = std::mem::take(&mut self.next);
            self.current.sum = self.current.sum + next.sum;
            self.current.count += next.count;
            self.current.newest = next.newest;
        }
    }

    /// A healthy sample, in order of sequence.
    pub(crate) fn on_sample(&mut self, sample: &WrenchSample) {
        match self.end_ns {
            Some(end) if sample.timestamp_ns > end => self.next.add(sample),
            _ => self.current.add(sample),
        }
    }

    /// Closes the window of the present state: its mean (or the previous one if it had no
    /// sample). The samples past its end open the next window.
    pub(crate) fn close(&mut self) -> Option<WrenchSample> {
        self.last_count = self.current.count;
        if let Some(mean) = self.current.mean() {
            self.mean = Some(mean);
        }
        self.current = Accumulator::default();
        self.mean
    }

    /// Samples in the last closed window.
    pub(crate) fn last_count(&self) -> u32 {
        self.last_count
    }

    /// Forgets every sample (a sensor restart, a lost stream).
    pub(crate) fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn sample(sequence: u32, timestamp_ns: u64, fx: f64) -> WrenchSample {
        WrenchSample {
            sequence,
            timestamp_ns,
            wrench_in_sensor: Wrench::new(Vector3::new(fx, 0.0, 0.0), Vector3::zeros()),
            status: 0,
        }
    }

    #[test]
    fn the_window_is_the_mean_of_the_samples_taken_before_the_state() {
        let mut w = CycleWindow::default();
        w.on_state(4_000_000);
        for (i, fx) in [1.0, 2.0, 3.0, 6.0].into_iter().enumerate() {
            w.on_sample(&sample(i as u32, 1_000_000 * (i as u64 + 1), fx));
        }
        // Taken after the state: the next window's.
        w.on_sample(&sample(4, 4_500_000, 100.0));
        let mean = w.close().unwrap();
        assert_eq!(mean.wrench_in_sensor.force.x, 3.0);
        assert_eq!((mean.sequence, mean.timestamp_ns), (3, 4_000_000));
        assert_eq!(w.last_count(), 4);
        w.on_state(8_000_000);
        w.on_sample(&sample(5, 6_000_000, 200.0));
        let mean = w.close().unwrap();
        assert_eq!(mean.wrench_in_sensor.force.x, 150.0);
        assert_eq!(w.last_count(), 2);
    }

    #[test]
    fn an_empty_window_keeps_the_previous_mean_and_counts_zero() {
        let mut w = CycleWindow::default();
        assert!(w.close().is_none());
        w.on_state(4_000_000);
        w.on_sample(&sample(0, 4_000_000, 5.0));
        assert!(w.close().is_some());
        w.on_state(8_000_000);
        let kept = w.close().unwrap();
        assert_eq!((kept.wrench_in_sensor.force.x, w.last_count()), (5.0, 0));
        w.clear();
        assert!(w.close().is_none());
    }
}
