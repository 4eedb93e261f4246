//! The wrench side of a cycle: the external wrench in the tool frame from the fresh samples of
//! the robot state's cycle ([`super::cycle_window`]) and the calibrated model (gravity and
//! offset removed, the inertial wrench of the commanded motion added back), its low-pass
//! filter, and the Fmax/Mmax stop limits.
//!
//! ```text
//!  mean of the cycle's samples ─▶ − (offset + load gravity at this pose) + inertial feed-forward
//!     ─▶ tool frame ─▶ force limits (latch) ─▶ low-pass ─▶ (guiding) dead band ─▶ follow law
//! ```
//! The inertial feed-forward is computed from the commanded motion (and what the robot executed
//! of it, [`super::holdon`]) and the calibrated model only, never from the measured wrench: the
//! limits see the measurement minus that feed-forward, nothing else. What it misses on a plant
//! unlike the one assumed is kept small by bounding the guiding motion itself
//! ([`Controller::update_motion_limits`]), not by correcting the measurement.

use super::controller::{Controller, Mode};
use super::snapshot::StopCause;
use featherlift_core::follow::{CarriedInertia, GuidingUncertainty, MotionLimits, guiding_limits};
use featherlift_core::{Twist, Wrench};
use nalgebra::Isometry3;

/// One cycle of commanded motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CommandedMotion {
    pub(crate) twist: Twist,
    pub(crate) accel: Twist,
}

/// The commanded motion of the last cycles (newest last).
pub(crate) type MotionHistory = super::ring::Ring<CommandedMotion, MOTION_HISTORY>;

/// Cycles of commanded motion kept for the inertial compensation's delay.
pub(crate) const MOTION_HISTORY: usize = 32;

impl Controller {
    pub(crate) fn estimate_wrench(&mut self) {
        let paired = self.sensor.window.close();
        if paired.is_some() && self.sensor.window.last_count() == 0 {
            self.counters.sensor_empty_windows += 1;
        }
        let fresh = paired.filter(|_| self.sensor_fresh);
        self.estimates.raw_in_sensor = self.sensor.newest.map(|s| s.wrench_in_sensor);
        let (Some(sample), Some(tool), Some(model)) = (
            fresh,
            self.measured_tool,
            self.book.model(&self.down_in_base, &self.sensor_from_tool),
        ) else {
            self.estimates.external_in_sensor = None;
            self.estimates.external_in_tool = None;
            self.estimates.filtered_in_tool = None;
            self.lowpass.reset();
            return;
        };
        // How long ago the window's newest sample was taken: received that long ago, taken the
        // sensor link's latency before it ([`super::cycle_window`]).
        let age_s = self.now_ns.saturating_sub(sample.timestamp_ns) as f64 * 1e-9
            + self.supervision.sensor_latency_s;
        let inertial = self.inertial_wrench_in_sensor(&model, &tool)
            + self.held_cycles_in_sensor(&model, &tool, age_s);
        let external_in_sensor = featherlift_core::external::external_wrench_in_sensor(
            &model,
            &tool,
            &sample.wrench_in_sensor,
            &inertial,
        );
        let external_in_tool = external_in_sensor.transformed(&self.sensor_from_tool.inverse());
        self.estimates.external_in_sensor = Some(external_in_sensor);
        self.estimates.external_in_tool = Some(external_in_tool);
        self.estimates.filtered_in_tool = self.lowpass.update(&external_in_tool, self.cycle_s).ok();
    }

