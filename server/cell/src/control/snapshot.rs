//! What the cell thread publishes every cycle: the latest [`CellSnapshot`] (plain `Copy` data,
//! read lock-free through a triple buffer) and, per cycle, one [`RecordSample`] into the bounded
//! recording ring.
//!
//! The server maps these to JSON itself; nothing here knows about serde or the wire.

pub use super::causes::{FaultCause, StopCause};
use super::events::{LimitHit, ModeExit};
use featherlift_core::follow::AxisLocks;
use featherlift_core::{JointPositions, Twist, Wrench};
use nalgebra::{Isometry3, Vector3};

/// Calibration stages, in the order they are run (paper §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationStage {
    /// Nothing mounted on the sensor: the bare offset F0.
    Offset,
    /// The fixture mounted: offset, fixture weight and centre of mass.
    Fixture,
    /// Fixture and payload mounted: payload weight and centre of mass.
    Payload,
}

/// How hand guiding maps the hand wrench to motion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidingSubMode {
    /// All six axes follow the hand.
    Free,
    /// Only translation; rotation locked.
    TranslationOnly,
    /// Only rotation about the tool centre point; translation locked.
    RotationOnly,
    /// Any subset of the six axes locked, in the tool or base frame (added to the thresholds'
    /// own locks).
    Locks(AxisLocks),
    /// Pin locating: translation only along one tool axis (unit vector in the tool frame),
    /// everything else locked.
    Insertion {
        /// The insertion direction in the tool frame (normalised by the cell).
        axis_in_tool: Vector3<f64>,
    },
}

/// Where a calibration run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationPhase {
    /// Moving to pose `index` (automatic motion, needs the enabling heartbeat).
    Moving,
    /// At the pose, waiting for the arm and the reading to settle.
    Settling,
    /// Averaging samples at the pose.
    Averaging,
    /// All poses done; the fit is computed and waits for accept or reject.
    AwaitingDecision,
}

/// Where gravity unload stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnloadPhase {
    /// The support target ramps down towards zero.
    Ramping,
    /// The target comes to rest where it was (its rate slewed to zero within half a second).
    Paused,
    /// Going back to full support after an abort.
    Aborting,
    /// The structure carries the part; the arm supports (nearly) nothing.
    Complete,
}

/// The cell's mode, with its sub-state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellMode {
    /// No robot state yet (or not since the last fault).
    Disconnected,
    /// Holding position; accepts the start of a guided sequence.
    Idle,
    /// Visiting the planner's poses automatically (hold-to-run), then fitting.
    Calibrating {
        /// Which stage.
        stage: CalibrationStage,
        /// Index of the current pose (0-based).
        pose_index: usize,
        /// Number of poses in the plan.
        pose_count: usize,
        /// What is happening at that pose.
        phase: CalibrationPhase,
    },
    /// At rest, checking the accepted calibration: residual compared with Fmin/Mmin.
    Verifying,
    /// The arm follows the hand.
    HandGuiding {
        /// How the hand wrench maps to motion.
        sub_mode: GuidingSubMode,
        /// Fraction of the speed limits, 0 < s ≤ 1.
        speed_scale: f64,
    },
    /// Handing the part's weight over to the structure.
    Unloading {
        /// Where the ramp stands.
        phase: UnloadPhase,
    },
    /// Latched software protective stop.
    ProtectiveStop {
        /// The first cause (a later one never overwrites it).
        cause: StopCause,
    },
    /// Latched fault of a link or of the robot state.
    Fault {
        /// The first cause.
        cause: FaultCause,
    },
}

