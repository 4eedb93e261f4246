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
