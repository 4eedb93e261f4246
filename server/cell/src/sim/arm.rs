//! The simulated arm's axes. Like the robot's interpolator, each new joint target is reached by a
//! linear ramp over one robot cycle (a staircase of targets becomes a smooth reference), after a
//! transport delay of whole cycles; each axis follows that reference like a position-controlled
//! servo ([`ServoResponse`]: first-order lag or second-order), limited by the axis's speed and
//! acceleration (and braking early enough not to overshoot). Stepped at the sensor rate by the
//! engine.

use super::config::{MAX_DELAY_CYCLES, ServoPlant, ServoResponse};
use featherlift_core::JointPositions;
use featherlift_core::kinematics::RobotModel;

/// Targets waiting out the servo's transport delay, oldest first.
#[derive(Debug, Clone)]
struct DelayLine {
    pending: [JointPositions; MAX_DELAY_CYCLES as usize],
    len: usize,
    delay: usize,
}

impl DelayLine {
    fn new(delay_cycles: u32) -> Self {
        Self {
            pending: [[0.0; 6]; MAX_DELAY_CYCLES as usize],
            len: 0,
            delay: (delay_cycles.min(MAX_DELAY_CYCLES)) as usize,
        }
    }

    /// Takes `target` in; returns the target due now (`None` while the line fills).
    fn push(&mut self, target: JointPositions) -> Option<JointPositions> {
        if self.delay == 0 {
            return Some(target);
        }
        if self.len < self.delay {
            self.pending[self.len] = target;
            self.len += 1;
            return None;
        }
        let due = self.pending[0];
        self.pending.copy_within(1..self.delay, 0);
        self.pending[self.delay - 1] = target;
        Some(due)
    }

    fn clear(&mut self) {
        self.len = 0;
    }
}

/// Joint positions and velocities of the arm, and what it is following.
#[derive(Debug, Clone)]
pub(crate) struct ArmAxes {
    pub q: JointPositions,
    pub qd: JointPositions,
    pub target: JointPositions,
    /// The interpolator's ramp: from `ramp_from` to `target` over `cycle_s`.
    ramp_from: JointPositions,
    ramp_elapsed_s: f64,
    cycle_s: f64,
    max_speed: [f64; 6],
    max_accel: [f64; 6],
    min: [f64; 6],
    max: [f64; 6],
    response: ServoResponse,
    delay: DelayLine,
}

impl ArmAxes {
    pub fn new(
        model: &RobotModel,
        initial: JointPositions,
        servo: ServoPlant,
        cycle_s: f64,
    ) -> Self {
        Self {
            q: initial,
            qd: [0.0; 6],
            target: initial,
            ramp_from: initial,
            ramp_elapsed_s: 0.0,
            cycle_s,
            max_speed: std::array::from_fn(|i| model.joints[i].max_speed_rad_per_s),
            max_accel: std::array::from_fn(|i| model.joints[i].max_accel_rad_per_s2),
            min: std::array::from_fn(|i| model.joints[i].min_rad),
            max: std::array::from_fn(|i| model.joints[i].max_rad),
            response: servo.response,
            delay: DelayLine::new(servo.delay_cycles),
        }
    }

    /// Takes a new target, clamped into the limits; the interpolator starts on it after the
    /// servo's transport delay. Returns true when clamping was needed.
    pub fn set_target(&mut self, target: &JointPositions) -> bool {
        let mut clamped = false;
        let limited: JointPositions = std::array::from_fn(|i| {
            let c = target[i].clamp(self.min[i], self.max[i]);
            clamped |= c != target[i];
            c
        });
        if let Some(due) = self.delay.push(limited) {
            self.ramp_from = self.reference();
            self.ramp_elapsed_s = 0.0;
            self.target = due;
        }
        clamped
    }

    /// Holds the current position (the target becomes where the axes are now; targets still in
    /// the delay line are dropped).
    pub fn hold(&mut self) {
        self.target = self.q;
        self.ramp_from = self.q;
        self.delay.clear();
    }

    /// The interpolated reference now.
    fn reference(&self) -> JointPositions {
        let s = (self.ramp_elapsed_s / self.cycle_s).min(1.0);
        std::array::from_fn(|i| self.ramp_from[i] + (self.target[i] - self.ramp_from[i]) * s)
    }

    /// Advances the axes by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        self.ramp_elapsed_s += dt;
        let reference = self.reference();
        let ramping = self.ramp_elapsed_s <= self.cycle_s * (1.0 + 1e-9);
        for (i, r) in reference.iter().enumerate() {
            let error = r - self.q[i];
            // While the reference moves (a streamed target), follow it; once it stands still,
            // stay slow enough to brake to a stop at it with the acceleration limit.
            let ramp_speed = if ramping {
                ((self.target[i] - self.ramp_from[i]) / self.cycle_s).abs()
            } else {
                0.0
            };
            let braking = (2.0 * self.max_accel[i] * (self.target[i] - self.q[i]).abs()).sqrt();
            let speed_cap = if ramp_speed > 0.0 {
                self.max_speed[i]
            } else {
                self.max_speed[i].min(braking)
            };
            let dv = match self.response {
                // First-order lag towards the reference, within the caps.
                ServoResponse::FirstOrder { lag_s } => {
                    (error / lag_s).clamp(-speed_cap, speed_cap) - self.qd[i]
                }
                ServoResponse::SecondOrder {
                    natural_hz,
                    damping,
                } => {
                    let w = std::f64::consts::TAU * natural_hz;
                    let accel = w * w * error - 2.0 * damping * w * self.qd[i];
                    let capped = (self.qd[i] + accel * dt).clamp(-speed_cap, speed_cap);
                    capped - self.qd[i]
                }
            };
            let dv = dv.clamp(-self.max_accel[i] * dt, self.max_accel[i] * dt);
            self.qd[i] += dv;
            self.q[i] += self.qd[i] * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        crate::sim::files::robot_model_from_toml_str(include_str!(
            "../../../../config/robots/kr300_r2500_ultra.toml"
        ))
        .unwrap()
    }

