//! A fixed-size latency histogram: 1 µs buckets up to 20 ms plus an overflow count, allocated
//! once, recorded in O(1) without allocation, read as percentiles. Used by the RSI session for
//! its reply latency and by the emulator and benches for what the robot side sees.

/// Bucket width, ns.
const BUCKET_NS: u64 = 1_000;
/// Number of 1 µs buckets (20 ms).
const BUCKETS: usize = 20_000;

/// Latency distribution with 1 µs resolution up to 20 ms.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    buckets: Box<[u32]>,
    overflow: u64,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

/// A summary of a [`LatencyHistogram`], ns (bucket upper bounds, so within 1 µs above the truth).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LatencySummary {
    /// Samples recorded.
    pub count: u64,
    /// Median.
    pub p50_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest sample (exact).
    pub max_ns: u64,
    /// Mean (exact).
    pub mean_ns: u64,
}

impl LatencyHistogram {
    /// An empty histogram (allocates its buckets once, here).
    pub fn new() -> Self {
        Self {
            buckets: vec![0u32; BUCKETS].into_boxed_slice(),
            overflow: 0,
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Records one latency.
    pub fn record(&mut self, latency_ns: u64) {
        let index = usize::try_from(latency_ns / BUCKET_NS).unwrap_or(usize::MAX);
        match self.buckets.get_mut(index) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(latency_ns);
        self.sum_ns += u128::from(latency_ns);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The smallest bucket upper bound below which `quantile` (0..=1) of the samples lie; the exact
    /// maximum when the quantile falls into the overflow. `None` when empty.
    pub fn quantile_ns(&self, quantile: f64) -> Option<u64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((quantile.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= rank {
                let upper = (i as u64 + 1) * BUCKET_NS;
                return Some(upper.min(self.max_ns));
            }
        }
        Some(self.max_ns)
    }

    /// p50, p99, p99.9, max and mean.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            p50_ns: self.quantile_ns(0.5).unwrap_or(0),
            p99_ns: self.quantile_ns(0.99).unwrap_or(0),
            p999_ns: self.quantile_ns(0.999).unwrap_or(0),
            max_ns: self.max_ns,
            mean_ns: u64::try_from(self.sum_ns / u128::from(self.count.max(1))).unwrap_or(u64::MAX),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(us * 1000 - 500);
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert_eq!(s.p50_ns, 500_000);
        assert_eq!(s.p99_ns, 990_000);
        assert_eq!(s.p999_ns, 999_000);
        assert_eq!(s.max_ns, 999_500);
        h.record(50_000_000);
        assert_eq!(h.quantile_ns(1.0), Some(50_000_000));
    }

    #[test]
    fn empty_histogram_has_no_quantiles() {
        assert_eq!(LatencyHistogram::new().quantile_ns(0.5), None);
    }
}
