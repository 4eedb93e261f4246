//! The whole per-cycle guiding chain in one allocation-free step, for the cell thread.
//!
//! Each cycle: sensor reading (sensor frame) + tool pose → inertial wrench of the load from the
//! chain's own last commanded acceleration (or a measured [`Motion`]) → external wrench in the tool
//! frame → [`LowPass`] → [`DeadBand`] → [`FollowLaw`] → [`TwistLimiter`] → commanded tool twist.
//!
//! The low-pass comes *after* gravity and inertial compensation on purpose: filtering the raw
//! reading would delay the (large) gravity and inertial parts while the compensation subtracts
//! them undelayed, and that mismatch feeds back into the motion (a 100 kg panel then oscillates;
//! `tests/chain.rs` shows it). The filter is linear, so filtering the difference is consistent.
//!
//! The inertial term from the *commanded* motion assumes the arm realises it. If the arm does not
//! move (stalled, or held by a protective stop of the controller), the term appears as a phantom
//! force along the commanded motion; it is bounded by `m · a_max` of the limiter (65 N for 130 kg
//! at 0.5 m/s²), above Fmax, so the chain then requests a stop rather than running away
//! (`tests/chain.rs`). Pass the measured motion when the cell has it.
//!
//! A non-finite reading or an over-limit wrench (checked before the filter, so a collision is
//! never delayed) yields a stop request and a zero target; the cell then performs its protective
//! stop and calls [`GuidingChain::reset`] once the arm is still.

use crate::external::external_wrench_in_tool;
use crate::filter::{DeadBand, DeadBandSettings, LowPass};
use crate::follow::{FollowLaw, MotionLimits, StopReason, TwistLimiter};
use crate::inertial::{Motion, RigidBodyInertia};
use crate::{CompensationModel, SettingsError, Thresholds, Twist, Wrench};
use nalgebra::Isometry3;

/// What one cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    /// The limited twist to command, tool axes (m/s, rad/s).
    pub twist_in_tool: Twist,
    /// The external wrench estimate, tool frame (for display and recording).
    pub external_in_tool: Wrench,
    /// Set when the cell must stop at once.
    pub stop: Option<StopReason>,
}

/// The state the cell keeps between cycles.
#[derive(Debug, Clone, Copy)]
pub struct GuidingChain {
    model: CompensationModel,
    body: RigidBodyInertia,
    low_pass: LowPass,
    dead_band: DeadBand,
    law: FollowLaw,
    limiter: TwistLimiter,
}

impl GuidingChain {
    /// A chain at rest for these (validated here) settings, this compensation model and this
    /// inertia of the carried load (use [`RigidBodyInertia::none`] to switch the inertial term off).
    pub fn new(
        t: &Thresholds,
        model: CompensationModel,
        body: RigidBodyInertia,
    ) -> Result<Self, SettingsError> {
        t.validate()?;
        let low_pass = LowPass::new(t.filter_cutoff_hz).map_err(|_| SettingsError::NotFinite {
            field: "filter_cutoff_hz",
            value: t.filter_cutoff_hz,
        })?;
        Ok(Self {
            model,
            body,
            low_pass,
            dead_band: DeadBand::new(DeadBandSettings::from(t)),
            law: FollowLaw::new(t),
            limiter: TwistLimiter::new(MotionLimits::from(t)),
        })
    }

    /// The sensor's motion implied by the last commanded twist and acceleration (tool axes), in
    /// sensor axes: `a_base = R (a_tool + ω × v)` at the tool origin, shifted to the sensor.
    fn commanded_motion(&self, base_from_tool: &Isometry3<f64>) -> Motion {
        let r = base_from_tool.rotation;
        let (v, a) = (self.limiter.twist(), self.limiter.acceleration());
        let linear_accel_in_base = r * (a.linear + v.angular.cross(&v.linear));
        let tool_to_sensor_in_base = r * self.model.sensor_from_tool.inverse().translation.vector;
        let base_from_sensor = self.model.base_from_sensor_rotation(base_from_tool);
        Motion::from_base(
            &base_from_sensor,
            &tool_to_sensor_in_base,
            &linear_accel_in_base,
            &(r * v.angular),
            &(r * a.angular),
        )
    }

    /// One cycle, `dt_s` after the last. `measured_motion` replaces the commanded motion in the
    /// inertial term when the cell has it (sensor axes).
    pub fn step(
        &mut self,
        base_from_tool: &Isometry3<f64>,
        wrench_in_sensor: &Wrench,
        measured_motion: Option<&Motion>,
        dt_s: f64,
    ) -> CycleOutput {
        if !wrench_in_sensor.is_finite() || !dt_s.is_finite() || dt_s <= 0.0 {
            return self.stopped(Wrench::ZERO, StopReason::NonFiniteWrench);
        }
        let motion = match measured_motion {
            Some(m) if m.is_finite() => *m,
            _ => self.commanded_motion(base_from_tool),
        };
        let inertial = self.body.inertial_wrench_in_sensor(&motion);
        let raw_external =
            external_wrench_in_tool(&self.model, base_from_tool, wrench_in_sensor, &inertial);
        // Collision protection on the unfiltered estimate: a spike above Fmax/Mmax stops at once.
        if let Some(reason) = self
            .law
            .command(&raw_external, &base_from_tool.rotation)
            .stop
        {
            return self.stopped(raw_external, reason);
        }
        let Ok(external_in_tool) = self.low_pass.update(&raw_external, dt_s) else {
            return self.stopped(raw_external, StopReason::NonFiniteWrench);
        };
        let gated = self.dead_band.update(&external_in_tool, dt_s);
        let command = self.law.command(&gated, &base_from_tool.rotation);
        if let Some(reason) = command.stop {
            return self.stopped(external_in_tool, reason);
        }
        CycleOutput {
            twist_in_tool: self.limiter.update(&command.twist_in_tool, dt_s),
            external_in_tool,
            stop: None,
        }
    }

    fn stopped(&mut self, external_in_tool: Wrench, reason: StopReason) -> CycleOutput {
        self.dead_band.reset();
        CycleOutput {
            twist_in_tool: Twist::ZERO,
            external_in_tool,
            stop: Some(reason),
        }
    }

    /// The last commanded twist (tool axes).
    pub fn twist(&self) -> Twist {
        self.limiter.twist()
    }

    /// Back to rest after a stop (the arm is still): filter, dead band and limiter forget.
    pub fn reset(&mut self) {
        self.low_pass.reset();
        self.dead_band.reset();
        self.limiter.reset();
    }

    /// Replaces the compensation model (after a new calibration).
    pub fn set_model(&mut self, model: CompensationModel, body: RigidBodyInertia) {
        self.model = model;
        self.body = body;
    }

    /// The follow law (e.g. to change axis locks).
    pub fn law_mut(&mut self) -> &mut FollowLaw {
        &mut self.law
    }
}
