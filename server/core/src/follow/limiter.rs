//! Acceleration and jerk limits on the commanded twist.
//!
//! Per cycle the follow law's target twist goes in and the limited twist comes out. Linear and
//! angular parts are limited separately, each as a 3-vector (so the direction of motion is kept):
//! the speed is clamped to its maximum, the acceleration toward the target is at most `a_max`
//! and at most `sqrt(2 j_max |Δv|)` (so it can still be brought back to zero within the jerk limit
//! before the target is reached), and the acceleration changes by at most `j_max dt` per cycle.
//! A non-finite target is treated as "stop". Allocation-free.

use crate::{Thresholds, Twist};
use nalgebra::Vector3;

/// The limits of one 3-vector channel.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ChannelLimits {
    /// Largest speed (m/s or rad/s).
    pub speed_max: f64,
    /// Largest acceleration (m/s² or rad/s²).
    pub accel_max: f64,
    /// Largest jerk (m/s³ or rad/s³).
    pub jerk_max: f64,
}

/// Limits of both channels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotionLimits {
    /// Linear channel, m/s, m/s², m/s³.
    pub linear: ChannelLimits,
    /// Angular channel, rad/s, rad/s², rad/s³.
    pub angular: ChannelLimits,
}

impl From<&Thresholds> for MotionLimits {
    fn from(t: &Thresholds) -> Self {
        Self {
            linear: ChannelLimits {
                speed_max: t.linear_speed_max_m_per_s,
                accel_max: t.linear_accel_max_m_per_s2,
                jerk_max: t.linear_jerk_max_m_per_s3,
            },
            angular: ChannelLimits {
                speed_max: t.angular_speed_max_rad_per_s,
                accel_max: t.angular_accel_max_rad_per_s2,
                jerk_max: t.angular_jerk_max_rad_per_s3,
            },
        }
    }
}

fn clamp_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max && n > 0.0 { v * (max / n) } else { v }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Channel {
    velocity: Vector3<f64>,
    accel: Vector3<f64>,
}

impl Channel {
    fn step(&mut self, target: &Vector3<f64>, l: &ChannelLimits, dt: f64) -> Vector3<f64> {
        let target = if target.iter().all(|c| c.is_finite()) {
            clamp_norm(*target, l.speed_max)
        } else {
            Vector3::zeros()
        };
        let error = target - self.velocity;
        let e = error.norm();
        let accel_wanted = if e > 0.0 {
            error * (l.accel_max.min((2.0 * l.jerk_max * e).sqrt()).min(e / dt) / e)
        } else {
            Vector3::zeros()
        };
        let accel = self.accel + clamp_norm(accel_wanted - self.accel, l.jerk_max * dt);
        self.accel = clamp_norm(accel, l.accel_max);
        self.velocity = clamp_norm(self.velocity + self.accel * dt, l.speed_max);
        self.velocity
    }
}

/// A stateful limiter for the commanded twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistLimiter {
    limits: MotionLimits,
    linear: Channel,
    angular: Channel,
}

impl TwistLimiter {
    /// A limiter starting at rest.
    pub fn new(limits: MotionLimits) -> Self {
        Self {
            limits,
            linear: Channel::default(),
            angular: Channel::default(),
        }
    }

    /// The limited twist one cycle (`dt_s`) later, moving toward `target`. A non-positive or
    /// non-finite `dt_s` leaves the state as it is and returns the current twist.
    pub fn update(&mut self, target: &Twist, dt_s: f64) -> Twist {
        let limits = self.limits;
        self.update_within(target, &limits, dt_s)
    }

    /// As [`Self::update`], under `limits` for this cycle (e.g. the tighter ones a heavy load
    /// allows, [`super::guiding_limits`]). An acceleration above the new `accel_max` is clamped
    /// to it at once, so change the limits only where the acceleration is within them.
    pub fn update_within(&mut self, target: &Twist, limits: &MotionLimits, dt_s: f64) -> Twist {
        if !dt_s.is_finite() || dt_s <= 0.0 {
            return self.twist();
        }
        let linear = self.linear.step(&target.linear, &limits.linear, dt_s);
        let angular = self.angular.step(&target.angular, &limits.angular, dt_s);
        Twist::new(linear, angular)
    }

    /// The current (last commanded) twist.
    pub fn twist(&self) -> Twist {
        Twist::new(self.linear.velocity, self.angular.velocity)
    }

    /// The current acceleration (linear, angular), for the inertial compensation.
    pub fn acceleration(&self) -> Twist {
        Twist::new(self.linear.accel, self.angular.accel)
    }

    /// Back to rest (after the arm has actually stopped, e.g. a protective stop).
    pub fn reset(&mut self) {
        self.linear = Channel::default();
        self.angular = Channel::default();
    }

    /// The limits in use.
    pub fn limits(&self) -> &MotionLimits {
        &self.limits
    }
}