    /// The wrench that accelerates the load with the commanded motion (so that a 100 kg part
    /// does not push back on the hand): the calibrated mass at its centre of mass, plus the
    /// rotational inertia the server declared for the mounted loads (none by default).
    fn inertial_wrench_in_sensor(
        &self,
        model: &featherlift_core::CompensationModel,
        tool: &Isometry3<f64>,
    ) -> Wrench {
        // A controlled stop ([`super::braking`]) ignores the wrench, so there is no admittance
        // loop to ring: its whole inertial wrench is removed, as the servo gives the motion
        // ([`super::servo`]). Otherwise 20 % of 118 kg x 0.5 m/s² adds to a hand still pushing,
        // and a push near the speed limit (near Fmax) trips Fmax.
        if let Some((twist, accel)) = self.servo.stopping() {
            let d = self.load_inertial_wrench_in_sensor(model, tool, &accel, &twist.angular);
            return if d.is_finite() { d } else { Wrench::ZERO };
        }
        // The arm executes a command some cycles after it leaves (servo lag, interpolation,
        // sensor latency): compensate with the motion commanded the middle of the lag range ago.
        // What that misses is bounded by the guiding limits ([`Self::update_motion_limits`]).
        let CommandedMotion { twist, accel } = self.feed_forward_motion();
        if twist.is_zero() && accel.is_zero() {
            return Wrench::ZERO;
        }
        let d = self.load_inertial_wrench_in_sensor(model, tool, &accel, &twist.angular);
        if d.is_finite() { d } else { Wrench::ZERO }
    }

    /// The commanded motion the middle of the lag range ago (between two cycles, interpolated).
    pub(crate) fn feed_forward_motion(&self) -> CommandedMotion {
        let s = &self.supervision;
        let cycles = 0.5 * (s.guiding_lag_min_s + s.guiding_lag_max_s) / self.cycle_s;
        let whole = cycles.floor().max(0.0) as usize;
        let part = (cycles - whole as f64).clamp(0.0, 1.0);
        let (a, b) = (
            self.motion_history.delayed(whole),
            self.motion_history.delayed(whole + 1),
        );
        CommandedMotion {
            twist: Twist::new(
                a.twist.linear.lerp(&b.twist.linear, part),
                a.twist.angular.lerp(&b.twist.angular, part),
            ),
            accel: Twist::new(
                a.accel.linear.lerp(&b.accel.linear, part),
                a.accel.angular.lerp(&b.accel.angular, part),
            ),
        }
    }

    /// Works out this cycle's motion limits once (the motion stage and the snapshot read them):
    /// while guiding, those the carried load allows under the plant's lag range and the
    /// inertia's error ([`featherlift_core::follow::guiding_limits`]); otherwise (and without a
    /// valid model) the configured ones.
    pub(crate) fn update_motion_limits(&mut self) {
        self.motion_limits = self.load_motion_limits();
    }

    fn load_motion_limits(&self) -> MotionLimits {
        let configured = *self.limiter.limits();
        if !matches!(self.mode, Mode::Guiding { .. }) {
            return configured;
        }
        let Some(model) = self.book.model(&self.down_in_base, &self.sensor_from_tool) else {
            return configured;
        };
        let load = CarriedInertia {
            mass_kg: model.load.mass_kg,
            com_in_sensor_m: model.load.com_in_sensor,
            tool_in_sensor_m: self.sensor_from_tool.translation.vector,
            inertia_at_com_kg_m2: self.load_inertia_at_com_in_sensor,
        };
        let s = &self.supervision;
        let uncertainty = GuidingUncertainty {
            lag_width_s: s.guiding_lag_max_s - s.guiding_lag_min_s,
            inertia_error_fraction: s.guiding_inertia_error_fraction,
            residual_force_n: s.guiding_residual_fraction * self.thresholds.force_max_n,
            residual_torque_nm: s.guiding_residual_fraction * self.thresholds.torque_max_nm,
        };
        guiding_limits(&configured, &load, &uncertainty)
    }

    /// The wrench that gives the mounted loads (calibrated mass and centre of mass, declared
    /// rotational inertia) the tool's acceleration `accel` (base frame, at the tool) while it
    /// turns at `angular_velocity_in_base`, in sensor axes.
    fn load_inertial_wrench_in_sensor(
        &self,
        model: &featherlift_core::CompensationModel,
        tool: &Isometry3<f64>,
        accel: &Twist,
        angular_velocity_in_base: &nalgebra::Vector3<f64>,
    ) -> Wrench {
        use featherlift_core::inertial::{Motion, RigidBodyInertia};
        let base_from_sensor = model.base_from_sensor_rotation(tool);
        let tool_to_sensor_in_base =
            tool.rotation * self.sensor_from_tool.inverse().translation.vector;
        let motion = Motion::from_base(
            &base_from_sensor,
            &tool_to_sensor_in_base,
            &accel.linear,
            angular_velocity_in_base,
            &accel.angular,
        );
        let body = RigidBodyInertia {
            mass_kg: model.load.mass_kg,
            com_in_sensor: model.load.com_in_sensor,
            inertia_at_com_in_sensor: self.load_inertia_at_com_in_sensor,
        };
        body.inertial_wrench_in_sensor(&motion)
    }

