//! The controlled stop (stop category 1, HG-6) when a motion condition ends while the arm moves:
//! the enabling (released or lapsed), or the data (a robot state beyond the hold gap, a stale
//! sample, a refused step). The commanded twist ramps to zero within the
//! acceleration and jerk limits instead of jumping to zero in one cycle (which a 140 kg load
//! reads as a large external force).
//!
//! ```text
//!  a condition lost, no holding latch, limiter moving ─▶ ControlledStop::from_limiter
//!     each cycle: step ─▶ braking twist ─▶ motion stage step checks ─▶ commit, or hold at once
//!     speed 0 ─▶ hold (limiter reset), the stop is over
//! ```
//! Rules, per channel (linear, angular), each a speed along the direction it had when the stop
//! began:
//! - the acceleration changes at most by the jerk limit per cycle, up to the acceleration limit
//!   (as in following): an acceleration under way (`a0` along the motion) ramps out first, so
//!   the speed may still rise by at most `a0²/2j` during the first `a0/j` (2.5 mm/s and 20 ms
//!   from 0.1 m/s²). Dropping it at once instead makes the estimate of a 140 kg load jump by
//!   `0.8 m a0` (the compensation's delay does not match the arm's response): with the ringing
//!   of guiding at 15 N (±0.2 m/s²) that reads as 33 N and trips Fmax;
//! - from then on the speed never increases: the deceleration rises to the acceleration limit
//!   and falls again as `sqrt(2 j v)`, reaching zero together with the speed, never reversing;
//! - the part of the acceleration across the motion is dropped at the start (each channel keeps
//!   its direction);
//! - it ends at standstill within `(v + a0²/2j)/a + a/j + a0/j` plus a few cycles.
//!
//! A stop in progress always completes to standstill (HG-6: a stop cannot be interrupted): a
//! fresh press of the enabling during the stop is accepted, but motion starts again only from
//! rest, after the stop has ended. A sequence ended by command during the stop (Idle, e.g.
//! `StopGuiding`) does not interrupt it either, nor does stale data (the stop needs neither the
//! wrench nor an on-time state: it steps on from the target the robot holds at each state that
//! comes). A latched stop or fault, or a braking step the checks refuse, ends the stop with the
//! instant hold.

use featherlift_core::Twist;
use featherlift_core::follow::{ChannelLimits, TwistLimiter};
use nalgebra::Vector3;

/// One channel of the stop: a speed along a fixed direction and its deceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BrakeChannel {
    direction: Vector3<f64>,
    speed: f64,
    decel: f64,
}

impl BrakeChannel {
    fn new(velocity: &Vector3<f64>, accel: &Vector3<f64>) -> Self {
        let speed = velocity.norm();
        if !(speed.is_finite() && speed > 0.0) {
            return Self::at_rest();
        }
        let direction = velocity / speed;
        // Negative while the speed was still rising: ramps through zero at the jerk limit.
        let decel = -accel.dot(&direction);
        Self {
            direction,
            speed,
            decel: if decel.is_finite() { decel } else { 0.0 },
        }
    }

    fn at_rest() -> Self {
        Self {
            direction: Vector3::zeros(),
            speed: 0.0,
            decel: 0.0,
        }
    }

    fn step(&mut self, limits: &ChannelLimits, dt_s: f64) {
        if self.speed <= 0.0 {
            self.decel = 0.0;
            return;
        }
        let (accel_max, jerk_max) = (limits.accel_max.max(0.0), limits.jerk_max.max(0.0));
        // The deceleration that can still be ramped back to zero by the time the speed is zero.
        let wanted = accel_max.min((2.0 * jerk_max * self.speed).sqrt());
        let change = (wanted - self.decel).clamp(-jerk_max * dt_s, jerk_max * dt_s);
        self.decel = (self.decel + change).clamp(-accel_max, accel_max);
        // The tail: with a deceleration that can no longer drop in time, stop on this cycle.
        self.speed = (self.speed - self.decel * dt_s).clamp(0.0, limits.speed_max);
        if self.speed <= 0.0 {
            self.decel = 0.0;
        }
    }

