//! The controller of one cell: everything the cell thread computes between reading the robot
//! and answering it. No I/O, no clock of its own (time is the robot state's timestamp), no
//! allocation after construction.
//!
//! Per cycle (`begin_cycle`, then every `on_sample`, then `handle` for queued commands, then
//! `step`):
//! ```text
//!  robot state ─▶ measured pose (FK)        sensor samples ─▶ sequence + health checks ─▶ newest
//!        └──────────────┬─────────────────────────┘
//!   supervisor: enabling, freshness, latches ─▶ external wrench (calibrated model) ─▶ force limits
//!   mode (guide / calibrate / verify / unload) ─▶ desired twist ─▶ gate (all conditions?)
//!   ─▶ accel/jerk limiter ─▶ space limits ─▶ integrate pose ─▶ IK ─▶ joint limits ─▶ JointTarget
//! ```
//! The modes, the latch and every end of a guided sequence ([`Controller::leave`], which records
//! its cause in `last_exit`) are in [`super::modes`], command-driven mode changes in
//! [`super::commands`]. The sequences (calibration, verification) are in [`super::sequences`],
//! gravity unload in [`super::unloading`], the motion stage in
//! [`super::motion`] (with the controlled stop on an enabling loss in [`super::braking`]), the
//! data and cycle-time watchdogs in [`super::timing`].

use super::api::SpawnError;
use super::applied::AppliedModel;
use super::book::CalibrationBook;
use super::braking::ControlledStop;
use super::config::{CellConfig, SpaceLimits, SupervisionLimits};
use super::estimation::{CommandedMotion, MotionHistory};
use super::events::{LimitHit, ModeExit};
use super::fitting::{self, CalibrationRecord, FitWorker};
use super::holdon::HeldCycles;
pub(crate) use super::modes::Mode;
use super::plausibility::{CalibrationGuard, DeclaredMass};
use super::sensor_stream::LossWindow;
use super::servo::ServoModel;
use super::snapshot::{
    CellMode, CellSnapshot, Counters, CycleTiming, FaultCause, FixedText, RecordSample, StopCause,
    SupervisorStatus,
};
use super::supervisor::{Conditions, EnablingGuard, Freshness};
use crate::driver::{RobotCommand, RobotState, WrenchSample};
use featherlift_core::filter::{DeadBand, DeadBandSettings, LowPass};
use featherlift_core::follow::{FollowLaw, MotionLimits, TwistLimiter};
use featherlift_core::{JointPositions, Kinematics, Thresholds, Twist, Wrench};
use nalgebra::{Isometry3, Unit, Vector3};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// At most this many robot cycles between two states are run through the servo models (a
/// longer gap is a robot-gap stop).
const MAX_MODELLED_CYCLES: u64 = 16;

/// The commanded pose: where the controller has told the robot to be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Target {
    pub(crate) joints: JointPositions,
    pub(crate) base_from_tool: Isometry3<f64>,
}

/// Wrench estimates of this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Estimates {
    pub(crate) raw_in_sensor: Option<Wrench>,
    pub(crate) external_in_sensor: Option<Wrench>,
    pub(crate) external_in_tool: Option<Wrench>,
    pub(crate) filtered_in_tool: Option<Wrench>,
    /// A slow average of the external wrench at rest (sensor frame), for drift and re-tare.
    pub(crate) rest_in_sensor: Option<Wrench>,
}

/// The sensor side of a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct SensorIntake {
    pub(crate) newest: Option<WrenchSample>,
    pub(crate) last_sequence: Option<u32>,
    /// Delivered and lost samples over the last window (FT-2 loss-rate rule).
    pub(crate) loss: LossWindow,
    /// First health fault seen since the last step (never used as data).
    pub(crate) fault: Option<StopCause>,
    /// Averaging accumulator (calibration poses): sum and count of healthy samples.
    pub(crate) averaging: Option<(Wrench, u32)>,
    /// The samples of each robot state's cycle ([`super::cycle_window`]).
    pub(crate) window: super::cycle_window::CycleWindow,
}