/// Each condition motion depends on; motion only when all hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SupervisorStatus {
    /// An enabling holder exists and its heartbeat is within the timeout.
    pub enabling: bool,
    /// The robot's last state arrived within the hold gap.
    pub robot_fresh: bool,
    /// The newest force/torque sample is within the hold age and healthy.
    pub sensor_fresh: bool,
    /// An accepted calibration matches the mounted loads and its residual at rest was below Fmin.
    pub calibration_valid: bool,
    /// No protective stop or fault is latched.
    pub no_latch: bool,
    /// Workspace, keep-out, joint and singularity limits are not blocking motion.
    pub within_limits: bool,
    /// The residual at rest is creeping towards Fmin: offer a re-tare.
    pub drift_warning: bool,
    /// The arm is at verified standstill (re-tare allowed).
    pub standstill: bool,
    /// A controlled stop is in progress: the enabling ended while the arm moved and the
    /// commanded twist is ramping to zero within the acceleration and jerk limits (HG-6 stop
    /// category 1). It always completes to standstill; a new press moves the arm only after it.
    pub braking: bool,
}

/// The fitted load of one calibration stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSummary {
    /// Which stage produced it.
    pub stage: CalibrationStage,
    /// Correlation of predicted and measured force components.
    pub r: f64,
    /// Residual standard deviation of the force components, N.
    pub sigma_n: f64,
    /// Residual standard deviation of the torque components, N·m.
    pub sigma_nm: f64,
    /// Fitted mass, kg (offset stage: 0).
    pub mass_kg: f64,
    /// Fitted centre of mass in the tool frame, m.
    pub com_in_tool_m: Vector3<f64>,
    /// Fitted sensor offset, sensor frame.
    pub offset_in_sensor: Wrench,
    /// R ≥ r_min and sigma ≤ k · Fmin.
    pub valid: bool,
    /// Number of poses in the fit.
    pub pose_count: usize,
}

/// Unload progress: target versus measured support of the payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnloadProgress {
    /// The payload's calibrated weight, N.
    pub weight_n: f64,
    /// What the arm should support now, N.
    pub target_support_n: f64,
    /// What the arm supports now (measured), N (None: no fresh sample).
    pub measured_support_n: Option<f64>,
    /// Elapsed ramp time, s.
    pub elapsed_s: f64,
    /// Total ramp time, s.
    pub duration_s: f64,
    /// How much the payload force the ramp does not account for changed over the last 100 ms,
    /// N (the sudden-change check latches a contact stop above Fmax).
    pub force_change_n: f64,
    /// The largest such change since the unload began, N.
    pub force_change_peak_n: f64,
}

/// Number of cycle-time histogram buckets (see [`CycleTiming::bucket_upper_us`]).
pub const CYCLE_HISTOGRAM_BUCKETS: usize = 12;

/// Cycle timing: time from the robot state's arrival to the command leaving.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleTiming {
    /// The last cycle's compute time, µs.
    pub last_us: f64,
    /// The largest since start, µs.
    pub max_us: f64,
    /// Counts per bucket; bucket `i` counts cycles ≤ `bucket_upper_us()[i]` (and above the
    /// previous bound); the last bucket counts everything larger.
    pub histogram: [u64; CYCLE_HISTOGRAM_BUCKETS],
    /// Sum of every cycle's compute time since start, µs.
    pub sum_us: f64,
}

impl CycleTiming {
    /// Upper bounds of the histogram buckets, µs (the last is +∞).
    pub fn bucket_upper_us() -> [f64; CYCLE_HISTOGRAM_BUCKETS] {
        [
            10.0,
            20.0,
            50.0,
            100.0,
            200.0,
            500.0,
            1000.0,
            2000.0,
            3000.0,
            4000.0,
            8000.0,
            f64::INFINITY,
        ]
    }
}

