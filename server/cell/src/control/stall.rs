//! A robot cycle held after a late (or lost) reply: the jolt it gives a moving load, modelled so
//! that the cell does not take it for a push.
//!
//! When a reply misses its cycle, the robot holds the last target for that cycle (HOLDON) and
//! the arm's reference stands still while the cell's command moved on; the next on-time reply
//! continues from the held target ([`super::applied`]). The position servo, a first-order lag of
//! time constant τ, decelerates the load by up to `v / τ` and then speeds it up again: with the
//! 118 kg panel at 3 mm/s that is 30 N on the sensor, at 10 mm/s 100 N, read as a push in the
//! direction of motion; the follow law answered it with more speed and Fmax latched.
//!
//! ```text
//!  state k+1: the reply to state k was late ─▶ held cycle [k, k+1], the dropped twist v_d
//!  velocity deviation ė (in units of v_d): ė' = s + (ė − s)·e^(−T/τ), s = −1 held, 0 on time
//!  acceleration deviation over the cycle: −(ė − s)/τ · e^(−t/τ)   (t in 0..T), times v_d
//!  ─▶ the accelerations of the last two cycles bound the jolt in the newest sample (sensor
//!     samples can trail the robot's state by up to a cycle on the wire)
//!  ─▶ estimation removes c · (inertial wrench of v_d per second), c in that range, the c that
//!     leaves the smallest external wrench
//! ```
//! The cell's own instant hold while the load moves (a robot gap, a stale sample, a refused
//! step: [`super::motion`]) is the same jolt without the catch-up: the command drops to zero, the
//! reference stands still, and the load, one dropped twist faster than the new command, slows
//! down with the servo (`on_command_drop`; without it, two or three robot states lost while
//! guiding the 140 kg panel at 7–21 mm/s latched Fmax at 36–50 N in the simulation, test
//! `sim_gap_hold`, and over the wire a 9.6 ms gap at 24 mm/s read as a 176 N push).
//!
//! Only the jolt's own direction, at most its modelled size, only while the deviation lasts
//! (a few τ): a real push or collision shows in full in every other direction, and along the
//! jolt beyond its size. The servo lag is `SupervisionLimits::servo_lag_s`.

use featherlift_core::Twist;

/// The jolt model of the held cycles (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct StallModel {
    /// The twist the robot did not take (base frame, at the tool), m/s and rad/s.
    dropped: Twist,
    /// The velocity deviation at the end of the last cycle, in units of `dropped`.
    deviation: f64,
    /// The acceleration deviation's range over each of the last `WINDOW` cycles, 1/s (times
    /// `dropped`), newest first.
    ranges: [(f64, f64); WINDOW],
}

/// Cycles of acceleration the newest sample may show: the held cycle is the one that just
/// ended (the simulated cell reports it after stepping it) or the one that just began (a real
/// controller, and the emulator, whose force/torque samples then trail by up to a cycle).
const WINDOW: usize = 3;

/// Below this velocity deviation (in units of the dropped twist) the jolt is over.
const OVER: f64 = 1e-3;

/// At most this many held cycles are modelled from one state (a longer stall is a gap that
/// the data watchdogs stop on).
const MAX_HELD: u64 = 8;

impl StallModel {
    /// One state arrived: the robot held `held` cycles since the last one (the late-reply count
    /// rose by that much), with `dropped` the twist it did not take. `cycle_s` and `lag_s` are
    /// the cycle and the servo lag.
    pub(crate) fn on_state(&mut self, held: u64, dropped: Twist, cycle_s: f64, lag_s: f64) {
        let held = if dropped.is_zero() {
            0
        } else {
            held.min(MAX_HELD)
        };
        if held > 0 {
            if self.active() {
                // Another held cycle: the deviation carries on along the newest dropped twist
                // (the command changes little from one cycle to the next).
                self.deviation *= norm(&self.dropped) / norm(&dropped).max(f64::MIN_POSITIVE);
            }
            self.dropped = dropped;
        } else if !self.active() {
            return;
        }
        for _ in 0..held {
            self.cycle(-1.0, cycle_s, lag_s);
        }
        if held == 0 {
            self.cycle(0.0, cycle_s, lag_s);
        }
        if self.deviation.abs() < OVER && held == 0 {
            self.deviation = 0.0;
        }
        if !self.active() {
            *self = Self::default();
        }
    }

    /// The cell dropped the command `dropped` at once (an instant hold, [`super::motion`]):
    /// from the next cycle on the robot's reference stands still while the load still moves
    /// at the old command, the same deceleration as a held cycle's but with no catch-up after
    /// it. The load's velocity off the new command (zero) is one `dropped`, plus what a jolt
    /// still under way had left.
    pub(crate) fn on_command_drop(&mut self, dropped: Twist) {
        if dropped.is_zero() || !dropped.is_finite() {
            return;
        }
        let carried = if self.active() {
            self.deviation * norm(&self.dropped) / norm(&dropped).max(f64::MIN_POSITIVE)
        } else {
            0.0
        };
        self.dropped = dropped;
        self.deviation = 1.0 + carried;
    }

