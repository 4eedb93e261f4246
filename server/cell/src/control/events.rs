//! What the cell reports about why motion ended or is held: the end of every guided sequence
//! ([`ModeExit`], never silent) and the space limit that brakes or blocks motion right now
//! ([`LimitHit`]). Plain `Copy` data carried in the [`super::CellSnapshot`].
//!
//! ```text
//!  controller leaves Calibrating / Verifying / HandGuiding / Unloading ─▶ ModeExit { from, cause }
//!  motion stage brakes or refuses a step ─▶ LimitHit (this cycle) ─▶ snapshot.motion_limit
//! ```

use super::snapshot::{FaultCause, StopCause};

/// The guided sequences whose end is always recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceMode {
    /// A calibration stage.
    Calibrating,
    /// Verification at rest.
    Verifying,
    /// Hand guiding.
    HandGuiding,
    /// Gravity unload.
    Unloading,
}

/// Why a guided sequence ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExitCause {
    /// The operator's command ended it (the command's snake_case name, e.g. "stop_guiding",
    /// "accept_calibration", "reject_calibration", "set_loads").
    Commanded {
        /// Which command.
        command: &'static str,
    },
    /// The sequence ran to its end (verification measured; an aborted unload is back at full
    /// support).
    Completed,
    /// A protective stop latched (the same cause as in the mode).
    ProtectiveStop {
        /// The stop's cause.
        cause: StopCause,
    },
    /// A fault latched.
    Fault {
        /// The fault's cause.
        cause: FaultCause,
    },
    /// The calibration fit failed (the reason is in `calibration_failure`).
    FitFailed,
    /// A calibration pose was not reached within the allowed enabled-motion time; the run was
    /// abandoned and the arm holds where it is.
    PoseTimeout {
        /// The pose (0-based).
        pose_index: usize,
        /// The allowed enabled-motion time per pose, s.
        limit_s: f64,
        /// Distance still to go, m.
        distance_m: f64,
        /// Rotation still to go, rad.
        angle_rad: f64,
        /// The space limit that held the arm back, if one did.
        held_by: Option<LimitHit>,
    },
}

/// The last end of a guided sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeExit {
    /// The sequence that ended.
    pub from: SequenceMode,
    /// Why.
    pub cause: ExitCause,
    /// The cell's cycle counter when it ended.
    pub at_cycle: u64,
}

/// A space limit that braked or blocked the motion of the last cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LimitHit {
    /// The TCP is at (or braking for) a face of the workspace box.
    Workspace {
        /// Base axis 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// The upper face (max) rather than the lower one.
        upper: bool,
    },
    /// The TCP is at (or braking for) a keep-out volume.
    KeepOut {
        /// Index of the volume in the configuration.
        index: usize,
    },
    /// A joint is at (or braking for) its limit minus the margin.
    JointLimit {
        /// Joint index, 0-based (A1 = 0).
        joint: usize,
        /// The upper limit rather than the lower one.
        upper: bool,
        /// The joint's commanded position, rad.
        position_rad: f64,
        /// The limit with the margin applied, rad.
        limit_rad: f64,
    },
    /// The step would need a joint faster than its limit (an IK branch flip).
    JointSpeed {
        /// Joint index, 0-based.
        joint: usize,
    },
    /// The Jacobian's condition number is at the hold threshold and the step goes further in.
    Singularity {
        /// The condition number of the step.
        condition: f64,
        /// The hold threshold.
        hold_condition: f64,
    },
    /// No inverse-kinematics solution near the last command.
    Unreachable,
    /// A carried box or arm link would end closer than its margin to an obstacle.
    Collision {
        /// The carried box or arm link.
        shape: featherlift_core::geometry::ShapeName,
        /// The obstacle.
        obstacle: featherlift_core::geometry::ShapeName,
        /// The step's signed distance, m (negative: overlap).
        distance_m: f64,
        /// The margin of the pair, m.
        margin_m: f64,
    },
}
