//! Driver statistics published off the cell thread: the driver writes a plain `Copy` value into
//! a triple buffer (one copy, no lock, no allocation on the cell thread); readers (the server's
//! `/metrics`) take the newest value whenever they like, through a mutex only they contend for.
//!
//! [`LatencyBuckets`] is the coarse, fixed-bound latency histogram drivers publish beside their
//! counters (Prometheus bucket bounds), recorded in O(buckets) without allocation.

use std::sync::{Arc, Mutex, PoisonError};

/// The cell thread's end: publishes the newest value.
pub struct StatsWriter<T: Send>(triple_buffer::Input<T>);

impl<T: Send> std::fmt::Debug for StatsWriter<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StatsWriter")
    }
}

impl<T: Clone + Send> StatsWriter<T> {
    /// Publishes `value` (replaces the previous one for readers).
    pub fn publish(&mut self, value: T) {
        self.0.write(value);
    }
}

/// A reader's end: cheap to clone, `Sync`, never blocks the writer.
pub struct StatsReader<T: Send>(Arc<Mutex<triple_buffer::Output<T>>>);

impl<T: Send> Clone for StatsReader<T> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<T: Send> std::fmt::Debug for StatsReader<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StatsReader")
    }
}

impl<T: Clone + Send> StatsReader<T> {
    /// The newest published value.
    pub fn read(&self) -> T {
        let mut output = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        output.read().clone()
    }
}

/// A writer and its reader, starting at `initial`.
pub fn stats_channel<T: Clone + Send>(initial: &T) -> (StatsWriter<T>, StatsReader<T>) {
    let (input, output) = triple_buffer::triple_buffer(initial);
    (
        StatsWriter(input),
        StatsReader(Arc::new(Mutex::new(output))),
    )
}

/// Upper bounds of [`LatencyBuckets`], ns; the last bucket counts everything larger.
pub const LATENCY_BUCKET_UPPER_NS: [u64; 11] = [
    10_000, 25_000, 50_000, 100_000, 250_000, 500_000, 1_000_000, 2_000_000, 4_000_000, 8_000_000,
    20_000_000,
];

/// Number of [`LatencyBuckets`] buckets (the bounds and one overflow bucket).
pub const LATENCY_BUCKETS: usize = LATENCY_BUCKET_UPPER_NS.len() + 1;

/// Latency counts per bucket (not cumulative), with their exact sum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LatencyBuckets {
    /// Bucket `i` counts latencies ≤ `LATENCY_BUCKET_UPPER_NS[i]` and above the previous bound;
    /// the last counts everything above the last bound.
    pub counts: [u64; LATENCY_BUCKETS],
    /// Sum of every latency recorded, ns.
    pub sum_ns: u128,
}

impl LatencyBuckets {
    /// Records one latency.
    pub fn record(&mut self, latency_ns: u64) {
        let bucket = LATENCY_BUCKET_UPPER_NS
            .iter()
            .position(|b| latency_ns <= *b)
            .unwrap_or(LATENCY_BUCKETS - 1);
        self.counts[bucket] += 1;
        self.sum_ns += u128::from(latency_ns);
    }

    /// Latencies recorded.
    pub fn count(&self) -> u64 {
        self.counts.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latencies_land_in_their_bucket_and_sum_exactly() {
        let mut b = LatencyBuckets::default();
        b.record(10_000);
        b.record(10_001);
        b.record(30_000_000);
        assert_eq!(b.counts[0], 1);
        assert_eq!(b.counts[1], 1);
        assert_eq!(b.counts[LATENCY_BUCKETS - 1], 1);
        assert_eq!(b.count(), 3);
        assert_eq!(b.sum_ns, 30_020_001);
    }

    #[test]
    fn the_reader_sees_the_newest_value() {
        let (mut writer, reader) = stats_channel(&0u64);
        assert_eq!(reader.read(), 0);
        writer.publish(3);
        writer.publish(7);
        assert_eq!(reader.clone().read(), 7);
    }
}
