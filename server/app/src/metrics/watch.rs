//! The log side of the drivers' counters an operator must hear about: datagrams from an address
//! other than the robot's, dropped on the RSI socket (`featherlift_rsi_foreign_dropped_total`).
//!
//! The cell thread only counts them (it never logs or allocates); this task reads the counter the
//! RSI driver publishes, once per [`FOREIGN_LOG_PERIOD`], and warns with the new count and the
//! total when it grew: a flood of foreign datagrams gives one log line per period at most.

use featherlift_cell::drivers::published::StatsReader;
use featherlift_cell::drivers::rsi::RsiStats;
use std::time::Duration;
use tokio::sync::watch;

/// How often the counter is read, so the longest time between two warnings' worth of drops.
pub const FOREIGN_LOG_PERIOD: Duration = Duration::from_secs(1);

/// The count already reported.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct ForeignDrops {
    reported: u64,
}

impl ForeignDrops {
    /// With the published `total`: `(new since the last report, total)` when it grew, else
    /// None.
    pub fn observe(&mut self, total: u64) -> Option<(u64, u64)> {
        let new = total.checked_sub(self.reported).filter(|n| *n > 0)?;
        self.reported = total;
        Some((new, total))
    }
}

/// Reads `rsi` every [`FOREIGN_LOG_PERIOD`] and warns of new foreign datagrams, until `stop`.
pub async fn watch_foreign_datagrams(rsi: StatsReader<RsiStats>, mut stop: watch::Receiver<bool>) {
    let mut ticker = tokio::time::interval(FOREIGN_LOG_PERIOD);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut drops = ForeignDrops::default();
    loop {
        tokio::select! {
            _ = ticker.tick() => {
                if let Some((new, total)) = drops.observe(rsi.read().counters.foreign_dropped) {
                    tracing::warn!(
                        new,
                        total,
                        "RSI: datagrams from an address other than robot.robot_address dropped"
                    );
                }
            }
            _ = stop.wait_for(|s| *s) => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_grown_count_is_reported_once_with_the_new_and_the_total() {
        let mut drops = ForeignDrops::default();
        assert_eq!(drops.observe(0), None, "nothing dropped, nothing said");
        assert_eq!(drops.observe(3), Some((3, 3)));
        assert_eq!(drops.observe(3), None, "the same count is not said again");
        assert_eq!(drops.observe(10), Some((7, 10)));
        assert_eq!(drops.observe(10), None);
    }
}
