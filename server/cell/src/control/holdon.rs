//! The robot's own held cycles as a feed-forward: when a reply is late or lost, the robot keeps
//! its last target for the cycle (KUKA HOLDON) and the load, moving with the commanded twist,
//! decelerates with the position servo and then catches up. The cell does not guess that jolt
//! from the measured wrench: it reads from the next state what the robot executed (its late-reply
//! count, [`super::applied`]) and runs the executed reference through the calibrated servo model.
//!
//! ```text
//!  state: e robot cycles since the last one, h of them held, c the twist last commanded
//!  reference off the command, per cycle: 0 for the first e − h cycles, s = −c for the h held ones
//!  load twist off the command d, over a cycle:  d' = s + (d − s)·ρ,   ρ = e^(−T/τ)
//!  its acceleration at time t into the cycle:   (s − d)/τ · e^(−t/τ)
//!  its mean over the cycle:                      (s − d)·(1 − ρ)/T
//!  ─▶ the mean of the cycle the newest sample was taken in (the state is paired with the mean
//!     of its cycle's samples, [`super::cycle_window`]) ─▶ the inertial wrench of that
//!     acceleration (calibrated mass and centre of mass) is added to the feed-forward
//! ```
//! A function of the commanded twist, the robot's late-reply count, the sample's timestamp and
//! the calibrated model only, never of the measured wrench: a push or a collision during a held
//! cycle shows in full. Its size is bounded by the commanded twist: |d| ≤ |c| and the
//! acceleration by |c|/τ (118 kg at 3 mm/s: 30 N; at 10 mm/s: 100 N). The servo lag τ is
//! `SupervisionLimits::servo_lag_s`. After the held cycles the cell steps on from the target the
//! robot held (no catch-up of its own) and the deviation decays within a few τ.

use featherlift_core::Twist;

/// One modelled cycle: the load's twist off the command at its start, and the reference's
/// offset from the command over it (zero, or minus the command on a held cycle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Cycle {
    start: Twist,
    offset: Twist,
}

/// The deviation model of the held cycles (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct HeldCycles {
    /// The load's twist off the command at the end of the newest cycle (base frame, at the tool).
    deviation: Twist,
    /// The last cycles, newest first (for a sample that trails the state by up to two cycles).
    cycles: [Cycle; WINDOW],
}

/// Cycles kept for a sample older than the newest cycle.
const WINDOW: usize = 3;

/// At most this many held cycles are modelled from one state (a longer stall is a gap that the
/// data watchdogs stop on).
const MAX_HELD: u64 = 8;

/// Below this deviation (m/s, rad/s) the load runs with the command again.
const SETTLED: f64 = 1e-6;

impl HeldCycles {
    /// One state arrived `elapsed` robot cycles after the last one, of which the robot held the
    /// last `held` (the late-reply count's rise), while the cell had commanded `commanded`.
    pub(crate) fn on_state(
        &mut self,
        elapsed: u64,
        held: u64,
        commanded: Twist,
        cycle_s: f64,
        lag_s: f64,
    ) {
        let held = if commanded.is_finite() {
            held.min(MAX_HELD)
        } else {
            0
        };
        if held == 0 && !self.active() {
            return;
        }
        let elapsed = elapsed.clamp(held.max(1), MAX_HELD + 1);
        let rho = (-cycle_s / lag_s).exp();
        for k in 0..elapsed {
            let offset = if k >= elapsed - held {
                commanded * -1.0
            } else {
                Twist::ZERO
            };
            self.cycles.rotate_right(1);
            self.cycles[0] = Cycle {
                start: self.deviation,
                offset,
            };
            self.deviation = Twist::new(
                offset.linear + (self.deviation.linear - offset.linear) * rho,
                offset.angular + (self.deviation.angular - offset.angular) * rho,
            );
        }
        let settled = self.deviation.linear.norm() < SETTLED
            && self.deviation.angular.norm() < SETTLED
            && self.cycles.iter().all(|c| c.offset.is_zero());
        if settled || !self.deviation.is_finite() {
            *self = Self::default();
        }
    }

