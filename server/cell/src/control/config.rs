//! The cell's configuration: everything the cell thread needs to know before its first cycle.
//!
//! The server builds a [`CellConfig`] from its validated TOML and hands it to
//! [`spawn_cell`](super::spawn_cell); the thread reads it once and never reloads it. Thresholds
//! that an engineer may change at run time travel later as `CellCommand::SetThresholds`.

use super::api::SpawnError;
use featherlift_core::Thresholds;
use featherlift_core::follow::ApproachSlowdown;
use featherlift_core::geometry::{AdmissibilityRule, CollisionScene, Margins};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::{Isometry3, Vector3};
use std::fmt;
use std::sync::Arc;

/// An axis-aligned box in the robot base frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxInBase {
    /// Lowest corner, m.
    pub min_m: Vector3<f64>,
    /// Highest corner, m.
    pub max_m: Vector3<f64>,
}

impl BoxInBase {
    /// True when `point` lies inside (boundary included).
    pub fn contains(&self, point: &Vector3<f64>) -> bool {
        (0..3).all(|i| point[i] >= self.min_m[i] && point[i] <= self.max_m[i])
    }
}

/// The most keep-out volumes a cell accepts (fixed so the cycle never allocates).
pub const MAX_KEEP_OUT_VOLUMES: usize = 8;

/// Where the tool centre point may go: a workspace box it must stay inside and keep-out volumes
/// (the satellite's envelope) it must stay out of. Moving back towards the allowed space is
/// always allowed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceLimits {
    /// The TCP stays inside this box.
    pub workspace: BoxInBase,
    /// The TCP stays outside each of these (only the first `keep_out_count` are used).
    pub keep_out: [BoxInBase; MAX_KEEP_OUT_VOLUMES],
    /// How many entries of `keep_out` are in use.
    pub keep_out_count: usize,
    /// Joint limits are narrowed by this margin on each side, rad.
    pub joint_margin_rad: f64,
    /// Lowest and highest joint positions of the arm model, rad.
    pub joint_min_rad: JointPositions,
    /// Highest joint positions of the arm model, rad.
    pub joint_max_rad: JointPositions,
    /// Largest joint speed a command may ask for, rad/s per joint (IK branch flips are refused).
    pub joint_speed_max_rad_per_s: JointPositions,
    /// Above this Jacobian condition number the speed is scaled down.
    pub singularity_slow_condition: f64,
    /// At or above this condition number only motion that lowers it is allowed.
    pub singularity_hold_condition: f64,
}

impl SpaceLimits {
    /// The arm model's joint limits and speeds, a margin of 2 degrees, no keep-out volume, the
    /// given workspace box, and singularity thresholds on the Jacobian's condition number
    /// (slow down above 60, hold above 120: the KR 300's Jacobian, mixing metres and radians,
    /// sits between about 3 and 15 in its ordinary workspace).
    pub fn for_model(model: &RobotModel, workspace: BoxInBase) -> Self {
        let empty = BoxInBase {
            min_m: Vector3::zeros(),
            max_m: Vector3::zeros(),
        };
        Self {
            workspace,
            keep_out: [empty; MAX_KEEP_OUT_VOLUMES],
            keep_out_count: 0,
            joint_margin_rad: 2f64.to_radians(),
            joint_min_rad: std::array::from_fn(|i| model.joints[i].min_rad),
            joint_max_rad: std::array::from_fn(|i| model.joints[i].max_rad),
            joint_speed_max_rad_per_s: std::array::from_fn(|i| model.joints[i].max_speed_rad_per_s),
            singularity_slow_condition: 60.0,
            singularity_hold_condition: 120.0,
        }
    }

    /// Adds a keep-out volume; false when all slots are taken.
    pub fn add_keep_out(&mut self, zone: BoxInBase) -> bool {
        if self.keep_out_count >= MAX_KEEP_OUT_VOLUMES {
            return false;
        }
        self.keep_out[self.keep_out_count] = zone;
        self.keep_out_count += 1;
        true
    }
}

