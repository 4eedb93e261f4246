//! The cell thread: one dedicated OS thread per cell, clocked by the robot, running the typed
//! mode state machine (guiding, calibration, verification, unload) under the safety supervisor.
//!
//! ```text
//!  server ──CellHandle::command──▶ bounded queue ─┐        ┌─▶ snapshot (triple buffer)
//!                                                 ▼        │─▶ recording ring (bounded)
//!  RobotLink::wait_state ─▶ WrenchSensor::poll ─▶ CellLoop::cycle ─▶ RobotLink::send_command
//!                                      controller: supervisor → mode → motion stage
//! ```
//! Start a cell with [`spawn_cell`]; the [`api`] module is the whole contract the server codes
//! against. [`CellLoop`] runs the same cycles on the caller's thread (tests, benches).

pub mod api;
mod applied;
mod book;
mod braking;
mod causes;
pub mod cell_loop;
mod collision;
mod commands;
pub mod config;
mod controller;
mod crosscheck;
mod cycle_window;
mod estimation;
mod events;
mod fitting;
pub mod fixed_command;
mod holdon;
mod modes;
mod motion;
mod plausibility;
pub mod refusal;
mod refusal_reason;
pub mod replay;
mod ring;
mod sensor_stream;
mod sequences;
mod servo;
pub mod snapshot;
mod supervisor;
pub mod tape;
pub mod thread;
mod timing;
mod unloading;
mod view;

pub use api::{
    CellCommand, CellHandle, CommandAck, DeclaredLoad, MAX_CALIBRATION_POSES, PendingAnswer,
    SpawnError, spawn_cell,
};
pub use cell_loop::{CellLoop, CycleOutcome};
pub use config::{
    BoxInBase, CellConfig, CollisionSettings, MAX_KEEP_OUT_VOLUMES, SpaceLimits, SupervisionLimits,
    TimingLimits,
};
pub use crosscheck::likely_cause as likely_pose_mismatch_cause;
pub use crosscheck::likely_cause_key as likely_pose_mismatch_key;
pub use events::{ExitCause, LimitHit, ModeExit, SequenceMode};
pub use featherlift_core::Thresholds;
pub use featherlift_core::follow::{AxisLocks, LockFrame};
pub use fitting::CalibrationRecord;
pub use refusal::{Refusal, RefusalCode, Refused};
pub use refusal_reason::sample_reasons;
pub use snapshot::*;