/// The controller (see the module doc).
pub(crate) struct Controller {
    pub(crate) kinematics: Arc<dyn Kinematics + Send + Sync>,
    pub(crate) flange_from_tool: Isometry3<f64>,
    pub(crate) sensor_from_tool: Isometry3<f64>,
    pub(crate) down_in_base: Unit<Vector3<f64>>,
    pub(crate) thresholds: Thresholds,
    pub(crate) space: SpaceLimits,
    pub(crate) collision: super::config::CollisionSettings,
    /// The boxes the arm carries now (declared with `SetCarriedShapes`, cleared by `SetLoads`).
    pub(crate) carried: featherlift_core::geometry::CarriedShapes,
    pub(crate) supervision: SupervisionLimits,
    pub(crate) freshness: Freshness,
    pub(crate) cycle_s: f64,
    pub(crate) follow: FollowLaw,
    pub(crate) limiter: TwistLimiter,
    /// This cycle's motion limits ([`Controller::update_motion_limits`]).
    pub(crate) motion_limits: MotionLimits,
    pub(crate) lowpass: LowPass,
    pub(crate) deadband: DeadBand,
    pub(crate) mode: Mode,
    pub(crate) enabling: EnablingGuard,
    pub(crate) now_ns: u64,
    pub(crate) robot: Option<RobotState>,
    pub(crate) robot_fresh: bool,
    pub(crate) robot_gap_stop: Option<StopCause>,
    /// What the robot holds (the last on-time reply), for capping each step against it.
    pub(crate) applied: AppliedModel,
    pub(crate) measured_tool: Option<Isometry3<f64>>,
    pub(crate) joint_speed_rad_per_s: f64,
    pub(crate) standstill_since_ns: Option<u64>,
    pub(crate) target: Option<Target>,
    pub(crate) sensor: SensorIntake,
    pub(crate) sensor_fresh: bool,
    pub(crate) estimates: Estimates,
    pub(crate) book: CalibrationBook,
    /// The declared masses of the mounted loads ([`super::plausibility`]).
    pub(crate) declared_mass: DeclaredMass,
    /// The collision monitor of the calibration stage in progress ([`super::plausibility`]).
    pub(crate) calibration_guard: Option<CalibrationGuard>,
    pub(crate) twist: Twist,
    /// The controlled stop in progress after the enabling ended mid-motion ([`super::braking`]).
    pub(crate) braking: Option<ControlledStop>,
    pub(crate) within_limits: bool,
    /// The reported flange pose's disagreement with the model this cycle ([`super::crosscheck`]).
    pub(crate) pose_mismatch: Option<super::crosscheck::PoseMismatch>,
    pub(crate) fastened: bool,
    pub(crate) motion_history: MotionHistory,
    /// The load's motion off the command after cycles the robot held ([`super::holdon`]).
    pub(crate) held: HeldCycles,
    /// The load's motion under a controlled stop, as the servo gives it ([`super::servo`]).
    pub(crate) servo: ServoModel,
    /// Rotational inertia of fixture + payload about their centre of mass, sensor axes.
    pub(crate) load_inertia_at_com_in_sensor: nalgebra::Matrix3<f64>,
    pub(crate) last_stop: Option<StopCause>,
    /// How the last guided sequence ended (see [`Controller::leave`]).
    pub(crate) last_exit: Option<ModeExit>,
    /// The space limit that braked or blocked motion this cycle.
    /// The approach slow-down's speed cap of this cycle, m/s (None: not near a mounting face
    /// while guiding, or no motion wished).
    /// This cycle's gap from the carried payload to the nearest mounting face and the
    /// payload's lever, m (None: not guiding, or no payload or mounting face), computed once
    /// for the contact torque limit and the approach slow-down.
    pub(crate) payload_face_gap: Option<(f64, f64)>,
    pub(crate) approach_cap_m_per_s: Option<f64>,
    pub(crate) motion_limit: Option<LimitHit>,
    /// Joint rates of the last committed step, rad/s (zero when holding).
    pub(crate) joint_rate_rad_per_s: JointPositions,
    /// Consecutive cycles over the compute budget.
    pub(crate) late_streak: u32,
    pub(crate) compute_budget_us: f64,
    pub(crate) overrun_stop_cycles: u32,
    /// A sequence this far behind the last one is a sensor restart.
    pub(crate) sensor_restart_backstep: u32,
    pub(crate) counters: Counters,
    pub(crate) timing: CycleTiming,
    pub(crate) fit: FitWorker,
    /// When a finished fit is taken: as it comes (live), or at the recorded cycle (replay).
    pub(crate) fit_gate: FitGate,
    /// This step took a finished fit (for the tape).
    pub(crate) fit_taken: bool,
    pub(crate) calibration_failure: Option<FixedText>,
    pub(crate) record: Arc<Mutex<Option<CalibrationRecord>>>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("mode", &self.mode())
            .finish_non_exhaustive()
    }
}