impl SpaceLimits {
    /// The admissibility rule of automatic motion with these limits and `margins` (the planner
    /// and the cell's calibration start use the same one).
    pub fn admissibility(&self, margins: Margins) -> AdmissibilityRule {
        AdmissibilityRule {
            joint_min_rad: self.joint_min_rad,
            joint_max_rad: self.joint_max_rad,
            joint_margin_rad: self.joint_margin_rad,
            singularity_hold_condition: self.singularity_hold_condition,
            margins,
        }
    }
}

/// The collision model: the cell's obstacles (built once) and the clearance margins. The
/// carried boxes arrive later with `CellCommand::SetCarriedShapes`.
#[derive(Debug, Clone)]
pub struct CollisionSettings {
    /// Obstacles and arm link capsules.
    pub scene: Arc<CollisionScene>,
    /// Clearance margins.
    pub margins: Margins,
    /// The guided part's speed cap near a mounting face.
    pub approach_slowdown: ApproachSlowdown,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        Self {
            scene: Arc::new(CollisionScene::empty()),
            margins: Margins::default(),
            approach_slowdown: ApproachSlowdown::default(),
        }
    }
}

/// Timing rules of the loop and of the data watchdogs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingLimits {
    /// A force/torque sample older than this many robot cycles gives standstill.
    pub sensor_hold_age_cycles: u32,
    /// A force/torque sample older than this is a protective stop, ms.
    pub sensor_stop_age_ms: f64,
    /// A gap between robot states longer than this many cycles gives standstill.
    pub robot_hold_gap_cycles: u32,
    /// A gap between robot states longer than this is a protective stop, ms.
    pub robot_stop_gap_ms: f64,
    /// The enabling heartbeat expires after this, ms (hold-to-run).
    pub enabling_timeout_ms: f64,
    /// How long `wait_state` waits for the robot before the loop counts a gap, ms. The loop
    /// never waits longer than `robot_stop_gap_ms` (rounded up), so the gap rule fires on time.
    pub robot_wait_ms: u64,
    /// Compute budget of one cycle (state received → command sent), as a fraction of the
    /// robot cycle; a longer cycle counts as late.
    pub compute_budget_fraction: f64,
    /// This many late cycles in a row latch a protective stop in the motion modes
    /// (`StopCause::Overrun`); 0 disables the rule (counting goes on).
    pub overrun_stop_cycles: u32,
    /// A force/torque sequence number more than this many records behind the last one is a
    /// sensor restart (`StopCause::SensorRestart`; the tare is invalidated), not a reorder.
    pub sensor_restart_backstep: u32,
    /// More than this share of force/torque records lost over `sensor_loss_window_ms` latches
    /// a protective stop in the motion modes (`StopCause::SensorLoss`, rule FT-2), percent;
    /// 0 disables the rule (counting goes on).
    pub sensor_loss_max_percent: f64,
    /// The sliding window of the loss-rate rule, ms.
    pub sensor_loss_window_ms: f64,
}

impl Default for TimingLimits {
    fn default() -> Self {
        Self {
            sensor_hold_age_cycles: 2,
            sensor_stop_age_ms: 20.0,
            robot_hold_gap_cycles: 2,
            robot_stop_gap_ms: 20.0,
            enabling_timeout_ms: 200.0,
            robot_wait_ms: 100,
            compute_budget_fraction: 0.25,
            overrun_stop_cycles: 0,
            sensor_restart_backstep: 100,
            sensor_loss_max_percent: 5.0,
            sensor_loss_window_ms: 1000.0,
        }
    }
}