    /// True while the load runs off the command after held cycles.
    pub(crate) fn active(&self) -> bool {
        *self != Self::default()
    }

    /// The load's mean acceleration off the commanded one over the cycle in which the newest
    /// sample was taken, `age_s` before the state (base frame, at the tool); zero when no held
    /// cycle's deviation lasts or the sample is older than the cycles kept.
    pub(crate) fn acceleration(&self, age_s: f64, cycle_s: f64, lag_s: f64) -> Twist {
        if !(self.active() && age_s.is_finite() && age_s >= 0.0) {
            return Twist::ZERO;
        }
        let index = (age_s / cycle_s).floor();
        let Some(cycle) = self.cycles.get(index as usize) else {
            return Twist::ZERO;
        };
        let scale = (1.0 - (-cycle_s / lag_s).exp()) / cycle_s;
        Twist::new(
            (cycle.offset.linear - cycle.start.linear) * scale,
            (cycle.offset.angular - cycle.start.angular) * scale,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const T: f64 = 0.004;
    const TAU: f64 = 0.012;

    fn down(v: f64) -> Twist {
        Twist::new(Vector3::new(0.0, 0.0, -v), Vector3::zeros())
    }

    #[test]
    fn one_held_cycle_decelerates_the_load_then_it_catches_up_and_the_model_ends() {
        let mut m = HeldCycles::default();
        m.on_state(1, 0, down(0.003), T, TAU);
        assert!(!m.active(), "no deviation without a held cycle");
        m.on_state(1, 1, down(0.003), T, TAU);
        let rho = (-T / TAU).exp();
        // Over the held cycle the load decelerates at v·(1 − ρ)/T on the mean (its deviation
        // runs towards −c), whatever the sample's age within the cycle.
        for age_s in [0.0, T - 1e-12] {
            let a = m.acceleration(age_s, T, TAU);
            assert!(
                (a.linear.z - 0.003 * (1.0 - rho) / T).abs() < 1e-12,
                "{a:?}"
            );
        }
        // The next on-time cycle: the catch-up, the other way.
        m.on_state(1, 0, down(0.003), T, TAU);
        let a = m.acceleration(0.0, T, TAU);
        assert!(a.linear.z < 0.0, "{a:?}");
        let mut cycles = 0;
        while m.active() {
            m.on_state(1, 0, down(0.003), T, TAU);
            cycles += 1;
            assert!(cycles < 100, "the deviation never ends");
        }
        assert!((10..=40).contains(&cycles), "{cycles} cycles");
    }

    #[test]
    fn lost_states_hold_the_last_cycles_of_the_gap_only() {
        let mut m = HeldCycles::default();
        // Three cycles since the last state, the robot held the last two.
        m.on_state(3, 2, down(0.01), T, TAU);
        let rho = (-T / TAU).exp();
        let expected = -(-0.01) * (1.0 - rho * rho);
        assert!((m.deviation.linear.z - expected).abs() < 1e-12);
        // The oldest kept cycle ran with the command: no acceleration off it.
        assert_eq!(m.acceleration(2.5 * T, T, TAU), Twist::ZERO);
        assert_eq!(m.acceleration(3.5 * T, T, TAU), Twist::ZERO);
    }

    #[test]
    fn the_feed_forward_is_bounded_by_the_commanded_twist_over_the_lag() {
        let mut m = HeldCycles::default();
        let v = 0.25;
        for _ in 0..5 {
            m.on_state(2, 1, down(v), T, TAU);
            for k in 0..12 {
                let a = m.acceleration(f64::from(k) * 1e-3, T, TAU);
                assert!(a.linear.norm() <= v / TAU * (1.0 + 1e-9), "{a:?}");
            }
        }
        m.on_state(
            1,
            1,
            Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()),
            T,
            TAU,
        );
        assert!(m.deviation.is_finite());
    }

    #[test]
    fn a_held_cycle_at_standstill_is_no_deviation() {
        let mut m = HeldCycles::default();
        m.on_state(1, 1, Twist::ZERO, T, TAU);
        assert!(!m.active());
    }
}
