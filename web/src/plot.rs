//! Sliding-window min/max envelopes for live charts, so a 7 kHz stream never stalls the page.
//!
//! Samples go in as fast as they arrive ([`Envelope::push`] is O(1) and allocates only when a new
//! bucket opens); the window is cut into fixed-width time buckets, and each bucket keeps the
//! minimum, maximum and last value of every channel. A chart draws one vertical stroke per
//! bucket (min to max), so spikes shorter than a pixel stay visible, and drawing costs the same
//! at 7 kHz as at 70 Hz. Buckets older than the window fall off the front.

use std::collections::VecDeque;

/// One time bucket of an [`Envelope`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bucket<const N: usize> {
    /// Start of the bucket, s (the clock of the samples).
    pub t_start_s: f64,
    /// Smallest value of each channel in the bucket.
    pub min: [f64; N],
    /// Largest value of each channel in the bucket.
    pub max: [f64; N],
    /// Latest value of each channel.
    pub last: [f64; N],
    /// Samples folded into this bucket.
    pub count: u32,
}

/// A sliding window of `N` channels, decimated into time buckets.
#[derive(Debug, Clone)]
pub struct Envelope<const N: usize> {
    window_s: f64,
    bucket_s: f64,
    buckets: VecDeque<Bucket<N>>,
    rejected: u64,
}

impl<const N: usize> Envelope<N> {
    /// A window of `window_s` seconds cut into `bucket_count` buckets (≈ the chart's width in
    /// pixels). Non-positive or non-finite arguments fall back to 10 s and 600 buckets.
    pub fn new(window_s: f64, bucket_count: usize) -> Self {
        let window_s = if window_s.is_finite() && window_s > 0.0 {
            window_s
        } else {
            10.0
        };
        let bucket_count = if bucket_count == 0 { 600 } else { bucket_count };
        Self {
            window_s,
            bucket_s: window_s / bucket_count as f64,
            buckets: VecDeque::with_capacity(bucket_count + 2),
            rejected: 0,
        }
    }

    /// The window length, s.
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// Adds one sample taken at `t_s`. Samples with a non-finite value or time are dropped and
    /// counted ([`Envelope::rejected`]); a clock that jumps backwards restarts the window.
    pub fn push(&mut self, t_s: f64, values: [f64; N]) {
        if !t_s.is_finite() || values.iter().any(|v| !v.is_finite()) {
            self.rejected += 1;
            return;
        }
        match self.buckets.back_mut() {
            Some(last) if t_s < last.t_start_s => {
                self.buckets.clear();
            }
            Some(last) if t_s < last.t_start_s + self.bucket_s => {
                for ((lo, hi), v) in last.min.iter_mut().zip(last.max.iter_mut()).zip(values) {
                    *lo = lo.min(v);
                    *hi = hi.max(v);
                }
                last.last = values;
                last.count += 1;
                return;
            }
            _ => {}
        }
        let t_start_s = (t_s / self.bucket_s).floor() * self.bucket_s;
        self.buckets.push_back(Bucket {
            t_start_s,
            min: values,
            max: values,
            last: values,
            count: 1,
        });
        while let Some(first) = self.buckets.front() {
            if first.t_start_s + self.bucket_s < t_s - self.window_s {
                self.buckets.pop_front();
            } else {
                break;
            }
        }
    }

    /// The buckets, oldest first.
    pub fn buckets(&self) -> impl Iterator<Item = &Bucket<N>> {
        self.buckets.iter()
    }

    /// How many buckets are held (bounded by the bucket count + 2).
    pub fn len(&self) -> usize {
        self.buckets.len()
    }

    /// True before the first sample.
    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The time of the newest bucket, s.
    pub fn latest_t_s(&self) -> Option<f64> {
        self.buckets.back().map(|b| b.t_start_s)
    }

    /// The newest value of each channel.
    pub fn latest(&self) -> Option<[f64; N]> {
        self.buckets.back().map(|b| b.last)
    }

    /// Samples dropped because a value or the time was not finite.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The smallest and largest value of `channel` in the window.
    pub fn range(&self, channel: usize) -> Option<(f64, f64)> {
        if channel >= N {
            return None;
        }
        self.buckets.iter().fold(None, |acc, b| {
            let (lo, hi) = acc.unwrap_or((b.min[channel], b.max[channel]));
            Some((lo.min(b.min[channel]), hi.max(b.max[channel])))
        })
    }
}

