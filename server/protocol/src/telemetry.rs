//! Telemetry: the live state of the cell, as `GET /api/state` answers it and as the WebSocket
//! `/api/telemetry` streams it.
//!
//! ## The WebSocket
//! - Upgrade at `GET /api/telemetry` with the session cookie (browser) or
//!   `Authorization: Bearer <token>` (headless). The upgrade is refused with 401 without a valid
//!   session and with 403 when an `Origin` header is present and not the server's own origin or
//!   one of the configured allowed origins.
//! - The server sends text messages, each one JSON [`TelemetryFrame`]. It starts at
//!   [`DEFAULT_RATE_HZ`]; the client changes the rate by sending a [`ClientMessage`]
//!   (`{"rate_hz": 30}`, 1..=[`MAX_RATE_HZ`]). Anything else, or a message larger than
//!   [`MAX_CLIENT_MESSAGE_BYTES`], or more than 10 messages in a second, closes the connection
//!   (1008 / 1009).
//! - Each client always gets the latest state: a slow client misses frames (gaps in
//!   [`TelemetryFrame::frame`], the server's sample counter, and in
//!   [`TelemetryFrame::robot_sequence`]), it never delays the control loop or the other clients.
//! - The connection closes when the session expires or is revoked.
//!
//! Units: mm, degrees, N, N·m, ms; frames are named in the field (`_in_tool`, `_in_base`,
//! `_in_sensor`).

use crate::calibration::{CalibrationProgress, Stage};
use crate::loads::MountedLoads;
use crate::motion::GuidingSubMode;
use crate::{WirePose, WireWrench};
use serde::{Deserialize, Serialize};

/// The rate a new connection starts with, Hz.
pub const DEFAULT_RATE_HZ: f64 = 10.0;
/// The highest rate a client may ask for, Hz.
pub const MAX_RATE_HZ: f64 = 60.0;
/// The largest message a client may send, bytes.
pub const MAX_CLIENT_MESSAGE_BYTES: usize = 1024;

/// Client → server over the telemetry WebSocket.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ClientMessage {
    /// Frames per second wanted, 1..=60.
    pub rate_hz: f64,
}

/// A cause of a stop or fault (or of a sequence's end, or of a limit braking motion): a stable
/// code, its values as data, and an English message with the numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Cause {
    /// Stable snake_case code, e.g. `force_limit`, `requested`, `sensor_overload`.
    pub code: String,
    /// What happened, with the values, in English.
    pub message: String,
    /// Who asked for it (`requested` stops: the user name and role), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub by: Option<String>,
    /// The values: measured, limit or range, axis, unit.
    #[serde(default, skip_serializing_if = "crate::Params::is_empty")]
    pub params: crate::Params,
    /// The cause under this one: the stop or fault that ended a sequence, the limit that held
    /// a calibration pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(no_recursion))]
    pub under: Option<Box<Cause>>,
}

impl Cause {
    /// A cause with its code, message and values.
    pub fn new(code: impl Into<String>, message: impl Into<String>, params: crate::Params) -> Self {
        Cause {
            code: code.into(),
            message: message.into(),
            by: None,
            params,
            under: None,
        }
    }
}

/// Where gravity unload stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum UnloadPhase {
    /// The support target ramps down.
    Ramping,
    /// Frozen.
    Paused,
    /// Going back to full support.
    Aborting,
    /// The structure carries the part.
    Complete,
}

/// The cell's mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Mode {
    /// No robot state yet.
    Disconnected,
    /// Holding position.
    Idle,
    /// Visiting calibration poses.
    Calibrating {
        /// The stage.
        stage: Stage,
        /// Current pose, 0-based.
        pose_index: u32,
        /// Poses in the plan.
        pose_count: u32,
        /// What is happening.
        phase: crate::calibration::Phase,
    },
    /// Checking the calibration at rest.
    Verifying,
    /// Following the hand.
    HandGuiding {
        /// The sub-mode.
        sub_mode: GuidingSubMode,
        /// Fraction of the speed limits.
        speed_scale: f64,
    },
    /// Handing the weight over to the structure.
    Unloading {
        /// Where the ramp stands.
        phase: UnloadPhase,
    },
    /// Latched protective stop; reset to re-arm.
    ProtectiveStop {
        /// The first cause.
        cause: Cause,
    },
    /// Latched fault; reset once the link is back.
    Fault {
        /// The first cause.
        cause: Cause,
    },
}

impl Mode {
    /// True when the arm may be moving (guiding, calibrating, unloading, verifying).
    pub fn is_active(&self) -> bool {
        matches!(
            self,
            Mode::Calibrating { .. }
                | Mode::Verifying
                | Mode::HandGuiding { .. }
                | Mode::Unloading { .. }
        )
    }
}

