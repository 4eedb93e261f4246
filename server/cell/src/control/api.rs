//! The contract between the cell thread and the server: spawn a cell, send it commands, read
//! its latest snapshot, drain its recording, shut it down.
//!
//! ```text
//!  server (any thread, any number of clones of CellHandle)
//!    command(cmd) ── validate ──▶ bounded channel ──▶ cell thread (checked once per cycle)
//!         ◀── Ok(CommandAck) / Err(Refusal) ── one-slot reply channel ◀──┘
//!    snapshot()  ◀── triple buffer (the thread writes every cycle, never waits)
//!    drain_recording() ◀── bounded ring (the thread drops and counts when it is full)
//! ```
//! Nothing a handle does can block or delay a cycle: the thread only ever `try_recv`s, writes
//! the triple buffer and `try_send`s. A refusal's message is formatted on the caller's thread
//! (the cell thread only sends a `Copy` reason), so the cycle never allocates for it.

use super::config::CellConfig;
use super::fitting::CalibrationRecord;
use super::snapshot::RecordSample;
use super::snapshot::{CalibrationStage, CellMode, CellSnapshot, GuidingSubMode, LoadId};
use super::tape::{TapeIn, TapeRecord};
use super::thread::RealtimeSetup;
use crate::driver::{RobotLink, WrenchSensor};
use featherlift_core::JointPositions;
use featherlift_core::Thresholds;
use featherlift_core::settings::SettingsError;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Duration;

use super::fixed_command::validate;
pub(crate) use super::fixed_command::{FixedCommand, PosePlan};
pub use super::refusal::{Refusal, RefusalCode, Refused};

/// The most poses one calibration stage accepts.
pub const MAX_CALIBRATION_POSES: usize = 24;
/// How many commands may wait for the cell thread at once.
pub const COMMAND_QUEUE_CAPACITY: usize = 32;

/// A command to the cell. Each is answered with a [`CommandAck`] or a [`Refusal`] that says
/// precisely why not now; a refused command changes nothing.
#[derive(Debug, Clone, PartialEq)]
pub enum CellCommand {
    /// Latch a protective stop (always accepted, from anyone).
    ProtectiveStop,
    /// Clear a latched protective stop or fault. Re-arm only: the cell goes to Idle and nothing
    /// moves until a new sequence is started under a new enabling.
    ResetStop,
    /// Start the hold-to-run enabling for `holder_id` (the lease holder's session). Refused while
    /// another holder's enabling is alive.
    AcquireEnable {
        /// Who holds it.
        holder_id: u64,
    },
    /// Keep the enabling alive; it lapses when none arrives for 200 ms (then a new
    /// `AcquireEnable` is needed: a lapsed enabling never comes back by itself).
    EnablingHeartbeat {
        /// Must match the holder.
        holder_id: u64,
    },
    /// End the enabling now (the arm stands still).
    ReleaseEnable {
        /// Must match the holder.
        holder_id: u64,
    },
    /// Visit `poses` automatically (needs the enabling), settle, average, then fit.
    StartCalibration {
        /// Offset, fixture or payload.
        stage: CalibrationStage,
        /// Joint positions from the calibration pose planner, 1 (offset) or 3..=24.
        poses: Vec<JointPositions>,
    },
    /// Make the pending fit the active calibration for the mounted loads.
    AcceptCalibration,
    /// Discard the pending fit.
    RejectCalibration,
    /// Check the active calibration at rest (residual against Fmin/Mmin).
    StartVerification,
    /// Start following the hand.
    StartGuiding {
        /// How the hand wrench maps to motion.
        sub_mode: GuidingSubMode,
        /// Fraction of the speed limits, 0 < s ≤ 1.
        speed_scale: f64,
    },
    /// Stop following (decelerate to standstill, then Idle).
    StopGuiding,
    /// Hand the part's weight over to the structure over `duration_s`.
    StartUnload {
        /// Ramp duration, s (5..=600).
        duration_s: f64,
    },
    /// Freeze the unload ramp.
    PauseUnload,
    /// Continue the unload ramp.
    ResumeUnload,
    /// Go back to full support, then Idle.
    AbortUnload,
    /// Bumpless re-tare at verified standstill: fold the residual at rest into the offset.
    Retare,
    /// Replace the thresholds (refused while moving).
    SetThresholds(Thresholds),
    /// Declare which fixture and payload are mounted, with their declared masses (refused while
    /// moving). The masses are what the load plausibility check weighs the reading against.
    SetLoads {
        /// The fixture, if any.
        fixture: Option<DeclaredLoad>,
        /// The payload, if any.
        payload: Option<DeclaredLoad>,
    },
    /// The operator confirms the part is fastened to the structure (needed before unload).
    ConfirmFastened,
    /// The collision boxes of the mounted fixture and payload, tool frame (refused while moving,
    /// or when one would overlap an obstacle where the arm stands). They stay until declared
    /// again: the server sends them before each `SetLoads`.
    /// (Boxed: it is large; `submit` copies it into the fixed form off the cell thread.)
    SetCarriedShapes(Box<featherlift_core::geometry::CarriedShapes>),
    /// The rotational inertia of the mounted fixture + payload about their combined centre of
    /// mass, sensor axes, kg·m² (e.g. from the load library's box dimensions with
    /// `featherlift_core::inertial::RigidBodyInertia::solid_box`). Used with the calibrated mass
    /// and centre of mass to compensate the inertial wrench; cleared by `SetLoads`.
    SetLoadInertia {
        /// Inertia about the centre of mass, sensor axes, kg·m² (symmetric, finite).
        inertia_at_com_in_sensor: nalgebra::Matrix3<f64>,
    },
}

