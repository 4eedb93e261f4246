//! Robot kinematics: the trait the rest of the product speaks, and (in submodules) the
//! six-axis arm model loaded from a robot description file.
//!
//! Joint angles are radians in the model's own convention; the KUKA A1..A6 sign and zero mapping
//! is part of the robot description, applied at the RSI edge.

use nalgebra::{Isometry3, Matrix6};

pub mod jacobian;
pub mod kuka_flange;
pub mod model;
pub mod opw;

pub use jacobian::LimitMargins;
pub use model::{ArmGeometry, JointSpec, RobotModel, RobotModelError};
pub use opw::ChainFrames;

/// Six joint positions, radians.
pub type JointPositions = [f64; 6];

/// Why a kinematic query could not be answered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The target pose is out of the arm's reach.
    #[error(
        "target is out of reach: wrist centre {distance_m:.3} m from the shoulder, reach {reach_m:.3} m"
    )]
    OutOfReach {
        /// Distance from the shoulder axis to the wrist centre, m.
        distance_m: f64,
        /// Largest reachable distance, m.
        reach_m: f64,
    },
    /// No solution respects the joint limits.
    #[error(
        "no inverse-kinematics solution within joint limits (closest violates joint A{joint} by {excess_deg:.2} deg)"
    )]
    JointLimits {
        /// 1-based axis number.
        joint: usize,
        /// How far the closest solution is outside the limit, degrees.
        excess_deg: f64,
    },
    /// The pose is at (or too near) a singularity, where the solution is not unique or not stable.
    #[error("pose is singular ({which}); distance measure {measure:.2e}")]
    Singular {
        /// Which singularity: "wrist", "elbow" or "shoulder".
        which: &'static str,
        /// The value that tripped the check (e.g. |sin A5|).
        measure: f64,
    },
    /// An input was NaN or infinite.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
}

/// What the calibration planner, the cell and the HMI need of an arm.
pub trait Kinematics {
    /// The flange pose in the robot base frame for the given joints: the model's flange frame,
    /// Z out of the flange face (`flange_z_out`, ROS-I `tool0`), not KUKA's X-out `$FLANGE`
    /// (see [`kuka_flange`]).
    fn base_from_flange(&self, joints: &JointPositions) -> Isometry3<f64>;

    /// The joints that put the flange at `base_from_flange`, choosing the solution nearest
    /// `near` (usually the current joints).
    fn inverse(
        &self,
        base_from_flange: &Isometry3<f64>,
        near: &JointPositions,
    ) -> Result<JointPositions, KinematicsError>;

    /// The geometric Jacobian of the flange in the base frame: rows are (v, ω), columns joints.
    fn jacobian(&self, joints: &JointPositions) -> Matrix6<f64>;

    /// True when every joint is inside its limits.
    fn within_limits(&self, joints: &JointPositions) -> bool;

    /// The points the arm's link capsules run between, base frame, m: shoulder, elbow, wrist
    /// centre, flange. None: the arm has no link model (its links are not checked).
    fn chain_points(&self, _joints: &JointPositions) -> Option<[nalgebra::Vector3<f64>; 4]> {
        None
    }
}