/// A twist: linear mm/s and angular deg/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct WireTwist {
    /// Linear velocity, mm/s.
    pub linear_mm_per_s: [f64; 3],
    /// Angular velocity, deg/s.
    pub angular_deg_per_s: [f64; 3],
}

/// Each condition motion depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SupervisorFlags {
    /// The enabling hold-to-run is alive.
    pub enabling: bool,
    /// Robot data is fresh.
    pub robot_fresh: bool,
    /// Sensor data is fresh and healthy.
    pub sensor_fresh: bool,
    /// An accepted calibration matches the mounted loads and the residual at rest is below Fmin.
    pub calibration_valid: bool,
    /// No stop or fault is latched.
    pub no_latch: bool,
    /// Limits are not blocking motion.
    pub within_limits: bool,
    /// The residual at rest is creeping up: a re-tare is advised.
    pub drift_warning: bool,
    /// The arm is at standstill.
    pub standstill: bool,
}

/// A fitted load (active or pending calibration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FitSummary {
    /// The stage.
    pub stage: Stage,
    /// Correlation R.
    pub r: f64,
    /// Force residual sigma, N.
    pub sigma_n: f64,
    /// Torque residual sigma, N·m.
    pub sigma_nm: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the tool frame, mm.
    pub com_in_tool_mm: [f64; 3],
    /// Sensor offset.
    pub offset_in_sensor: WireWrench,
    /// Passes the validity rule.
    pub valid: bool,
    /// Poses in the fit.
    pub pose_count: u32,
}

/// Unload progress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct UnloadProgress {
    /// The payload's calibrated weight, N.
    pub weight_n: f64,
    /// Support the arm should give now, N.
    pub target_support_n: f64,
    /// Support the arm gives now (measured), N (None: no fresh sample).
    pub measured_support_n: Option<f64>,
    /// Elapsed, s.
    pub elapsed_s: f64,
    /// Total, s.
    pub duration_s: f64,
}

/// Counters since the cell started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CellCounters {
    /// Robot cycles answered.
    pub cycles: u64,
    /// Cycles whose compute time exceeded a quarter of the robot cycle.
    pub late_cycles: u64,
    /// Cycles with a stale sensor sample.
    pub sensor_stale: u64,
    /// Sensor samples lost (sequence gaps).
    pub sensor_lost: u64,
    /// Robot state gaps.
    pub robot_gaps: u64,
    /// Robot states later than the hold gap: the cell began (or went on with) a controlled stop.
    #[serde(default)]
    pub robot_late_holds: u64,
    /// Times the robot held a cycle on a late reply of the cell (KUKA HOLDON) and the cell
    /// stepped on from where the robot held.
    #[serde(default)]
    pub late_reply_rebases: u64,
    /// Protective stops latched.
    pub protective_stops: u64,
}

