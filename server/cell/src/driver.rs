//! The two driver traits the cell thread is written against.
//!
//! One control cycle, as the robot clocks it:
//! ```text
//!   RobotLink::wait_state ──▶ RobotState (measured joints, pose, timestamp)
//!   WrenchSensor::poll    ──▶ every WrenchSample that arrived since the last poll, oldest first
//!          … the cell computes …
//!   RobotLink::send_command(RobotCommand) — exactly once per received state
//! ```
//! Implemented by the simulated cell and by the real wire drivers (RSI, Net F/T). All timestamps
//! are nanoseconds on one monotonic clock shared by both drivers of a cell ([`CellClock`]), so the
//! age of a sensor sample is `state.timestamp_ns - sample.timestamp_ns`: the simulated cell uses
//! its simulated time, hardware uses a process-wide monotonic clock.

use featherlift_core::{JointPositions, Wrench};
use nalgebra::Isometry3;
use std::time::Duration;

/// A monotonic nanosecond clock shared by the drivers of one cell.
pub trait CellClock: Send + Sync {
    /// Nanoseconds since an arbitrary fixed origin; never decreases.
    fn now_ns(&self) -> u64;
}

/// What the robot reported at the start of a cycle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotState {
    /// The robot's own cycle counter (RSI IPOC; the simulated cell's tick). Echoed in the reply.
    pub sequence: u64,
    /// When the state was received, on the cell clock, ns.
    pub timestamp_ns: u64,
    /// Measured joint positions (RSI AIPos), radians, model convention.
    pub joints_rad: JointPositions,
    /// Joint setpoints the controller is interpolating to (RSI ASPos), if reported.
    pub setpoint_joints_rad: Option<JointPositions>,
    /// Measured flange pose in the robot base frame, the model's Z-out flange frame (RSI `RIst`,
    /// converted from `$TOOL` in `$BASE` and KUKA's X-out `$FLANGE`), if reported.
    pub base_from_flange: Option<Isometry3<f64>>,
    /// The robot's count of late replies (RSI Delay D), if reported.
    pub late_reply_count: Option<u64>,
}

/// The answer to one robot state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", content = "joints_rad", rename_all = "snake_case")]
pub enum RobotCommand {
    /// Keep the arm where it is commanded now (zero increment / last absolute target).
    Hold,
    /// Move the joints to these absolute positions this cycle (radians, model convention).
    /// The driver turns them into the wire's corrections (absolute AK relative to the latched
    /// start position, or relative increments).
    JointTarget(JointPositions),
    /// Ask the robot controller to stop the RSI motion (RSI `Stop` element) and hold.
    Stop,
}

/// Why a robot link could not deliver a state or take a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// No state arrived before the deadline.
    #[error("no robot state within {waited_ms} ms")]
    Timeout {
        /// How long the call waited, ms.
        waited_ms: u64,
    },
    /// A datagram arrived but could not be used.
    #[error("malformed robot state: {reason}")]
    Malformed {
        /// What was wrong with it.
        reason: String,
    },
    /// The link is closed (socket error, robot broke off, simulation ended).
    #[error("robot link closed: {reason}")]
    Closed {
        /// Why.
        reason: String,
    },
    /// `send_command` was called without a state to answer.
    #[error("no robot state to answer")]
    NothingToAnswer,
}

/// The robot side of a cell. The robot clocks the loop: `wait_state` returns when the robot's
/// next cycle begins, and the cell must answer with `send_command` well inside the cycle.
pub trait RobotLink: Send {
    /// Blocks until the next robot state or `timeout`.
    fn wait_state(&mut self, timeout: Duration) -> Result<RobotState, LinkError>;
    /// Answers the state last returned by `wait_state`. Called exactly once per state.
    fn send_command(&mut self, command: &RobotCommand) -> Result<(), LinkError>;
    /// The robot's nominal cycle (4 ms for RSI IPO_FAST, 12 ms for IPO).
    fn cycle(&self) -> Duration;

    /// The cell clock the states are stamped with, now, ns, where the link has one (a gap is
    /// then measured on it rather than on the wall clock; see [`CellClock`]).
    fn clock_now_ns(&self) -> Option<u64> {
        None
    }
}

/// One force/torque sample as the sensor delivered it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WrenchSample {
    /// The sensor's sequence number (RDT rdt_sequence), wrapping.
    pub sequence: u32,
    /// When it was received, on the cell clock, ns.
    pub timestamp_ns: u64,
    /// The reading in the sensor frame, N and N·m, software bias already applied if configured.
    pub wrench_in_sensor: Wrench,
    /// The sensor's status word; 0 is healthy, anything else must stop the arm.
    pub status: u32,
}

impl WrenchSample {
    /// Status bit 31 (ATI Net F/T's system status code, the device's bit map): error summary.
    pub const STATUS_ERROR_SUMMARY: u32 = 1 << 31;
    /// Status bit 17: transducer saturation or A/D error.
    pub const STATUS_SATURATION: u32 = 1 << 17;
}

/// Why the sensor could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorError {
    /// The sensor link is closed.
    #[error("sensor link closed: {reason}")]
    Closed {
        /// Why.
        reason: String,
    },
}

/// The force/torque sensor side of a cell.
pub trait WrenchSensor: Send {
    /// Hands every sample received since the last call to `sink`, oldest first, without blocking.
    /// Returns how many were handed over. Never allocates in steady state.
    fn poll(&mut self, sink: &mut dyn FnMut(&WrenchSample)) -> Result<usize, SensorError>;
}