    /// The inertial wrench of the load's acceleration off the command after cycles the robot
    /// held ([`super::holdon`]), at a sample `age_s` old: from the commanded twist, the robot's
    /// late-reply count and the calibrated model, never from the measurement. Zero while no
    /// held cycle's deviation lasts.
    fn held_cycles_in_sensor(
        &mut self,
        model: &featherlift_core::CompensationModel,
        tool: &Isometry3<f64>,
        age_s: f64,
    ) -> Wrench {
        if !self.held.active() {
            return Wrench::ZERO;
        }
        let lag_s = self.supervision.servo_lag_s;
        let accel = self.held.acceleration(age_s, self.cycle_s, lag_s);
        // No rotation rate: the deviation is a change of speed, linear in the acceleration.
        let d =
            self.load_inertial_wrench_in_sensor(model, tool, &accel, &nalgebra::Vector3::zeros());
        if !d.is_finite() {
            return Wrench::ZERO;
        }
        self.counters.held_cycle_feedforward_cycles += 1;
        d
    }

    /// Fmax/Mmax on the external wrench wherever the mounted loads' model is valid (while
    /// calibrating too: a re-calibration under a valid model); while calibrating, also the
    /// collision monitor on the reading ([`super::plausibility`]), which needs no model.
    pub(crate) fn check_force_limits(&mut self) {
        self.check_calibration_collision();
        let guarded = matches!(
            self.mode,
            Mode::Idle | Mode::Guiding { .. } | Mode::Verifying(_) | Mode::Calibrating(_)
        );
        let Some(external) = self
            .estimates
            .external_in_tool
            .filter(|_| guarded && self.book.valid_for_mounted())
        else {
            return;
        };
        let force_n = external.force.norm();
        let torque_nm = external.torque.norm();
        let torque_limit_nm = self.torque_limit_nm();
        if force_n > self.thresholds.force_max_n {
            self.latch(StopCause::ForceLimit {
                force_n,
                limit_n: self.thresholds.force_max_n,
            });
        } else if torque_nm > torque_limit_nm {
            self.latch(StopCause::TorqueLimit {
                torque_nm,
                limit_nm: torque_limit_nm,
            });
        }
    }

    /// Mmax, or, while the part is guided within the approach's contact gap of a mounting face
    /// (going onto its pins), the larger contact torque limit: a pin's lead-in meeting its hole
    /// first puts its force on the pins' lever (about 0.9 m on the panel), where Mmax would be
    /// a few newtons. The zone comes from the commanded pose and the collision model, never
    /// from the wrench it supervises; Fmax holds unchanged.
    fn torque_limit_nm(&self) -> f64 {
        let mmax = self.thresholds.torque_max_nm;
        let slowdown = &self.collision.approach_slowdown;
        match self.payload_face_gap {
            Some((gap_m, _)) if slowdown.in_contact_zone(gap_m) => {
                mmax.max(slowdown.contact_torque_max_nm)
            }
            _ => mmax,
        }
    }

    /// The gap from the carried payload to the nearest mounting face at the commanded pose,
    /// with the payload's lever, while guiding ([`Controller::payload_face_gap`]).
    pub(crate) fn payload_face_gap_now(&self) -> Option<(f64, f64)> {
        let (Mode::Guiding { .. }, Some(target)) = (self.mode, self.target) else {
            return None;
        };
        self.collision
            .scene
            .payload_face_gap_m(&self.carried, &target.base_from_tool)
    }
}