/// The live state: one WebSocket message, and the body of `GET /api/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct TelemetryFrame {
    /// The server's telemetry sample counter (one per sample of the cell, shared by all
    /// clients; a client that skipped frames sees a gap).
    pub frame: u64,
    /// The robot cycle (IPOC) that produced this state.
    pub robot_sequence: u64,
    /// Server wall clock, Unix ms.
    pub server_time_unix_ms: u64,
    /// True on the simulated cell.
    pub simulated: bool,
    /// Mode and sub-state.
    pub mode: Mode,
    /// The last protective stop's cause, kept after the reset for display.
    pub last_stop: Option<Cause>,
    /// How the last guided sequence (calibration, verification, guiding, unload) ended, with
    /// its cause (`commanded`, `completed`, `protective_stop`, `fault`, `fit_failed`,
    /// `pose_timeout`); None before the first ended.
    #[serde(default)]
    pub last_exit: Option<Cause>,
    /// The space limit braking or blocking motion right now (`workspace`, `keep_out`,
    /// `joint_limit`, `joint_speed`, `singularity`, `unreachable`), if any.
    #[serde(default)]
    pub motion_limit: Option<Cause>,
    /// The guided part's speed cap near a mounting face, mm/s (None: not guiding near one): the
    /// approach slows as the gap closes (`[cell] approach_slow_time_s`).
    #[serde(default)]
    pub approach_speed_cap_mm_per_s: Option<f64>,
    /// Measured joints, degrees.
    pub joints_deg: Option<[f64; 6]>,
    /// Tool pose in base.
    pub tool_pose_in_base: Option<WirePose>,
    /// Flange pose in base.
    pub flange_pose_in_base: Option<WirePose>,
    /// Newest raw sensor reading, sensor frame.
    pub raw_wrench_in_sensor: Option<WireWrench>,
    /// Compensated external wrench, tool frame (None without calibration).
    pub external_wrench_in_tool: Option<WireWrench>,
    /// Filtered external wrench that drives motion, tool frame.
    pub filtered_wrench_in_tool: Option<WireWrench>,
    /// Commanded TCP twist after all limits, base frame.
    pub commanded_twist_in_base: WireTwist,
    /// Motion conditions.
    pub supervisor: SupervisorFlags,
    /// Who holds the control lease.
    pub lease_holder: Option<String>,
    /// SHA-256 of the settings in force (their JSON, as `GET /api/settings` answers), hex: the
    /// same text a settings proposal and its confirmation carry.
    pub settings_checksum: String,
    /// Running calibration stage.
    pub calibration_progress: Option<CalibrationProgress>,
    /// The accepted offset stage.
    pub offset_calibration: Option<FitSummary>,
    /// The accepted fixture stage.
    pub fixture_calibration: Option<FitSummary>,
    /// The accepted payload stage.
    pub payload_calibration: Option<FitSummary>,
    /// A fit waiting for accept or reject.
    pub pending_calibration: Option<FitSummary>,
    /// The stored id of the pending fit, to name in the decision (None while the fit is not
    /// yet stored, a moment after it appears, and when no fit is pending).
    #[serde(default)]
    pub pending_calibration_id: Option<i64>,
    /// Why the last fit failed.
    pub calibration_failure: Option<String>,
    /// Mounted loads.
    pub mounted: MountedLoads,
    /// Residual at the last verified rest, tool frame.
    pub residual_at_rest_in_tool: Option<WireWrench>,
    /// Unload progress.
    pub unload: Option<UnloadProgress>,
    /// The part is confirmed fastened to the structure.
    pub fastened: bool,
    /// The open assembly session, if any.
    pub open_assembly_id: Option<i64>,
    /// Counters.
    pub counters: CellCounters,
    /// Last cycle's compute time, µs.
    pub cycle_last_us: f64,
    /// Largest cycle compute time since start, µs.
    pub cycle_max_us: f64,
    /// Ground truth of the simulated cell (what a technician at the cell would see); absent
    /// on real hardware.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<SimFlags>,
}

/// What a technician sees at the simulated cell: ground truth of the simulation, not a
/// measurement of the control system (only on the simulated cell).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SimFlags {
    /// The payload is clamped on the fixture (carried by the arm).
    pub payload_on_arm: bool,
    /// Every locating pin is inside its hole.
    pub pins_engaged: bool,
    /// The part is in place for fastening (pins engaged, or on the face of a pinless structure).
    pub seated: bool,
    /// The part is fastened to the structure.
    pub fastened: bool,
    /// Some contact point or pin touches.
    pub in_contact: bool,
    /// Weight carried by the structure (face, pins and fasteners), N.
    pub structure_support_n: f64,
    /// Weight carried by the arm through the sensor, N.
    pub arm_support_n: f64,
    /// The payload's pose (on the arm or on the structure), if there is a payload.
    pub payload_pose_in_base: Option<WirePose>,
}

/// The answer to a technician's act on the simulated cell (`POST /api/sim/...`): the durable
/// audit record and what the cell shows afterwards.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SimActAck {
    /// The audit-trail sequence number of the act.
    pub audit_seq: i64,
    /// The simulated cell once the act took effect.
    pub sim: SimFlags,
}

/// A locating pin on the simulated mounting face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SimPin {
    /// Pin axis on the face (face frame x, y), mm.
    pub position_on_face_mm: [f64; 2],
    /// Radius, mm.
    pub radius_mm: f64,
    /// Height above the face, mm.
    pub length_mm: f64,
    /// The 45° lead-in chamfer at its tip, mm (a hole off the axis by less meets the cone and
    /// is centred by a push along the pin).
    #[serde(default)]
    pub chamfer_mm: f64,
}

/// The simulated satellite structure as configured (`GET /api/sim/structure`): where its
/// mounting face is and where the payload sits once on the pins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SimStructure {
    /// The face frame in the base frame: origin on the face, +z its outward normal.
    pub face_pose_in_base: WirePose,
    /// Half size of the face along its x and y, mm.
    pub half_extent_mm: [f64; 2],
    /// The locating pins.
    pub pins: Vec<SimPin>,
    /// The payload frame when the part is seated on the pins, base frame.
    pub payload_seated_pose_in_base: Option<WirePose>,
    /// The payload frame in the tool frame while it is clamped on the fixture: where the
    /// fixture grips the part (the fixture's clearance from a part on the structure is measured
    /// from here).
    #[serde(default)]
    pub payload_in_tool: Option<WirePose>,
}