/// A load as the operator declares it: its library id and its declared mass.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DeclaredLoad {
    /// The load library's id.
    pub id: LoadId,
    /// The declared mass, kg (finite, in (0, 1000]).
    pub mass_kg: f64,
}

/// A successful answer: the mode right after the command took effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandAck {
    /// The cell's mode after the command.
    pub mode: CellMode,
}

/// Why a cell could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The configuration was not usable.
    #[error("invalid cell configuration: {0}")]
    InvalidThresholds(#[from] SettingsError),
    /// Another configuration value was not usable.
    #[error("invalid cell configuration: {field}: {reason}")]
    InvalidConfig {
        /// The field.
        field: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// The OS refused to start the thread.
    #[error("could not start the cell thread: {0}")]
    Thread(#[from] std::io::Error),
}

/// What travels to the cell thread: the validated, fixed-size form of a [`CellCommand`].
/// Deliberately unboxed: the cell thread must never free heap memory it did not allocate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Request {
    Command(FixedCommand),
    Shutdown,
}

/// A request and the slot its answer goes to.
#[derive(Debug)]
pub(crate) struct Envelope {
    pub(crate) request: Request,
    pub(crate) reply: SyncSender<Result<CommandAck, Refused>>,
}

/// The server's handle on one running cell. Cheap to clone; every method is safe to call from
/// any thread and never blocks the cell thread.
#[derive(Debug, Clone)]
pub struct CellHandle {
    pub(crate) commands: SyncSender<Envelope>,
    pub(crate) snapshots: Arc<Mutex<triple_buffer::Output<CellSnapshot>>>,
    pub(crate) recording: Arc<Mutex<Receiver<RecordSample>>>,
    pub(crate) tape: Arc<Mutex<Option<TapeIn>>>,
    /// The robot's cycle.
    pub(crate) cycle: Duration,
    pub(crate) thread: Arc<Mutex<Option<JoinHandle<()>>>>,
    pub(crate) calibration: Arc<Mutex<Option<CalibrationRecord>>>,
    /// What the cell thread's real-time set-up achieved, once it has started.
    pub(crate) realtime: Arc<OnceLock<RealtimeSetup>>,
    pub(crate) reply_timeout: Duration,
}

/// The answer slot of a submitted command.
#[derive(Debug)]
pub struct PendingAnswer {
    answer: Receiver<Result<CommandAck, Refused>>,
    timeout: Duration,
}

impl PendingAnswer {
    /// Waits for the answer (at most the handle's reply timeout, a few robot cycles).
    pub fn wait(self) -> Result<CommandAck, Refusal> {
        match self.answer.recv_timeout(self.timeout) {
            Ok(result) => result.map_err(Refusal::from),
            Err(RecvTimeoutError::Timeout) => Err(Refused::NoAnswer {
                waited_ms: self.timeout.as_millis() as u64,
            }
            .into()),
            Err(RecvTimeoutError::Disconnected) => Err(Refused::CellStopped.into()),
        }
    }

    /// Waits for the answer at most `timeout` (wall clock): for a caller that knows the cell
    /// runs on a clock of its own (in lockstep a busy host slows its cycles down).
    pub fn wait_within(self, timeout: Duration) -> Result<CommandAck, Refusal> {
        Self { timeout, ..self }.wait()
    }

    /// The answer if it has arrived, without waiting.
    pub fn try_answer(&self) -> Option<Result<CommandAck, Refusal>> {
        self.answer
            .try_recv()
            .ok()
            .map(|r| r.map_err(Refusal::from))
    }
}

/// Starts the cell thread for one robot and one sensor. The thread waits for the robot's first
/// state and holds position until commanded otherwise.
pub fn spawn_cell(
    link: Box<dyn RobotLink>,
    sensor: Box<dyn WrenchSensor>,
    config: CellConfig,
) -> Result<CellHandle, SpawnError> {
    super::thread::spawn(link, sensor, config)
}

impl CellHandle {
    /// Validates `cmd`, queues it for the cell thread and waits (a few robot cycles at most) for
    /// its answer. Never blocks the cycle: a full queue is refused with `busy`.
    pub fn command(&self, cmd: CellCommand) -> Result<CommandAck, Refusal> {
        self.submit(cmd)?.wait()
    }

    /// Validates and queues `cmd` without waiting; the answer arrives in the returned slot once
    /// the cell thread has taken the command (at its next cycle). For callers that cannot block
    /// (an async task polling it, or a test running the cycles itself).
    pub fn submit(&self, cmd: CellCommand) -> Result<PendingAnswer, Refusal> {
        let fixed = validate(cmd).map_err(Refusal::from)?;
        let (reply, answer) = std::sync::mpsc::sync_channel(1);
        let envelope = Envelope {
            request: Request::Command(fixed),
            reply,
        };
        match self.commands.try_send(envelope) {
            Ok(()) => Ok(PendingAnswer {
                answer,
                timeout: self.reply_timeout,
            }),
            Err(TrySendError::Full(_)) => Err(Refused::Busy.into()),
            Err(TrySendError::Disconnected(_)) => Err(Refused::CellStopped.into()),
        }
    }

    /// What the cell thread's real-time set-up achieved (SCHED_FIFO priority, locked memory,
    /// warnings): `None` until the thread has started, and for a [`super::CellLoop`] run by
    /// its caller.
    pub fn realtime(&self) -> Option<RealtimeSetup> {
        self.realtime.get().cloned()
    }

    /// The latest snapshot the cell thread published.
    pub fn snapshot(&self) -> CellSnapshot {
        match self.snapshots.lock() {
            Ok(mut output) => *output.read(),
            Err(poisoned) => *poisoned.into_inner().read(),
        }
    }

    /// The full result of the last calibration fit (raw samples, the core's fit with residuals
    /// per pose, standard errors and verdict), for the server to store. Written by the fit
    /// worker, never by the cell thread.
    pub fn last_calibration(&self) -> Option<CalibrationRecord> {
        match self.calibration.lock() {
            Ok(slot) => slot.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    /// Moves up to `max` recorded samples (oldest first) into `out`; returns how many.
    pub fn drain_recording(&self, out: &mut Vec<RecordSample>, max: usize) -> usize {
        let Ok(ring) = self.recording.lock() else {
            return 0;
        };
        let mut moved = 0;
        while moved < max {
            match ring.try_recv() {
                Ok(sample) => {
                    out.push(sample);
                    moved += 1;
                }
                Err(_) => break,
            }
        }
        moved
    }

    /// The robot's cycle (what a replay's controller must be built with).
    pub fn cycle(&self) -> Duration {
        self.cycle
    }

    /// Moves up to `max` tape entries (oldest first) into `out`; returns how many (0 when the
    /// cell records no tape: [`super::config::CellConfig::tape_capacity`]).
    pub fn drain_tape(&self, out: &mut Vec<TapeRecord>, max: usize) -> usize {
        match self.tape.lock() {
            Ok(mut tape) => tape.as_mut().map_or(0, |t| t.drain(out, max)),
            Err(_) => 0,
        }
    }

    /// Commands standstill (the thread answers its current state with Hold, then stops the RSI
    /// motion), stops the thread and waits for it.
    pub fn shutdown(self) {
        let (reply, _answer) = std::sync::mpsc::sync_channel(1);
        // A blocking send: shutdown must get through even when the queue is momentarily full.
        let _ = self.commands.send(Envelope {
            request: Request::Shutdown,
            reply,
        });
        let handle = match self.thread.lock() {
            Ok(mut slot) => slot.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        };
        if let Some(handle) = handle {
            let _ = handle.join();
        }
    }
}
