//! Replay: a recorded tape through a fresh controller, entry by entry, the way the cell loop
//! applied them, so that a recording's decisions can be compared with what this build decides.
//!
//! ```text
//!  TapeRecord ─▶ Replayer::apply ─▶ begin_cycle / on_sample / handle / on_robot_gap / fault
//!                                └─▶ Step: step() (a fit taken where the recording took one)
//!                                          ─▶ Replayed::Step { command, mode } to compare
//! ```
//! The controller has no clock and no I/O of its own: time is the robot states' timestamps, the
//! compute time is the recorded one, and the calibration fit (on its worker thread) is taken in
//! the step where the recording took it. The same inputs give the same decisions.

use super::api::SpawnError;
use super::config::CellConfig;
use super::controller::{Controller, FitGate};
use super::snapshot::{CellMode, CellSnapshot, FaultCause};
use super::tape::{TapeEntry, TapeRecord};
use crate::driver::RobotCommand;
use std::time::Duration;

/// What one applied entry decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Replayed {
    /// An input with no decision of its own.
    Input,
    /// A command: whether it was accepted.
    Command {
        /// Accepted (the recording says whether it was then).
        accepted: bool,
    },
    /// The end of a cycle.
    Step {
        /// The command to the robot.
        command: RobotCommand,
        /// The mode after the cycle.
        mode: CellMode,
        /// A fit was taken (as the recording said).
        fit_taken: bool,
    },
}

/// Why a tape cannot be replayed on from here.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The recording dropped entries here.
    #[error("the recording lost {entries} entries here: later decisions are not comparable")]
    Lost {
        /// How many.
        entries: u64,
    },
    /// A command entry without its command.
    #[error("command entry {number} has no command (lost from the recording)")]
    MissingCommand {
        /// The command's number.
        number: u64,
    },
}

/// A controller driven by a tape.
#[derive(Debug)]
pub struct Replayer {
    controller: Controller,
}

impl Replayer {
    /// A fresh controller for `config` at the robot's `cycle`, as the cell starts one.
    pub fn new(config: &CellConfig, cycle: Duration) -> Result<Self, SpawnError> {
        let mut controller = Controller::new(config, cycle)?;
        controller.fit_gate = FitGate::Replay { take: false };
        Ok(Self { controller })
    }

    /// Applies one recorded entry.
    pub fn apply(&mut self, record: &TapeRecord) -> Result<Replayed, ReplayError> {
        let c = &mut self.controller;
        match record.entry {
            TapeEntry::State(state) => c.begin_cycle(&state),
            TapeEntry::Sample(sample) => c.on_sample(&sample),
            TapeEntry::SensorLinkLost => c.fault(FaultCause::SensorLinkLost),
            TapeEntry::Command { number, .. } => {
                let command = record
                    .command
                    .ok_or(ReplayError::MissingCommand { number })?;
                let accepted = c.handle(command).is_ok();
                return Ok(Replayed::Command { accepted });
            }
            TapeEntry::Gap {
                waited_ms,
                since_last_state_ns,
            } => c.on_robot_gap(waited_ms, since_last_state_ns.map(Duration::from_nanos)),
            TapeEntry::Malformed => c.on_malformed_state(),
            TapeEntry::RobotLinkClosed => c.fault(FaultCause::RobotLinkLost),
            TapeEntry::Step(step) => {
                let command = if step.stepped {
                    c.fit_gate = FitGate::Replay {
                        take: step.fit_taken,
                    };
                    c.step()
                } else {
                    RobotCommand::Hold
                };
                if step.send_failed {
                    c.fault(FaultCause::RobotLinkLost);
                }
                c.end_cycle(Duration::from_nanos(step.compute_ns));
                return Ok(Replayed::Step {
                    command,
                    mode: c.mode(),
                    fit_taken: step.stepped && c.fit_taken,
                });
            }
            TapeEntry::Lost { entries } => return Err(ReplayError::Lost { entries }),
        }
        Ok(Replayed::Input)
    }

    /// The replayed controller's snapshot.
    pub fn snapshot(&self) -> CellSnapshot {
        self.controller.snapshot()
    }
}