    fn velocity(&self) -> Vector3<f64> {
        self.direction * self.speed
    }

    fn acceleration(&self) -> Vector3<f64> {
        -self.direction * self.decel
    }
}

/// What began a controlled stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StopTrigger {
    /// The enabling ended (released or lapsed), every other condition held.
    Enabling,
    /// Robot or sensor data failed (a state beyond the hold gap, a stale sample) or a step the
    /// checks refused.
    Data,
}

/// A controlled stop in progress (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ControlledStop {
    linear: BrakeChannel,
    angular: BrakeChannel,
    /// Cycles since the stop began.
    pub(crate) cycles: u32,
    pub(crate) trigger: StopTrigger,
}

impl ControlledStop {
    /// A stop from the limiter's present twist and acceleration.
    pub(crate) fn from_limiter(limiter: &TwistLimiter, trigger: StopTrigger) -> Self {
        let (twist, accel) = (limiter.twist(), limiter.acceleration());
        Self {
            linear: BrakeChannel::new(&twist.linear, &accel.linear),
            angular: BrakeChannel::new(&twist.angular, &accel.angular),
            cycles: 0,
            trigger,
        }
    }

    /// The braking twist one cycle (`dt_s`) later, within `limiter`'s limits.
    pub(crate) fn step(&mut self, limiter: &TwistLimiter, dt_s: f64) -> Twist {
        let limits = limiter.limits();
        self.linear.step(&limits.linear, dt_s);
        self.angular.step(&limits.angular, dt_s);
        self.cycles = self.cycles.saturating_add(1);
        self.twist()
    }

    /// The twist now.
    pub(crate) fn twist(&self) -> Twist {
        Twist::new(self.linear.velocity(), self.angular.velocity())
    }

    /// The commanded acceleration now (for the inertial compensation).
    pub(crate) fn acceleration(&self) -> Twist {
        Twist::new(self.linear.acceleration(), self.angular.acceleration())
    }

    /// Both channels are at rest.
    pub(crate) fn at_rest(&self) -> bool {
        self.linear.speed <= 0.0 && self.angular.speed <= 0.0
    }
}

