//! The cell's mode state machine: the modes with the data each needs ([`Mode`], inline so a
//! change never allocates), and the changes of mode that are not commands: activation on the
//! first robot state or a re-arm, the latch of a protective stop or fault (the first cause is
//! kept, the enabling revoked, the arm held), and leaving a guided sequence, which records how it
//! ended (`last_exit`).
//!
//! ```text
//!  Disconnected ─first state─▶ Idle ─command─▶ Calibrating / Verifying / Guiding / Unloading
//!     any ─latch─▶ Stopped(cause) / Faulted(cause) ─ResetStop (re-arm)─▶ Idle
//! ```
//! A latch holds the arm at once (a controlled stop under way ends there); a loss of fresh
//! robot or sensor data before it brakes with the controlled stop ([`super::motion`]).

use super::controller::{Controller, Target};
use super::events::{ExitCause, ModeExit, SequenceMode};
use super::sequences::{CalibrationRun, VerificationRun};
use super::snapshot::{FaultCause, GuidingSubMode, StopCause};
use super::unloading::UnloadRun;
use featherlift_core::Twist;

/// The cell's mode with the data each mode needs (inline, so a mode change never allocates).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    Disconnected,
    Idle,
    Calibrating(CalibrationRun),
    Verifying(VerificationRun),
    Guiding {
        sub_mode: GuidingSubMode,
        speed_scale: f64,
    },
    Unloading(UnloadRun),
    Stopped(StopCause),
    Faulted(FaultCause),
}

impl Mode {
    /// The guided sequence this mode is, if it is one (its end is recorded).
    pub(crate) fn sequence(&self) -> Option<SequenceMode> {
        match self {
            Mode::Calibrating(_) => Some(SequenceMode::Calibrating),
            Mode::Verifying(_) => Some(SequenceMode::Verifying),
            Mode::Guiding { .. } => Some(SequenceMode::HandGuiding),
            Mode::Unloading(_) => Some(SequenceMode::Unloading),
            _ => None,
        }
    }

    /// Modes in which the arm may be commanded to move (watchdogs stop rather than hold).
    pub(crate) fn is_active(&self) -> bool {
        matches!(
            self,
            Mode::Calibrating(_) | Mode::Verifying(_) | Mode::Guiding { .. } | Mode::Unloading(_)
        )
    }
}

impl Controller {
    /// (Re)activation: the first command equals the measured position, then Idle.
    pub(crate) fn activate(&mut self) {
        // Only from Disconnected or a latched stop (re-arm): never ends a sequence.
        debug_assert!(self.mode.sequence().is_none());
        if let (Some(state), Some(tool)) = (self.robot, self.measured_tool) {
            self.target = Some(Target {
                joints: state.joints_rad,
                base_from_tool: tool,
            });
            self.limiter.reset();
            self.twist = Twist::ZERO;
            self.mode = Mode::Idle;
        }
    }

    /// Latches a protective stop (the first cause is kept; a later one never overwrites it).
    pub(crate) fn latch(&mut self, cause: StopCause) {
        if matches!(
            self.mode,
            Mode::Stopped(_) | Mode::Faulted(_) | Mode::Disconnected
        ) {
            return;
        }
        self.leave(Mode::Stopped(cause), ExitCause::ProtectiveStop { cause });
        self.last_stop = Some(cause);
        self.counters.protective_stops += 1;
        self.hold();
        self.enabling.revoke();
    }

    /// Latches a fault (kept over a later protective stop or fault).
    pub(crate) fn fault(&mut self, cause: FaultCause) {
        if matches!(self.mode, Mode::Faulted(_)) {
            return;
        }
        self.leave(Mode::Faulted(cause), ExitCause::Fault { cause });
        self.hold();
        self.enabling.revoke();
    }

    /// Leaves the current mode for `next`. When the current mode is a guided sequence, its end
    /// is recorded with `cause`: every change of mode out of a sequence goes through here, so no
    /// sequence ends silently.
    pub(crate) fn leave(&mut self, next: Mode, cause: ExitCause) {
        if let Some(from) = self.mode.sequence() {
            self.last_exit = Some(ModeExit {
                from,
                cause,
                at_cycle: self.counters.cycles,
            });
        }
        self.mode = next;
    }
}
