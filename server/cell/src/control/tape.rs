//! The controller's tape: every input the cell loop hands the controller, in the order it hands
//! them, and the decision of every cycle. A recording of it replays through a fresh controller
//! ([`super::replay`]) to the same decisions.
//!
//! ```text
//!  cell thread:  state ─▶ samples… ─▶ commands… ─▶ step ─▶ send ─▶ end of cycle
//!                  │          │            │          └──────┴──────▶ TapeEntry::Step
//!                  ▼          ▼            ▼
//!          TapeEntry::State  ::Sample   ::Command (marker) + the FixedCommand on its own ring
//!  both rings bounded: full ─▶ dropped, counted, and a TapeEntry::Lost before the next entry
//!  server:  CellHandle::drain_tape ─▶ TapeRecord (entry + its command) ─▶ the session's MCAP
//! ```
//! The entries are plain `Copy` data (commands, the one large kind, travel on a ring of their
//! own so a sample does not carry a command's size), sent with `try_send`: the thread never
//! waits or allocates for the tape. Off by default ([`super::config::CellConfig::tape_capacity`]
//! 0); the server turns it on to record.

use super::fixed_command::FixedCommand;
use super::snapshot::CellMode;
use crate::driver::{RobotCommand, RobotState, WrenchSample};
use featherlift_core::{Twist, Wrench};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

/// The command ring beside a tape holds a sixteenth of the tape's entries, at least this many
/// (commands are few beside a cycle's state, samples and step).
pub const TAPE_COMMAND_MIN_CAPACITY: usize = 64;

/// One entry of the tape, in the order the cell loop applied it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TapeEntry {
    /// A robot state arrived (`Controller::begin_cycle`).
    State(RobotState),
    /// A force/torque sample, as the sensor delivered it.
    Sample(WrenchSample),
    /// The sensor link failed while polling.
    SensorLinkLost,
    /// A command was handled (the command itself is the [`TapeRecord`]'s).
    Command {
        /// Whether the controller accepted it.
        accepted: bool,
        /// Its number on the command ring (pairs the entry with its command).
        number: u64,
    },
    /// No robot state within the wait.
    Gap {
        /// How long the link waited, ms.
        waited_ms: u64,
        /// Since the last state, ns (None: none yet).
        since_last_state_ns: Option<u64>,
    },
    /// A datagram came that could not be used.
    Malformed,
    /// The robot link closed (no state this cycle).
    RobotLinkClosed,
    /// The cycle's decision.
    Step(StepEntry),
    /// Entries the full ring dropped before this one: a replay stops comparing here.
    Lost {
        /// How many.
        entries: u64,
    },
}

/// The end of an answered cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEntry {
    /// The command sent to the robot.
    pub command: RobotCommand,
    /// False when the loop was shutting down and held without computing a step.
    pub stepped: bool,
    /// A finished calibration fit was taken in this step.
    pub fit_taken: bool,
    /// Sending the command failed (the link is lost).
    pub send_failed: bool,
    /// The cycle's compute time, ns (state received → command sent).
    pub compute_ns: u64,
    /// What the cycle left behind, for viewers (not an input of a replay).
    #[serde(skip)]
    pub view: Option<CycleView>,
}

/// What a cycle left behind, for viewers of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleView {
    /// The mode after the cycle.
    pub mode: CellMode,
    /// The measured tool pose, base frame.
    pub base_from_tool: Option<Isometry3<f64>>,
    /// The external wrench, tool frame.
    pub external_wrench_in_tool: Option<Wrench>,
    /// The commanded twist, base frame.
    pub commanded_twist_in_base: Twist,
}

/// A drained tape entry with the command it marks (only for [`TapeEntry::Command`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TapeRecord {
    /// The entry.
    #[serde(flatten)]
    pub entry: TapeEntry,
    /// The command, for a command entry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<FixedCommand>,
}

/// The cell thread's end of the tape.
#[derive(Debug)]
pub(crate) struct TapeOut {
    entries: SyncSender<TapeEntry>,
    commands: SyncSender<(u64, FixedCommand)>,
    /// The next command's number.
    next_command: u64,
    /// Entries dropped since the last one that went through.
    pending_lost: u64,
    /// Every entry dropped since the start.
    pub(crate) lost_total: u64,
}

/// The server's end of the tape.
#[derive(Debug)]
pub(crate) struct TapeIn {
    entries: Receiver<TapeEntry>,
    commands: Receiver<(u64, FixedCommand)>,
    /// A command taken off the ring ahead of its entry.
    ahead: Option<(u64, FixedCommand)>,
}

/// A tape of `capacity` entries (None for 0: no tape).
pub(crate) fn tape(capacity: usize) -> Option<(TapeOut, TapeIn)> {
    if capacity == 0 {
        return None;
    }
    let (entries_tx, entries) = std::sync::mpsc::sync_channel(capacity);
    let command_capacity = (capacity / 16).max(TAPE_COMMAND_MIN_CAPACITY);
    let (commands_tx, commands) = std::sync::mpsc::sync_channel(command_capacity);
    let out = TapeOut {
        entries: entries_tx,
        commands: commands_tx,
        next_command: 0,
        pending_lost: 0,
        lost_total: 0,
    };
    Some((
        out,
        TapeIn {
            entries,
            commands,
            ahead: None,
        },
    ))
}

impl TapeOut {
    /// Puts `entry` on the tape, after a [`TapeEntry::Lost`] when entries were dropped before.
    pub(crate) fn put(&mut self, entry: TapeEntry) {
        if self.pending_lost > 0 {
            let lost = TapeEntry::Lost {
                entries: self.pending_lost,
            };
            if self.entries.try_send(lost).is_err() {
                self.drop_one();
                return;
            }
            self.pending_lost = 0;
        }
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
            self.entries.try_send(entry)
        {
            self.drop_one();
        }
    }

    /// Puts a handled command on the tape: the command on its ring, then its numbered entry.
    /// A command whose entry is dropped is skipped by the reader (no entry has its number).
    pub(crate) fn put_command(&mut self, command: &FixedCommand, accepted: bool) {
        let number = self.next_command;
        self.next_command += 1;
        if self.commands.try_send((number, *command)).is_err() {
            self.drop_one();
            return;
        }
        self.put(TapeEntry::Command { accepted, number });
    }

    fn drop_one(&mut self) {
        self.pending_lost += 1;
        self.lost_total += 1;
    }
}

impl TapeIn {
    /// Moves up to `max` entries into `out`, each command entry with its command; returns how
    /// many. Commands whose entry was dropped are skipped; a command entry whose command was
    /// dropped comes with none (a reader stops at the Lost entry before it anyway).
    pub(crate) fn drain(&mut self, out: &mut Vec<TapeRecord>, max: usize) -> usize {
        let mut moved = 0;
        while moved < max {
            let Ok(entry) = self.entries.try_recv() else {
                break;
            };
            let command = match entry {
                TapeEntry::Command { number, .. } => self.command_numbered(number),
                _ => None,
            };
            out.push(TapeRecord { entry, command });
            moved += 1;
        }
        moved
    }

    /// The command numbered `number`: the ones before it lost their entries. Its command is
    /// on the ring already (it was sent before its entry).
    fn command_numbered(&mut self, number: u64) -> Option<FixedCommand> {
        loop {
            let (n, command) = match self.ahead.take() {
                Some(held) => held,
                None => self.commands.try_recv().ok()?,
            };
            if n == number {
                return Some(command);
            }
            if n > number {
                self.ahead = Some((n, command));
                return None;
            }
        }
    }
}
