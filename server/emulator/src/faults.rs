//! Fault injection shared by both emulators: a seeded, reproducible random source (ChaCha8,
//! [`fault_rng`]) and the "does this packet get hit" decisions (loss, duplicate,
//! reorder, stale), so that a test can inject faults and then compare the driver's counters with
//! what was injected.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// The emulators' fault source from `seed`: ChaCha8, so the same seed gives the same fault
/// pattern.
pub fn fault_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The draws fault injection makes, on any generator.
pub trait FaultDraws: RngExt {
    /// True with probability `percent` / 100 (never at 0 % or below, always at 100 % or above).
    fn hit(&mut self, percent: f64) -> bool {
        percent > 0.0 && self.random::<f64>() * 100.0 < percent
    }

    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        self.random::<f64>() * 2.0 - 1.0
    }
}

impl<R: RngExt + ?Sized> FaultDraws for R {}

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
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> PacketFate {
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

    fn pattern(faults: &PacketFaults, packets: usize) -> Vec<PacketFate> {
        let mut rng = fault_rng(faults.seed);
        (0..packets).map(|_| faults.draw(&mut rng)).collect()
    }

    #[test]
    fn hit_rate_matches_the_percentage() {
        let mut rng = fault_rng(7);
        let hits = (0..100_000).filter(|_| rng.hit(5.0)).count();
        assert!((4_500..5_500).contains(&hits), "{hits}");
        let mut rng = fault_rng(1);
        assert!((0..1_000).all(|_| !rng.hit(0.0) && !rng.hit(-3.0)));
        assert!((0..1_000).all(|_| rng.hit(100.0) && rng.hit(250.0)));
    }

    #[test]
    fn the_same_seed_gives_the_same_fault_pattern() {
        let faults = PacketFaults {
            loss_percent: 10.0,
            duplicate_percent: 10.0,
            reorder_percent: 10.0,
            seed: 42,
        };
        let first = pattern(&faults, 2_000);
        assert_eq!(first, pattern(&faults, 2_000));
        let other = pattern(&PacketFaults { seed: 43, ..faults }, 2_000);
        assert_ne!(first, other, "another seed, another pattern");
        let mut a = fault_rng(5);
        let mut b = fault_rng(5);
        assert!((0..1_000).all(|_| a.symmetric() == b.symmetric()));
    }

    #[test]
    fn each_fate_comes_at_its_rate_in_draw_order() {
        let faults = PacketFaults {
            loss_percent: 10.0,
            duplicate_percent: 20.0,
            reorder_percent: 5.0,
            seed: 9,
        };
        let fates = pattern(&faults, 100_000);
        let share = |fate| fates.iter().filter(|f| **f == fate).count() as f64 / 1_000.0;
        // Loss first (10 %), then reorder on the rest (5 % of 90 %), then duplicate (20 % of the
        // rest), percent of packets.
        let expected = [
            (PacketFate::Lose, 10.0),
            (PacketFate::Reorder, 4.5),
            (PacketFate::Duplicate, 17.1),
            (PacketFate::Send, 68.4),
        ];
        for (fate, percent) in expected {
            let got = share(fate);
            assert!(
                (got - percent).abs() < 0.6,
                "{fate:?}: {got} % for {percent} %"
            );
        }
        assert!(
            pattern(&PacketFaults::default(), 10_000)
                .iter()
                .all(|f| *f == PacketFate::Send)
        );
    }

    #[test]
    fn symmetric_is_uniform_in_minus_one_to_one() {
        let mut rng = fault_rng(3);
        let draws: Vec<f64> = (0..100_000).map(|_| rng.symmetric()).collect();
        assert!(draws.iter().all(|x| (-1.0..1.0).contains(x)));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        let below_half = draws.iter().filter(|x| x.abs() < 0.5).count();
        assert!((49_000..51_000).contains(&below_half), "{below_half}");
    }
}