/// When the controller takes a finished calibration fit (it runs on a worker thread).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FitGate {
    /// In the first step after it finished.
    Live,
    /// Only in a step where the recording took one, waiting for it there.
    Replay {
        /// This step takes one.
        take: bool,
    },
}

/// How long a replay waits for the worker's fit in a step where the recording took one.
const FIT_REPLAY_WAIT: Duration = Duration::from_secs(30);

impl Controller {
    pub(crate) fn new(config: &CellConfig, cycle: Duration) -> Result<Self, SpawnError> {
        config.thresholds.validate()?;
        let cycle_s = cycle.as_secs_f64();
        if !(cycle_s > 0.0 && cycle_s <= 0.1) {
            return Err(SpawnError::InvalidConfig {
                field: "robot cycle",
                reason: format!("{cycle_s} s is not in (0, 0.1]"),
            });
        }
        let budget = config.timing.compute_budget_fraction;
        if !(budget > 0.0 && budget <= 1.0) {
            return Err(SpawnError::InvalidConfig {
                field: "timing.compute_budget_fraction",
                reason: format!("{budget} is not in (0, 1]"),
            });
        }
        super::sensor_stream::validate_loss_rule(&config.timing)?;
        let pose_timeout_s = config.supervision.calibration_pose_timeout_s;
        if !(pose_timeout_s > 0.0 && pose_timeout_s.is_finite()) {
            return Err(SpawnError::InvalidConfig {
                field: "supervision.calibration_pose_timeout_s",
                reason: format!("{pose_timeout_s} s is not a finite positive time"),
            });
        }
        let bound_n = config.supervision.uncalibrated_offset_bound_n;
        if !(bound_n >= 0.0 && bound_n.is_finite()) {
            return Err(SpawnError::InvalidConfig {
                field: "supervision.uncalibrated_offset_bound_n",
                reason: format!("{bound_n} N is not a finite force >= 0"),
            });
        }
        let lag_s = config.supervision.servo_lag_s;
        if !(lag_s > 0.0 && lag_s < 1.0) {
            return Err(SpawnError::InvalidConfig {
                field: "supervision.servo_lag_s",
                reason: format!("{lag_s} s is not in (0, 1)"),
            });
        }
        config.supervision.validate_guiding(cycle_s)?;
        let down_in_base = Unit::try_new(config.gravity_direction_in_base, 1e-6).ok_or(
            SpawnError::InvalidConfig {
                field: "gravity_direction_in_base",
                reason: "must be a finite non-zero vector".into(),
            },
        )?;
        let lowpass = LowPass::new(config.thresholds.filter_cutoff_hz).map_err(|e| {
            SpawnError::InvalidConfig {
                field: "filter_cutoff_hz",
                reason: e.to_string(),
            }
        })?;
        let record = Arc::new(Mutex::new(None));
        let fit = fitting::start(record.clone())?;
        let cycle_ns = cycle.as_nanos() as u64;
        Ok(Self {
            kinematics: config.kinematics.clone(),
            flange_from_tool: config.flange_from_sensor * config.sensor_from_tool,
            sensor_from_tool: config.sensor_from_tool,
            down_in_base,
            thresholds: config.thresholds,
            space: config.space,
            collision: config.collision.clone(),
            carried: featherlift_core::geometry::CarriedShapes::EMPTY,
            supervision: config.supervision,
            freshness: Freshness::new(&config.timing, cycle_ns),
            cycle_s,
            follow: FollowLaw::new(&config.thresholds),
            limiter: TwistLimiter::new(MotionLimits::from(&config.thresholds)),
            motion_limits: MotionLimits::from(&config.thresholds),
            lowpass,
            deadband: DeadBand::new(DeadBandSettings::from(&config.thresholds)),
            mode: Mode::Disconnected,
            enabling: EnablingGuard::new(&config.timing),
            now_ns: 0,
            robot: None,
            robot_fresh: false,
            robot_gap_stop: None,
            applied: AppliedModel::default(),
            measured_tool: None,
            joint_speed_rad_per_s: 0.0,
            standstill_since_ns: None,
            target: None,
            sensor: SensorIntake {
                loss: LossWindow::new(&config.timing),
                ..SensorIntake::default()
            },
            sensor_fresh: false,
            estimates: Estimates::default(),
            book: CalibrationBook::default(),
            declared_mass: DeclaredMass::default(),
            calibration_guard: None,
            twist: Twist::ZERO,
            braking: None,
            within_limits: true,
            pose_mismatch: None,
            fastened: false,
            motion_history: MotionHistory::default(),
            servo: ServoModel::default(),
            held: HeldCycles::default(),
            load_inertia_at_com_in_sensor: nalgebra::Matrix3::zeros(),
            last_stop: None,
            last_exit: None,
            motion_limit: None,
            approach_cap_m_per_s: None,
            payload_face_gap: None,
            joint_rate_rad_per_s: [0.0; 6],
            late_streak: 0,
            compute_budget_us: cycle_s * 1e6 * config.timing.compute_budget_fraction,
            overrun_stop_cycles: config.timing.overrun_stop_cycles,
            sensor_restart_backstep: config.timing.sensor_restart_backstep,
            counters: Counters::default(),
            timing: CycleTiming::default(),
            fit,
            fit_gate: FitGate::Live,
            fit_taken: false,
            calibration_failure: None,
            record,
        })
    }