/// Supervision limits of the cell that are not part of the follow law's thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisionLimits {
    /// Automatic motion (calibration poses) runs at this fraction of the speed limits.
    pub automatic_speed_scale: f64,
    /// During gravity unload, a force across the gravity direction (or a torque change) above
    /// this is a protective stop that protects the flight hardware, N.
    pub unload_contact_limit_n: f64,
    /// During gravity unload, the measured support may leave the ramp's target by this much
    /// before a protective stop, N.
    pub unload_tracking_tolerance_n: f64,
    /// Unload is complete when the measured support is below this fraction of the weight.
    pub unload_complete_fraction: f64,
    /// Support-force loop gain of gravity unload: TCP speed along gravity per newton of excess
    /// support, (m/s)/N.
    pub unload_gain_m_per_s_per_n: f64,
    /// Speed cap of the unload motion, m/s.
    pub unload_speed_max_m_per_s: f64,
    /// Warn (offer a re-tare) when the residual at rest exceeds this fraction of Fmin or Mmin.
    pub drift_warning_fraction: f64,
    /// The arm is at standstill when every joint moved less than this per second, rad/s.
    pub standstill_joint_speed_rad_per_s: f64,
    /// The lag from a commanded acceleration to the sensor seeing it (servo lag, transport
    /// delay and sensor latency together) lies in `guiding_lag_min_s..=guiding_lag_max_s`.
    /// The inertial feed-forward uses the middle of the range; its width bounds the guiding
    /// jerk for the carried load ([`featherlift_core::follow::guiding_limits`]).
    pub guiding_lag_min_s: f64,
    /// The largest lag of that range, s.
    pub guiding_lag_max_s: f64,
    /// Relative error of the carried load's inertia the guiding must hold over (0.1: ±10 %).
    pub guiding_inertia_error_fraction: f64,
    /// What the inertial feed-forward may miss while guiding, as a fraction of Fmax and Mmax:
    /// the guiding acceleration and jerk are bounded so that it stays below.
    pub guiding_residual_fraction: f64,
    /// The force/torque samples reach the cell this much later after they were taken than the
    /// robot's state does, s: a state is paired with the samples received in its cycle, which
    /// were taken this much earlier ([`super::cycle_window`]). 0 for the simulated cell and a
    /// Net F/T box on the same switch as the controller.
    pub sensor_latency_s: f64,
    /// The robot's position servo, modelled as a first-order lag of this time constant, s: how
    /// the load moves under a controlled stop and after cycles the robot held ([`super::servo`],
    /// [`super::holdon`]). 12 ms is the
    /// simulated cell's; on a real arm, measure it from a step of the commanded position.
    pub servo_lag_s: f64,
    /// Calibration: time to settle at each pose before averaging, s.
    pub calibration_settle_s: f64,
    /// Calibration and verification: averaging time at rest, s.
    pub averaging_s: f64,
    /// Calibration: enabled time allowed to reach and settle at each pose, s. Past it the run is
    /// abandoned with `ExitCause::PoseTimeout` (a pose the limits hold the arm back from never
    /// freezes the run).
    pub calibration_pose_timeout_s: f64,
    /// Load plausibility before any calibration gave the sensor's zero: the largest offset force
    /// the uncalibrated sensor may read, N. The raw reading's force is weighed against the
    /// declared loads with this added to the tolerance (it catches an undeclared part, not a
    /// few kilograms; the calibrated check after the first stage does).
    pub uncalibrated_offset_bound_n: f64,
    /// Watch the reading against the declared loads' gravity while calibrating
    /// ([`super::plausibility`]); on by default.
    pub calibration_collision_monitor: bool,
    /// The sensor's full scale per axis (Fx, Fy, Fz in N, Tx, Ty, Tz in N·m; the range is ±):
    /// a saturated reading names the axis nearest it. Default: ATI Omega191 SI-7200-1400.
    pub sensor_range: [f64; 6],
}