/// The longest a controlled stop from the limiter's present state may take, s: per channel,
/// with `a0` the acceleration along the motion (speeding up), the ramp-out `a0/j` plus the
/// trapezoidal jerk-limited stop `v'/a + a/j` from `v' = v + a0²/2j`.
#[cfg(test)]
fn stop_time_bound_s(limiter: &TwistLimiter) -> f64 {
    let (twist, accel) = (limiter.twist(), limiter.acceleration());
    let one = |v: &Vector3<f64>, a: &Vector3<f64>, l: &ChannelLimits| {
        let speed = v.norm();
        let a0 = if speed > 0.0 {
            (a.dot(v) / speed).max(0.0)
        } else {
            0.0
        };
        let (a_max, j) = (l.accel_max.max(1e-9), l.jerk_max.max(1e-9));
        a0 / j + (speed + a0 * a0 / (2.0 * j)) / a_max + a_max / j
    };
    let limits = limiter.limits();
    one(&twist.linear, &accel.linear, &limits.linear).max(one(
        &twist.angular,
        &accel.angular,
        &limits.angular,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use featherlift_core::Thresholds;
    use featherlift_core::follow::MotionLimits;

    const DT: f64 = 0.004;

    /// A stop run to rest: cycles, the largest speed above the start, the last cycle the speed
    /// rose, the largest speed step.
    struct Run {
        cycles: u32,
        rise: f64,
        last_rise_cycle: u32,
        step: f64,
    }

    fn run(limiter: &TwistLimiter) -> Run {
        let mut stop = ControlledStop::from_limiter(limiter, StopTrigger::Enabling);
        let v0 = limiter.twist().linear.norm();
        let mut previous = v0;
        let mut r = Run {
            cycles: 0,
            rise: 0.0,
            last_rise_cycle: 0,
            step: 0.0,
        };
        while !stop.at_rest() {
            let v = stop.step(limiter, DT).linear.norm();
            r.rise = r.rise.max(v - v0);
            if v > previous {
                r.last_rise_cycle = stop.cycles;
            }
            r.step = r.step.max((previous - v).abs());
            previous = v;
            assert!(stop.cycles < 10_000, "never stopped");
        }
        r.cycles = stop.cycles;
        r
    }

    fn limiter_at(target: Twist, cycles: usize) -> TwistLimiter {
        let mut limiter = TwistLimiter::new(MotionLimits::from(&Thresholds::default()));
        for _ in 0..cycles {
            limiter.update(&target, DT);
        }
        limiter
    }

    #[test]
    fn a_stop_from_full_speed_never_speeds_up_and_ends_within_the_bound() {
        let t = Thresholds::default();
        let target = Twist::new(Vector3::new(0.25, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.3));
        let limiter = limiter_at(target, 1000);
        let r = run(&limiter);
        assert!(
            r.rise <= 0.0 && r.last_rise_cycle == 0,
            "the speed rose by {}",
            r.rise
        );
        assert!(r.step <= t.linear_accel_max_m_per_s2 * DT + 1e-12);
        let bound_s = stop_time_bound_s(&limiter);
        assert!(
            f64::from(r.cycles) * DT <= bound_s + 3.0 * DT,
            "{} cycles",
            r.cycles
        );
        // Not trivially short: a jerk-limited stop from 0.25 m/s takes about 0.6 s.
        assert!(f64::from(r.cycles) * DT > 0.5, "{} cycles", r.cycles);
    }

    #[test]
    fn an_acceleration_under_way_ramps_out_then_the_speed_only_falls() {
        let t = Thresholds::default();
        // 60 ms into an acceleration from rest: accelerating at about 0.3 m/s².
        let limiter = limiter_at(
            Twist::new(Vector3::new(0.0, 0.2, 0.0), Vector3::zeros()),
            15,
        );
        let a0 = limiter.acceleration().linear.y;
        assert!(a0 > 0.2);
        let r = run(&limiter);
        let j = t.linear_jerk_max_m_per_s3;
        assert!(r.rise <= a0 * a0 / (2.0 * j) + 1e-9, "rose by {}", r.rise);
        assert!(r.rise > 0.0, "the acceleration was dropped at once");
        let ramp_out = (a0 / j / DT).ceil() as u32 + 1;
        assert!(
            r.last_rise_cycle <= ramp_out,
            "rose at cycle {}",
            r.last_rise_cycle
        );
        let bound_s = stop_time_bound_s(&limiter);
        assert!(
            f64::from(r.cycles) * DT <= bound_s + 3.0 * DT,
            "{} cycles",
            r.cycles
        );
    }

    #[test]
    fn the_deceleration_ramps_with_the_jerk_limit_and_ends_exactly_at_rest() {
        let t = Thresholds::default();
        let limiter = limiter_at(
            Twist::new(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros()),
            1000,
        );
        let mut stop = ControlledStop::from_limiter(&limiter, StopTrigger::Enabling);
        let mut previous_decel = 0.0;
        while !stop.at_rest() {
            stop.step(&limiter, DT);
            let decel = -stop.acceleration().linear.x;
            if !stop.at_rest() {
                let jerk = (decel - previous_decel).abs() / DT;
                assert!(jerk <= t.linear_jerk_max_m_per_s3 + 1e-9, "jerk {jerk}");
                assert!(decel <= t.linear_accel_max_m_per_s2 + 1e-12);
                assert!(stop.twist().linear.x > 0.0, "reversed");
            }
            previous_decel = decel;
        }
        assert_eq!(stop.twist(), Twist::ZERO);
    }
}