    pub(crate) fn calibration_record(&self) -> Arc<Mutex<Option<CalibrationRecord>>> {
        self.record.clone()
    }

    pub(crate) fn mode(&self) -> CellMode {
        super::view::cell_mode(&self.mode)
    }

    /// A robot state arrived: time, freshness of the robot link, measured pose.
    pub(crate) fn begin_cycle(&mut self, state: &RobotState) {
        let gap_ns = self
            .robot
            .map(|prev| state.timestamp_ns.saturating_sub(prev.timestamp_ns));
        self.now_ns = state.timestamp_ns.max(self.now_ns);
        self.sensor.window.on_state(state.timestamp_ns);
        let (fresh, stop) = match gap_ns {
            Some(gap) => self.freshness.robot_gap(gap),
            None => (true, None),
        };
        self.robot_fresh = fresh;
        if !fresh {
            self.counters.robot_late_holds += 1;
        }
        self.robot_gap_stop = stop;
        if !state.joints_rad.iter().all(|q| q.is_finite()) {
            self.fault(FaultCause::InvalidRobotState);
            return;
        }
        if !self.cross_check(state) {
            return;
        }
        if let (Some(prev), Some(gap)) = (self.robot, gap_ns) {
            let dt = (gap as f64 * 1e-9).max(1e-6);
            let moved = (0..6)
                .map(|i| (state.joints_rad[i] - prev.joints_rad[i]).abs())
                .fold(0.0, f64::max);
            self.joint_speed_rad_per_s = moved / dt;
        }
        self.robot = Some(*state);
        let base_from_flange = self.kinematics.base_from_flange(&state.joints_rad);
        let tool = base_from_flange * self.flange_from_tool;
        self.measured_tool = Some(tool);
        self.applied.on_state(
            state,
            Target {
                joints: state.joints_rad,
                base_from_tool: tool,
            },
        );
        if self.mode == Mode::Disconnected {
            self.activate();
        }
    }

    /// Standstill now: zero twist, the target stays where it is (ends a controlled stop too).
    /// A step in commanded velocity: only where the arm must not move on (a latched stop or
    /// fault, a refused braking step) or once a controlled stop is at rest.
    pub(crate) fn hold(&mut self) {
        self.limiter.reset();
        self.braking = None;
        self.twist = Twist::ZERO;
        self.joint_rate_rad_per_s = [0.0; 6];
        self.sensor.averaging = None;
    }

