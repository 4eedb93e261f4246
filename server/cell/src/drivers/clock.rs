//! The process-wide monotonic clock the hardware drivers of one cell share.
//!
//! Both drivers stamp what they receive with [`MonotonicClock::now_ns`], so the age of a sensor
//! sample relative to a robot state is a plain subtraction (see [`crate::driver`]).

use crate::driver::CellClock;
use std::time::Instant;

/// Nanoseconds since the clock was created, from [`std::time::Instant`] (CLOCK_MONOTONIC).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }

    /// The `Instant` this clock counts from; `origin + Duration::from_nanos(now_ns())` is now.
    pub fn origin(&self) -> Instant {
        self.origin
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl CellClock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// A clock that moves only when its owner moves it: the cell's time in lockstep with emulated
/// devices, which advance it cycle by cycle (see `featherlift_emulator::lockstep`). Shared by
/// reference count; readers on any thread see the newest value.
#[derive(Debug, Default)]
pub struct VirtualClock {
    now_ns: std::sync::atomic::AtomicU64,
}

impl VirtualClock {
    /// A clock at 0 ns.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves the clock to `ns`; a time earlier than now leaves it where it is (it never goes
    /// back).
    pub fn advance_to(&self, ns: u64) {
        self.now_ns
            .fetch_max(ns, std::sync::atomic::Ordering::AcqRel);
    }
}

impl CellClock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(std::sync::atomic::Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_virtual_clock_moves_only_forward_and_only_when_told() {
        let clock = VirtualClock::new();
        assert_eq!(clock.now_ns(), 0);
        std::thread::sleep(std::time::Duration::from_millis(2));
        assert_eq!(clock.now_ns(), 0, "wall time does not move it");
        clock.advance_to(4_000_000);
        clock.advance_to(1_000_000);
        assert_eq!(clock.now_ns(), 4_000_000, "it never goes back");
    }
}