impl SupervisionLimits {
    /// The guiding's plant range and budgets: a lag range within the commanded motion kept
    /// ([`super::estimation::MOTION_HISTORY`]), fractions within their ranges.
    pub(crate) fn validate_guiding(&self, cycle_s: f64) -> Result<(), SpawnError> {
        let s = self;
        let longest_s = (super::estimation::MOTION_HISTORY - 2) as f64 * cycle_s;
        let (min, max) = (s.guiding_lag_min_s, s.guiding_lag_max_s);
        let checks = [
            (
                "supervision.guiding_lag_min_s",
                min,
                min >= 0.0 && min < max,
                format!("{min} s must be >= 0 and below guiding_lag_max_s ({max} s)"),
            ),
            (
                "supervision.guiding_lag_max_s",
                max,
                max <= longest_s,
                format!("{max} s must be at most {longest_s} s (the commanded motion kept)"),
            ),
            (
                "supervision.guiding_inertia_error_fraction",
                s.guiding_inertia_error_fraction,
                (0.0..1.0).contains(&s.guiding_inertia_error_fraction),
                format!("{} must be in [0, 1)", s.guiding_inertia_error_fraction),
            ),
            (
                "supervision.guiding_residual_fraction",
                s.guiding_residual_fraction,
                s.guiding_residual_fraction > 0.0 && s.guiding_residual_fraction < 1.0,
                format!("{} must be in (0, 1)", s.guiding_residual_fraction),
            ),
            (
                "supervision.sensor_latency_s",
                s.sensor_latency_s,
                (0.0..=0.02).contains(&s.sensor_latency_s),
                format!("{} s must be in [0, 0.02]", s.sensor_latency_s),
            ),
        ];
        for (field, value, ok, reason) in checks {
            if !(ok && value.is_finite()) {
                return Err(SpawnError::InvalidConfig { field, reason });
            }
        }
        Ok(())
    }
}

impl Default for SupervisionLimits {
    fn default() -> Self {
        Self {
            automatic_speed_scale: 0.25,
            unload_contact_limit_n: 80.0,
            unload_tracking_tolerance_n: 150.0,
            unload_complete_fraction: 0.01,
            unload_gain_m_per_s_per_n: 2e-5,
            unload_speed_max_m_per_s: 0.005,
            drift_warning_fraction: 0.6,
            standstill_joint_speed_rad_per_s: 0.002,
            guiding_lag_min_s: 0.004,
            guiding_lag_max_s: 0.060,
            guiding_inertia_error_fraction: 0.1,
            guiding_residual_fraction: 0.15,
            sensor_latency_s: 0.0,
            servo_lag_s: 0.012,
            calibration_settle_s: 0.6,
            averaging_s: 0.5,
            calibration_pose_timeout_s: 30.0,
            uncalibrated_offset_bound_n: 100.0,
            calibration_collision_monitor: true,
            sensor_range: [7200.0, 7200.0, 18_000.0, 1400.0, 1400.0, 1400.0],
        }
    }
}

/// Everything the cell thread is configured with at spawn.
#[derive(Clone)]
pub struct CellConfig {
    /// A name for the thread and the logs, e.g. "cell-1".
    pub name: String,
    /// The arm model (FK, IK, Jacobian, limits).
    pub kinematics: Arc<dyn Kinematics + Send + Sync>,
    /// Where the sensor sits on the flange.
    pub flange_from_sensor: Isometry3<f64>,
    /// The tool frame (control point, guiding axes) relative to the sensor (paper eq. 7).
    pub sensor_from_tool: Isometry3<f64>,
    /// Unit vector of gravity in the robot base frame (floor mount: -Z).
    pub gravity_direction_in_base: Vector3<f64>,
    /// Force, torque, speed and filter thresholds (changeable later by command).
    pub thresholds: Thresholds,
    /// Workspace, keep-out volumes, joint limits and singularity handling.
    pub space: SpaceLimits,
    /// Unload, calibration, drift and standstill rules.
    pub supervision: SupervisionLimits,
    /// Obstacles and clearance margins of every commanded step.
    pub collision: CollisionSettings,
    /// Watchdog timings.
    pub timing: TimingLimits,
    /// Try to run the thread with SCHED_FIFO at this priority (1..=99); None: normal scheduling.
    pub realtime_priority: Option<u8>,
    /// Try to lock the process memory (mlockall) so the cycle never page-faults.
    pub lock_memory: bool,
    /// Capacity of the recording ring, samples (one per cycle).
    pub recording_capacity: usize,
    /// Capacity of the controller's tape, entries (a state, its samples, its commands and its
    /// step each take one); 0: no tape.
    pub tape_capacity: usize,
}