    /// The motion conditions at this cycle.
    pub(crate) fn conditions(&self) -> Conditions {
        Conditions {
            enabling: self.enabling.active(self.now_ns),
            robot_fresh: self.robot_fresh,
            sensor_fresh: self.sensor_fresh,
            no_latch: !matches!(
                self.mode,
                Mode::Stopped(_) | Mode::Faulted(_) | Mode::Disconnected
            ),
        }
    }

    /// Computes this cycle's command (call once per robot state, after the samples).
    pub(crate) fn step(&mut self) -> RobotCommand {
        self.motion_history.push(CommandedMotion {
            twist: self.twist,
            accel: match &self.braking {
                Some(stop) => stop.acceleration(),
                None => self.limiter.acceleration(),
            },
        });
        // `twist` is still the last cycle's command: the one the robot missed if it held.
        let elapsed = self.applied.elapsed_cycles().min(MAX_MODELLED_CYCLES);
        for _ in 0..elapsed {
            self.servo.on_cycle(
                self.twist,
                self.braking.is_some(),
                self.cycle_s,
                self.supervision.servo_lag_s,
            );
        }
        self.held.on_state(
            elapsed,
            self.applied.held_cycles(),
            self.twist,
            self.cycle_s,
            self.supervision.servo_lag_s,
        );
        self.enabling.expire(self.now_ns);
        self.check_data();
        self.estimate_wrench();
        self.payload_face_gap = self.payload_face_gap_now();
        self.check_force_limits();
        self.poll_fit();
        self.follow_applied();
        let desired = super::sequences::desired_twist(self);
        self.update_motion_limits();
        let moved = super::motion::apply(self, desired);
        self.track_standstill(moved);
        self.applied.sent(self.target);
        match self.target {
            Some(target) => RobotCommand::JointTarget(target.joints),
            None => RobotCommand::Hold,
        }
    }

    fn poll_fit(&mut self) {
        let outcome = match self.fit_gate {
            FitGate::Live => self.fit.outcomes.try_recv().ok(),
            FitGate::Replay { take: false } => None,
            FitGate::Replay { take: true } => self.fit.outcomes.recv_timeout(FIT_REPLAY_WAIT).ok(),
        };
        self.fit_taken = outcome.is_some();
        if let Some(outcome) = outcome {
            super::sequences::fit_finished(self, outcome);
        }
    }

    fn track_standstill(&mut self, moved: bool) {
        let still = !moved
            && self.joint_speed_rad_per_s < self.supervision.standstill_joint_speed_rad_per_s;
        if !still {
            self.standstill_since_ns = None;
            self.estimates.rest_in_sensor = None;
            return;
        }
        self.standstill_since_ns.get_or_insert(self.now_ns);
        // The residual at rest is averaged only where nobody is meant to push: still while
        // guiding (held at a limit, say) the hand's push is no drift.
        if !matches!(self.mode, Mode::Idle | Mode::Verifying(_)) {
            self.estimates.rest_in_sensor = None;
            return;
        }
        if let Some(external) = self.estimates.external_in_sensor {
            // About a 1 s time constant: a slow average of the residual at rest.
            let alpha = (self.cycle_s / 1.0).min(1.0);
            self.estimates.rest_in_sensor = Some(match self.estimates.rest_in_sensor {
                None => external,
                Some(avg) => avg + (external - avg) * alpha,
            });
        }
    }

    /// True after the arm has been still for at least `seconds`.
    pub(crate) fn still_for(&self, seconds: f64) -> bool {
        self.standstill_since_ns
            .is_some_and(|t| self.now_ns.saturating_sub(t) as f64 * 1e-9 >= seconds)
    }

    pub(crate) fn supervisor_status(&self) -> SupervisorStatus {
        let c = self.conditions();
        SupervisorStatus {
            enabling: c.enabling,
            robot_fresh: c.robot_fresh,
            sensor_fresh: c.sensor_fresh,
            calibration_valid: self.book.gate(&self.thresholds).is_ok(),
            no_latch: c.no_latch,
            within_limits: self.within_limits,
            drift_warning: super::sequences::drift_warning(self),
            standstill: self.still_for(0.2),
            braking: self.braking.is_some(),
        }
    }

    pub(crate) fn snapshot(&self) -> CellSnapshot {
        super::view::snapshot(self)
    }

    pub(crate) fn record_sample(&self) -> Option<RecordSample> {
        super::view::record_sample(self)
    }
}
