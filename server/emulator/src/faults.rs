//! Fault injection shared by both emulators: a seeded, reproducible random source and the
//! "does this packet get hit" decisions (loss, duplicate, reorder, stale), so that a test can
//! inject faults and then compare the driver's counters with what was injected.

use serde::Deserialize;

/// A small deterministic generator (SplitMix64): the same seed gives the same fault pattern.
#[derive(Debug, Clone)]
pub struct FaultRng {
    state: u64,
}

impl FaultRng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// True with probability `percent` / 100.
    pub fn hit(&mut self, percent: f64) -> bool {
        percent > 0.0 && self.unit() * 100.0 < percent
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        self.unit() * 2.0 - 1.0
    }
}

/// Per-packet network faults, in percent of packets (0 = off).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PacketFaults {
    /// Packets not transmitted.
    pub loss_percent: f64,
    /// Packets transmitted twice.
    pub duplicate_percent: f64,
    /// Packets swapped with the next one.
    pub reorder_percent: f64,
    /// Seed of the fault pattern.
    pub seed: u64,
}

/// What happens to one packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacketFate {
    /// Sent once.
    Send,
    /// Not sent.
    Lose,
    /// Sent twice.
    Duplicate,
    /// Held back and sent after the next packet.
    Reorder,
}

impl PacketFaults {
    /// Draws the fate of the next packet (loss first, then reorder, then duplicate).
    pub fn draw(&self, rng: &mut FaultRng) -> PacketFate {
        if rng.hit(self.loss_percent) {
            PacketFate::Lose
        } else if rng.hit(self.reorder_percent) {
            PacketFate::Reorder
        } else if rng.hit(self.duplicate_percent) {
            PacketFate::Duplicate
        } else {
            PacketFate::Send
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_rate_matches_the_percentage() {
        let mut rng = FaultRng::new(7);
        let hits = (0..100_000).filter(|_| rng.hit(5.0)).count();
        assert!((4_500..5_500).contains(&hits), "{hits}");
        assert!(!FaultRng::new(1).hit(0.0));
    }
}