    /// One cycle whose reference ran `s` dropped twists off the command (−1 held, 0 on time):
    /// ė(t) = s + (ė₀ − s)·e^(−t/τ), so the acceleration runs from −(ė₀ − s)/τ down by e^(−T/τ).
    fn cycle(&mut self, s: f64, cycle_s: f64, lag_s: f64) {
        let decay = (-cycle_s / lag_s).exp();
        let a_start = -(self.deviation - s) / lag_s;
        self.ranges.rotate_right(1);
        self.ranges[0] = (a_start.min(a_start * decay), a_start.max(a_start * decay));
        self.deviation = s + (self.deviation - s) * decay;
    }

    /// True while a held cycle's jolt lasts.
    pub(crate) fn active(&self) -> bool {
        self.deviation != 0.0 || self.ranges.iter().any(|r| *r != (0.0, 0.0))
    }

    /// The dropped twist and the acceleration range (1/s) the newest sample can hold, if a jolt
    /// lasts.
    pub(crate) fn jolt(&self) -> Option<(Twist, (f64, f64))> {
        let range = self
            .ranges
            .iter()
            .fold((0.0_f64, 0.0_f64), |(lo, hi), r| (lo.min(r.0), hi.max(r.1)));
        self.active().then_some((self.dropped, range))
    }
}

fn norm(t: &Twist) -> f64 {
    (t.linear.norm_squared() + t.angular.norm_squared()).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const T: f64 = 0.004;
    const TAU: f64 = 0.012;

    fn down(v: f64) -> Twist {
        Twist {
            linear: Vector3::new(0.0, 0.0, -v),
            angular: Vector3::zeros(),
        }
    }

    #[test]
    fn one_held_cycle_decelerates_then_speeds_up_again_and_ends() {
        let mut m = StallModel::default();
        m.on_state(0, down(0.003), T, TAU);
        assert!(!m.active(), "no jolt without a held cycle");
        m.on_state(1, down(0.003), T, TAU);
        let rho = (-T / TAU).exp();
        let (_, (lo, hi)) = m.jolt().unwrap();
        // Over the held cycle: −1/τ at its start, −ρ/τ at its end; the cycles before: none.
        assert!((lo + 1.0 / TAU).abs() < 1e-9 && hi == 0.0, "{lo} {hi}");
        assert!((m.deviation + (1.0 - rho)).abs() < 1e-12);
        m.on_state(0, down(0.003), T, TAU);
        let (_, (lo, hi)) = m.jolt().unwrap();
        // The catch-up: +(1 − ρ)/τ, and the held cycle's deceleration still in the window.
        assert!((hi - (1.0 - rho) / TAU).abs() < 1e-9, "{hi}");
        assert!((lo + 1.0 / TAU).abs() < 1e-9, "{lo}");
        let mut cycles = 0;
        while m.active() {
            m.on_state(0, down(0.003), T, TAU);
            cycles += 1;
            assert!(cycles < 100, "the jolt never ends");
        }
        // ρ^n (1 − ρ) < 1e-3 after 18 cycles, and the window empties 2 cycles later (80 ms).
        assert!((18..=22).contains(&cycles), "{cycles} cycles");
        assert_eq!(m, StallModel::default());
    }

    #[test]
    fn an_instant_hold_decelerates_the_load_with_the_servo_and_ends() {
        let mut m = StallModel::default();
        m.on_command_drop(down(0.024));
        // The next state: the reference stood still over the cycle, the load slowed from the
        // dropped speed by (1 − ρ).
        m.on_state(0, Twist::ZERO, T, TAU);
        let rho = (-T / TAU).exp();
        let (dropped, (lo, hi)) = m.jolt().unwrap();
        assert_eq!(dropped, down(0.024));
        assert!((lo + 1.0 / TAU).abs() < 1e-9 && hi == 0.0, "{lo} {hi}");
        assert!((m.deviation - rho).abs() < 1e-12, "{}", m.deviation);
        // No catch-up: the acceleration stays a deceleration until the jolt ends.
        let mut cycles = 0;
        while m.active() {
            let (_, (_, hi)) = m.jolt().unwrap();
            assert!(hi <= 0.0, "a catch-up after a hold: {hi}");
            m.on_state(0, Twist::ZERO, T, TAU);
            cycles += 1;
            assert!(cycles < 100, "the jolt never ends");
        }
        assert!((18..=24).contains(&cycles), "{cycles} cycles");
    }

    #[test]
    fn a_hold_after_held_cycles_carries_their_deviation_on() {
        let mut m = StallModel::default();
        m.on_state(2, down(0.02), T, TAU);
        let held = m.deviation;
        assert!(held < 0.0);
        m.on_command_drop(down(0.02));
        assert!((m.deviation - (1.0 + held)).abs() < 1e-12);
        let mut still = StallModel::default();
        still.on_command_drop(Twist::ZERO);
        assert!(!still.active(), "no motion dropped, no jolt");
    }

    #[test]
    fn a_held_cycle_at_standstill_is_no_jolt() {
        let mut m = StallModel::default();
        m.on_state(1, Twist::ZERO, T, TAU);
        assert!(!m.active());
        assert_eq!(m, StallModel::default());
    }
}