impl CellConfig {
    /// A configuration with the defaults of a floor-mounted arm: sensor on the flange, tool
    /// frame at the sensor, gravity along −Z, the paper's thresholds, a workspace box of the
    /// arm's reach around the base, SCHED_FIFO 80 and locked memory attempted, 10 s of recording.
    pub fn for_model(name: &str, model: Arc<RobotModel>) -> Self {
        let reach = model.geometry.shoulder_offset_m
            + model.geometry.upper_arm_m
            + model.geometry.forearm_m
            + model.geometry.flange_m;
        let workspace = BoxInBase {
            min_m: Vector3::new(-reach, -reach, -0.5),
            max_m: Vector3::new(reach, reach, model.geometry.shoulder_height_m + reach),
        };
        let space = SpaceLimits::for_model(&model, workspace);
        Self {
            name: name.to_string(),
            kinematics: model,
            flange_from_sensor: Isometry3::identity(),
            sensor_from_tool: Isometry3::identity(),
            gravity_direction_in_base: -Vector3::z(),
            thresholds: Thresholds::default(),
            space,
            supervision: SupervisionLimits::default(),
            collision: CollisionSettings::default(),
            timing: TimingLimits::default(),
            realtime_priority: Some(80),
            lock_memory: true,
            recording_capacity: 2500,
            tape_capacity: 0,
        }
    }
}

impl fmt::Debug for CellConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("CellConfig")
            .field("name", &self.name)
            .field("flange_from_sensor", &self.flange_from_sensor)
            .field("sensor_from_tool", &self.sensor_from_tool)
            .field("gravity_direction_in_base", &self.gravity_direction_in_base)
            .field("thresholds", &self.thresholds)
            .field("space", &self.space)
            .field("supervision", &self.supervision)
            .field("collision", &self.collision)
            .field("timing", &self.timing)
            .field("realtime_priority", &self.realtime_priority)
            .field("lock_memory", &self.lock_memory)
            .field("recording_capacity", &self.recording_capacity)
            .field("tape_capacity", &self.tape_capacity)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_guiding_range_and_budgets_are_refused_out_of_range_naming_the_field() {
        let cycle_s = 0.004;
        assert!(
            SupervisionLimits::default()
                .validate_guiding(cycle_s)
                .is_ok()
        );
        type Adjust = fn(&mut SupervisionLimits);
        let cases: [(&str, Adjust); 6] = [
            ("supervision.guiding_lag_min_s", |s| {
                s.guiding_lag_min_s = -0.001
            }),
            ("supervision.guiding_lag_min_s", |s| {
                s.guiding_lag_min_s = 0.07
            }),
            ("supervision.guiding_lag_max_s", |s| {
                s.guiding_lag_max_s = 0.2
            }),
            ("supervision.guiding_inertia_error_fraction", |s| {
                s.guiding_inertia_error_fraction = f64::NAN
            }),
            ("supervision.guiding_residual_fraction", |s| {
                s.guiding_residual_fraction = 0.0
            }),
            ("supervision.sensor_latency_s", |s| {
                s.sensor_latency_s = 0.05
            }),
        ];
        for (field, adjust) in cases {
            let mut s = SupervisionLimits::default();
            adjust(&mut s);
            match s.validate_guiding(cycle_s) {
                Err(SpawnError::InvalidConfig { field: got, reason }) => {
                    assert_eq!(got, field, "{reason}");
                    assert!(!reason.is_empty());
                }
                other => panic!("{field}: {other:?}"),
            }
        }
    }
}