/// Event counters since the thread started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Robot cycles answered.
    pub cycles: u64,
    /// Cycles whose compute time exceeded a quarter of the robot cycle.
    pub late_cycles: u64,
    /// Cycles in which the newest force/torque sample was too old (standstill).
    pub sensor_stale: u64,
    /// Force/torque samples received.
    pub sensor_samples: u64,
    /// Samples dropped: duplicate/out-of-order sequence numbers.
    pub sensor_out_of_order: u64,
    /// Samples missing according to the sequence numbers.
    pub sensor_lost: u64,
    /// Robot waits that timed out (RSI gaps).
    pub robot_gaps: u64,
    /// Robot states that came more than the hold gap (k cycles + 0.5 ms) after the one before:
    /// the cell began (or went on with) a controlled stop.
    pub robot_late_holds: u64,
    /// Recording samples dropped because the ring was full.
    pub recording_drops: u64,
    /// Tape entries dropped because a tape ring was full (0 without a tape).
    pub tape_lost: u64,
    /// Commands received.
    pub commands: u64,
    /// Commands refused.
    pub refusals: u64,
    /// Protective stops latched.
    pub protective_stops: u64,
    /// Cycles whose commanded target was moved back onto what the robot applied (a late reply
    /// the robot dropped): the next step starts from the robot, never catching up.
    pub late_reply_rebases: u64,
    /// Cycles whose inertial feed-forward included the load's motion off the command after
    /// cycles the robot held (a late or lost reply, HOLDON): computed from the executed reference
    /// and the servo model (`control::holdon`), never from the measured wrench.
    pub held_cycle_feedforward_cycles: u64,
    /// Robot states whose cycle had no force/torque sample in its window: the previous
    /// window's mean was used (`control::cycle_window`).
    pub sensor_empty_windows: u64,
    /// Force/torque sequence restarts detected (the counter jumped far back: the box rebooted).
    pub sensor_restarts: u64,
    /// Controlled stops begun because the enabling ended (released or lapsed) while the arm moved.
    pub enabling_stops: u64,
    /// Of those, stops that ended at standstill (the others ended in an instant hold: a latch,
    /// a fault or a refused braking step during the stop).
    pub enabling_stops_completed: u64,
    /// Controlled stops begun because robot or sensor data failed while the arm moved (a state
    /// beyond the hold gap, a stale sample) or a step was refused.
    pub data_stops: u64,
    /// Of those, stops that ended at standstill (the others ended in an instant hold).
    pub data_stops_completed: u64,
}

/// Everything the server shows, copied out each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSnapshot {
    /// The robot sequence (IPOC) of the cycle that produced this snapshot.
    pub robot_sequence: u64,
    /// The cell clock at that cycle, ns.
    pub timestamp_ns: u64,
    /// Mode and sub-state.
    pub mode: CellMode,
    /// The stop cause of the last protective stop, kept after re-arm for display.
    pub last_stop: Option<StopCause>,
    /// How the last guided sequence (calibration, verification, guiding, unload) ended; every
    /// end is recorded, the operator's own commands included.
    pub last_exit: Option<ModeExit>,
    /// The space limit that braked or blocked motion in the last cycle (None: none did).
    pub motion_limit: Option<LimitHit>,
    /// The approach slow-down's speed cap in the last cycle, m/s (None: not guiding near a
    /// mounting face).
    pub approach_speed_cap_m_per_s: Option<f64>,
    /// Measured joints, rad (None before the first state).
    pub joints_rad: Option<JointPositions>,
    /// Measured flange pose in base.
    pub base_from_flange: Option<Isometry3<f64>>,
    /// Measured tool pose in base.
    pub base_from_tool: Option<Isometry3<f64>>,
    /// The joints last commanded, rad.
    pub commanded_joints_rad: Option<JointPositions>,
    /// The newest raw sample, sensor frame.
    pub raw_wrench_in_sensor: Option<Wrench>,
    /// Gravity- and offset-compensated external wrench, tool frame (None without calibration).
    pub external_wrench_in_tool: Option<Wrench>,
    /// The low-pass filtered external wrench that drives motion, tool frame.
    pub filtered_wrench_in_tool: Option<Wrench>,
    /// The commanded TCP twist after all limits, base frame.
    pub commanded_twist_in_base: Twist,
    /// The speed, acceleration and jerk limits of this cycle: while guiding, those the carried
    /// load allows (`featherlift_core::follow::guiding_limits`); otherwise the configured ones.
    pub motion_limits: featherlift_core::follow::MotionLimits,
    /// Each motion condition.
    pub supervisor: SupervisorStatus,
    /// The holder of the enabling heartbeat, if any.
    pub enabling_holder: Option<u64>,
    /// The accepted offset stage (bare sensor), if any.
    pub offset_calibration: Option<CalibrationSummary>,
    /// The accepted fixture stage, if any.
    pub fixture_calibration: Option<CalibrationSummary>,
    /// The accepted payload stage, if any.
    pub payload_calibration: Option<CalibrationSummary>,
    /// A finished fit waiting for accept or reject.
    pub pending_calibration: Option<CalibrationSummary>,
    /// Why the last fit failed (cleared when a new run starts).
    pub calibration_failure: Option<FixedText>,
    /// Progress of the running calibration stage.
    pub calibration_progress: Option<CalibrationProgress>,
    /// The mounted loads as last set.
    pub mounted_loads: MountedLoads,
    /// The residual external wrench at the last verified rest, tool frame.
    pub residual_at_rest_in_tool: Option<Wrench>,
    /// Unload progress, while unloading.
    pub unload: Option<UnloadProgress>,
    /// The operator confirmed the part is fastened to the structure.
    pub fastened: bool,
    /// Counters.
    pub counters: Counters,
    /// Cycle timing.
    pub timing: CycleTiming,
}