    #[test]
    fn respects_speed_and_acceleration_limits_and_settles() {
        let m = model();
        let start = crate::sim::config::DEFAULT_INITIAL_JOINTS_RAD;
        let mut arm = ArmAxes::new(&m, start, ServoPlant::first_order(0.012), 0.004);
        let mut target = start;
        target[0] += 3.0;
        target[5] -= 2.0;
        arm.set_target(&target);
        let dt = 1.0 / 7000.0;
        let mut prev = arm.qd;
        let mut peak_speed = [0.0f64; 6];
        for _ in 0..7000 * 6 {
            arm.step(dt);
            for i in 0..6 {
                assert!(arm.qd[i].abs() <= m.joints[i].max_speed_rad_per_s + 1e-12);
                assert!(
                    (arm.qd[i] - prev[i]).abs() <= m.joints[i].max_accel_rad_per_s2 * dt + 1e-12
                );
                peak_speed[i] = peak_speed[i].max(arm.qd[i].abs());
            }
            prev = arm.qd;
        }
        for (i, t) in target.iter().enumerate() {
            assert!((arm.q[i] - t).abs() < 1e-6, "axis {i}: {} vs {t}", arm.q[i]);
        }
        // A1's 3 rad move reaches its top speed; the overshoot-free braking kept it in range.
        assert!(peak_speed[0] > 0.9 * m.joints[0].max_speed_rad_per_s);
    }

    #[test]
    fn a_streamed_ramp_is_followed_with_a_first_order_lag() {
        let m = model();
        let start = crate::sim::config::DEFAULT_INITIAL_JOINTS_RAD;
        let mut arm = ArmAxes::new(&m, start, ServoPlant::first_order(0.012), 0.004);
        let speed = 0.8; // rad/s, below every axis limit, reached at 0.8 rad/s² (limit 1.6)
        let mut target = start;
        for k in 0..750 {
            target[0] += speed * (k as f64 / 250.0).min(1.0) * 0.004;
            arm.set_target(&target);
            for _ in 0..28 {
                arm.step(0.004 / 28.0);
            }
        }
        // Constant speed, lagging the reference by speed * lag.
        assert!((arm.qd[0] - speed).abs() < 1e-6, "speed {}", arm.qd[0]);
        let lag = target[0] - arm.q[0];
        // (to within one sensor sample of travel: the update uses the error before the step)
        assert!(
            (lag - speed * 0.012).abs() < speed * 0.004 / 28.0 * 1.01,
            "lag {lag}"
        );
    }

    /// Streams a ramp on A1 at `speed` rad/s for 3 s; returns (speed reached, lag behind target).
    fn follow_ramp(servo: ServoPlant, speed: f64) -> (f64, f64) {
        let m = model();
        let start = crate::sim::config::DEFAULT_INITIAL_JOINTS_RAD;
        let mut arm = ArmAxes::new(&m, start, servo, 0.004);
        let mut target = start;
        for k in 0..750 {
            target[0] += speed * (k as f64 / 250.0).min(1.0) * 0.004;
            arm.set_target(&target);
            for _ in 0..28 {
                arm.step(0.004 / 28.0);
            }
        }
        (arm.qd[0], target[0] - arm.q[0])
    }

    #[test]
    fn a_second_order_servo_trails_a_ramp_by_two_zeta_over_omega() {
        let servo = ServoPlant {
            response: ServoResponse::SecondOrder {
                natural_hz: 6.0,
                damping: 0.9,
            },
            delay_cycles: 0,
        };
        let (speed, lag) = follow_ramp(servo, 0.5);
        assert!((speed - 0.5).abs() < 1e-3, "speed {speed}");
        let expected = 0.5 * servo.ramp_lag_s();
        // The interpolator's half-cycle ramp and the sample step add under a cycle of travel.
        assert!(
            (lag - expected).abs() < 0.5 * 0.004,
            "lag {lag} vs {expected}"
        );
    }

    #[test]
    fn a_transport_delay_adds_whole_cycles_of_lag() {
        let (_, lag0) = follow_ramp(ServoPlant::first_order(0.012), 0.5);
        for delay_cycles in 1..=2 {
            let servo = ServoPlant {
                delay_cycles,
                ..ServoPlant::first_order(0.012)
            };
            let (speed, lag) = follow_ramp(servo, 0.5);
            assert!((speed - 0.5).abs() < 1e-6, "speed {speed}");
            let extra = lag - lag0;
            let expected = 0.5 * 0.004 * f64::from(delay_cycles);
            assert!(
                (extra - expected).abs() < 1e-6,
                "{delay_cycles}: {extra} vs {expected}"
            );
        }
    }

    #[test]
    fn targets_outside_limits_are_clamped() {
        let m = model();
        let mut arm = ArmAxes::new(
            &m,
            crate::sim::config::DEFAULT_INITIAL_JOINTS_RAD,
            ServoPlant::first_order(0.012),
            0.004,
        );
        let mut t = arm.q;
        t[1] = 0.5; // A2 max is -5 deg
        assert!(arm.set_target(&t));
        assert!((arm.target[1] - m.joints[1].max_rad).abs() < 1e-15);
    }
}