impl<const N: usize> Envelope<N> {
    /// The sample of `channel` farthest from zero in the window, as (bucket start s, value):
    /// the peak a chart marks (a trip's spike is one sample, kept by its bucket's min or max).
    pub fn peak(&self, channel: usize) -> Option<(f64, f64)> {
        if channel >= N {
            return None;
        }
        self.buckets
            .iter()
            .fold(None, |best: Option<(f64, f64)>, b| {
                let v = if b.max[channel].abs() >= b.min[channel].abs() {
                    b.max[channel]
                } else {
                    b.min[channel]
                };
                match best {
                    Some((_, p)) if p.abs() >= v.abs() => best,
                    _ => Some((b.t_start_s, v)),
                }
            })
    }
}

/// The vertical range of a chart: the data, the ±band lines, and a little headroom, so the bands
/// are always on screen and the scale does not jump for every small wiggle.
pub fn chart_range(data: Option<(f64, f64)>, bands: &[f64]) -> (f64, f64) {
    let band = bands.iter().fold(0.0_f64, |m, b| m.max(b.abs()));
    let (lo, hi) = data.unwrap_or((0.0, 0.0));
    let lo = lo.min(-band);
    let hi = hi.max(band);
    let span = (hi - lo).max(1e-6);
    (lo - 0.08 * span, hi + 0.08 * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_is_the_sample_farthest_from_zero() {
        let mut env: Envelope<2> = Envelope::new(10.0, 100);
        for i in 0..1000 {
            let t = i as f64 * 0.005;
            let spike = if i == 700 { -61.0 } else { 0.0 };
            env.push(t, [(t * 2.0).sin() * 5.0 + spike, 1.0]);
        }
        let (t, v) = env.peak(0).expect("a peak");
        assert_eq!(v, -61.0 + (3.5_f64 * 2.0).sin() * 5.0);
        assert!((t - 3.5).abs() < 0.2, "the peak's bucket starts at {t}");
        assert_eq!(env.peak(1).map(|p| p.1), Some(1.0));
        assert_eq!(env.peak(2), None);
    }

    #[test]
    fn seven_kilohertz_for_a_minute_stays_bounded_and_keeps_spikes() {
        let mut env: Envelope<6> = Envelope::new(10.0, 500);
        let rate_hz = 7000.0;
        for i in 0..(60.0 * rate_hz) as usize {
            let t = i as f64 / rate_hz;
            let mut v = [0.0; 6];
            v[2] = (t * 3.0).sin();
            // One single-sample spike near the end.
            if i == (55.0 * rate_hz) as usize {
                v[2] = 42.0;
            }
            env.push(t, v);
        }
        assert!(env.len() <= 502, "buckets: {}", env.len());
        let (lo, hi) = env.range(2).unwrap();
        assert_eq!(hi, 42.0, "a one-sample spike must survive decimation");
        assert!(lo < -0.99);
        let first = env.buckets().next().unwrap().t_start_s;
        assert!(first >= 60.0 - 10.0 - 0.05, "window start {first}");
        let samples: u32 = env.buckets().map(|b| b.count).sum();
        assert!(
            (samples as f64 - 10.0 * rate_hz).abs() < 200.0,
            "samples {samples}"
        );
    }

    #[test]
    fn non_finite_samples_are_counted_not_plotted() {
        let mut env: Envelope<2> = Envelope::new(1.0, 10);
        env.push(0.0, [1.0, 2.0]);
        env.push(0.01, [f64::NAN, 2.0]);
        env.push(f64::INFINITY, [1.0, 2.0]);
        assert_eq!(env.rejected(), 2);
        assert_eq!(env.range(0), Some((1.0, 1.0)));
        assert_eq!(env.range(5), None);
    }

    #[test]
    fn a_clock_going_backwards_restarts_the_window() {
        let mut env: Envelope<1> = Envelope::new(1.0, 10);
        env.push(5.0, [1.0]);
        env.push(5.5, [2.0]);
        env.push(1.0, [3.0]);
        assert_eq!(env.len(), 1);
        assert_eq!(env.latest(), Some([3.0]));
    }

    #[test]
    fn chart_range_always_shows_the_bands() {
        let (lo, hi) = chart_range(Some((-1.0, 2.0)), &[10.0, 30.0]);
        assert!(lo < -30.0 && hi > 30.0);
        let (lo, hi) = chart_range(Some((-100.0, 5.0)), &[30.0]);
        assert!(lo < -100.0 && hi > 30.0);
        let (lo, hi) = chart_range(None, &[]);
        assert!(lo < hi);
    }
}
