//! The load's motion under a controlled stop, as the robot's position servo gives it: what the
//! inertial compensation removes while the arm brakes after the enabling ended
//! ([`super::braking`]), and for the servo's tail once the command is at rest.
//!
//! The robot reaches each new target by a linear ramp over one cycle, so the reference moves at
//! the commanded twist `c` over that cycle, and its position servo (a first-order lag of time
//! constant τ) follows it. Over one cycle of length T the load's twist `v` and acceleration `a`
//! run
//!
//! ```text
//!  v(t) = c + (v₀ − c)·e^(−t/τ)        a(t) = (c − v₀)/τ · e^(−t/τ)
//!  mean over the cycle (the samples the state is paired with, [`super::cycle_window`]):
//!  a = (c − v₀)·(1 − ρ)/T,  v ← c + (v₀ − c)·ρ,  ρ = e^(−T/τ)
//! ```
//!
//! At a steady deceleration the mean is the commanded deceleration; the servo's tail after the
//! command reaches rest (up to 0.2 m/s² for 20 ms) would read as a push of up to 20 N on top of
//! a hand near Fmax if it were not removed. The time constant is
//! `SupervisionLimits::servo_lag_s` (as for [`super::holdon`]).

use featherlift_core::Twist;

/// The modelled twist and acceleration of the load (base frame, at the tool).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ServoModel {
    twist: Twist,
    accel: Twist,
    /// A controlled stop's command was the last executed, or its tail still settles.
    after_stop: bool,
}

/// Below this modelled speed (m/s, rad/s) the servo's tail is over.
const SETTLED: f64 = 1e-5;

impl ServoModel {
    /// The robot executed `commanded` over the last cycle (a controlled stop's when `braking`).
    pub(crate) fn on_cycle(&mut self, commanded: Twist, braking: bool, cycle_s: f64, lag_s: f64) {
        let rho = (-cycle_s / lag_s).exp();
        let gap = Twist::new(
            commanded.linear - self.twist.linear,
            commanded.angular - self.twist.angular,
        );
        self.accel = gap * ((1.0 - rho) / cycle_s);
        self.twist = Twist::new(
            commanded.linear - gap.linear * rho,
            commanded.angular - gap.angular * rho,
        );
        let settled = self.twist.linear.norm() < SETTLED && self.twist.angular.norm() < SETTLED;
        self.after_stop = braking || (self.after_stop && commanded.is_zero() && !settled);
        if !self.twist.is_finite() || !self.accel.is_finite() {
            *self = Self::default();
        }
    }

    /// The load's twist and acceleration at the newest sample while a controlled stop (or its
    /// tail) governs the motion; None otherwise.
    pub(crate) fn stopping(&self) -> Option<(Twist, Twist)> {
        self.after_stop.then_some((self.twist, self.accel))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const T: f64 = 0.004;
    const TAU: f64 = 0.012;

    fn x(v: f64) -> Twist {
        Twist::new(Vector3::new(v, 0.0, 0.0), Vector3::zeros())
    }

    #[test]
    fn a_steady_deceleration_shows_as_the_servo_samples_it_then_the_tail_ends() {
        let mut m = ServoModel::default();
        // Cruise at 0.2 m/s until the servo caught up.
        for _ in 0..100 {
            m.on_cycle(x(0.2), false, T, TAU);
        }
        assert!(m.stopping().is_none(), "no stop yet");
        // Brake at 0.5 m/s² for 0.3 s.
        let mut v = 0.2;
        for _ in 0..75 {
            v -= 0.5 * T;
            m.on_cycle(x(v), true, T, TAU);
        }
        let (_, a) = m.stopping().unwrap();
        assert!((a.linear.x + 0.5).abs() < 1e-9, "the cycle's mean: {a:?}");
        // At rest: the tail decelerates on, then ends.
        m.on_cycle(Twist::ZERO, false, T, TAU);
        let (twist, a) = m.stopping().expect("the tail");
        assert!(twist.linear.x > 0.0 && a.linear.x < 0.0);
        let mut cycles = 0;
        while m.stopping().is_some() {
            m.on_cycle(Twist::ZERO, false, T, TAU);
            cycles += 1;
            assert!(cycles < 100, "the tail never ends");
        }
        // 0.0055 m/s (lag of 0.5 m/s² over τ + T) decays below 1e-5 in ~19 cycles.
        assert!((15..=25).contains(&cycles), "{cycles} cycles");
    }

    #[test]
    fn motion_commanded_after_a_stop_ends_the_model_at_once() {
        let mut m = ServoModel::default();
        m.on_cycle(x(0.01), true, T, TAU);
        m.on_cycle(x(0.002), false, T, TAU);
        assert!(m.stopping().is_none());
        m.on_cycle(
            Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()),
            true,
            T,
            TAU,
        );
        assert_eq!(m, ServoModel::default(), "a NaN resets the model");
    }
}