/// A library identifier of a load (fixture or payload), chosen by the server.
pub type LoadId = u32;

/// Which fixture and payload are on the sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MountedLoads {
    /// The fixture, if any.
    pub fixture: Option<LoadId>,
    /// The payload, if any.
    pub payload: Option<LoadId>,
}

/// One cycle of the high-rate recording (for the assembly record and plots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordSample {
    /// Robot sequence (IPOC).
    pub robot_sequence: u64,
    /// Cell clock, ns.
    pub timestamp_ns: u64,
    /// Measured joints, rad.
    pub joints_rad: JointPositions,
    /// The newest raw sample, sensor frame (None: none fresh this cycle).
    pub raw_wrench_in_sensor: Option<Wrench>,
    /// External wrench, tool frame.
    pub external_wrench_in_tool: Option<Wrench>,
    /// Commanded twist, base frame.
    pub commanded_twist_in_base: Twist,
    /// Unload support target and measurement, N, while unloading.
    pub unload_support_n: Option<(f64, f64)>,
    /// Age of the newest sensor sample at this cycle, ns (None: no sample yet).
    pub sample_age_ns: Option<u64>,
    /// The counters after this cycle (cumulative: a difference between two cycles says what
    /// happened in between: samples taken, holds, late replies, modelled jolts).
    pub counters: Counters,
}

/// Capacity of a [`FixedText`], bytes.
pub const FIXED_TEXT_CAPACITY: usize = 200;

/// A short message in a fixed buffer, so that it can travel in `Copy` snapshots. Formatted off
/// the cell thread; truncated at a character boundary when longer than the capacity.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct FixedText {
    bytes: [u8; FIXED_TEXT_CAPACITY],
    len: usize,
}

impl FixedText {
    /// Copies `text` (truncated to the capacity).
    pub fn new(text: &str) -> Self {
        let mut len = text.len().min(FIXED_TEXT_CAPACITY);
        while !text.is_char_boundary(len) {
            len -= 1;
        }
        let mut bytes = [0u8; FIXED_TEXT_CAPACITY];
        bytes[..len].copy_from_slice(&text.as_bytes()[..len]);
        Self { bytes, len }
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl std::fmt::Debug for FixedText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

/// Calibration progress while a stage runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationProgress {
    /// Which stage.
    pub stage: CalibrationStage,
    /// Poses finished (averaged).
    pub poses_done: usize,
    /// Poses in the plan.
    pub pose_count: usize,
    /// The pose being visited (0-based).
    pub current_pose: usize,
    /// What is happening there.
    pub phase: CalibrationPhase,
    /// Remaining distance to the current pose, m (moving phase).
    pub distance_to_pose_m: f64,
    /// The collision monitor ([`super::plausibility`]): the reading's deviation from the
    /// declared loads' gravity this cycle, the largest this stage (outside the quiet cycles
    /// after a held robot cycle), and the limit, N; `None` while the monitor is off.
    pub collision_deviation_n: Option<[f64; 3]>,
}
