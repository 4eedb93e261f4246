//! The robot state against the configured model, every cycle.
//!
//! - Joints outside the model's limits: the state is impossible for the model, a fault
//!   ([`FaultCause::JointOutsideLimits`]), never "within limits".
//! - The controller's reported flange pose (`RIst`, converted by the driver from `$TOOL` in
//!   `$BASE` and KUKA's X-out `$FLANGE` to the model's Z-out flange frame) against the forward
//!   kinematics of the reported joints: beyond 1 mm / 0.1° the model, the frames or the
//!   settings disagree with the controller. Arming (acquiring the enabling, re-arming a stop) is
//!   refused, naming the difference and its likely cause, and a motion in progress latches
//!   [`StopCause::KinematicMismatch`].

use super::controller::Controller;
use super::refusal::Refused;
use super::snapshot::{FaultCause, StopCause};
use crate::driver::RobotState;
use featherlift_core::kinematics::kuka_flange::pose_distance_mm_deg;

/// The reported and the modelled flange pose must agree within this, mm.
pub(crate) const POSE_TOLERANCE_MM: f64 = 1.0;
/// The reported and the modelled flange orientation must agree within this, degrees.
pub(crate) const POSE_TOLERANCE_DEG: f64 = 0.1;

/// A reported pose that disagrees with the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PoseMismatch {
    pub(crate) position_mm: f64,
    pub(crate) rotation_deg: f64,
}

impl PoseMismatch {
    /// What most likely makes the controller and the model disagree.
    pub(crate) fn likely_cause(&self) -> &'static str {
        likely_cause(self.position_mm, self.rotation_deg)
    }
}

/// The likeliest cause of a difference of `position_mm` and `rotation_deg`.
pub fn likely_cause(position_mm: f64, rotation_deg: f64) -> &'static str {
    match likely_cause_key(position_mm, rotation_deg) {
        "frame_convention" => {
            "frame convention: a 90 deg turn at the flange is KUKA's X-out $FLANGE read as the \
             model's Z-out flange (or the reverse)"
        }
        "robot_geometry" => {
            "robot geometry (the model's link lengths) or the $BASE origin (kuka_base)"
        }
        "tool_base_orientation" => "the $TOOL or $BASE orientation (kuka_tool, kuka_base)",
        _ => "the $TOOL or $BASE setting (kuka_tool, kuka_base) or the robot model",
    }
}

/// The likeliest cause of a difference as a stable key: `frame_convention`, `robot_geometry`,
/// `tool_base_orientation` or `tool_base_or_model`.
pub fn likely_cause_key(position_mm: f64, rotation_deg: f64) -> &'static str {
    if (rotation_deg - 90.0).abs() < 1.0 && position_mm <= POSE_TOLERANCE_MM {
        "frame_convention"
    } else if rotation_deg <= POSE_TOLERANCE_DEG {
        "robot_geometry"
    } else if position_mm <= POSE_TOLERANCE_MM {
        "tool_base_orientation"
    } else {
        "tool_base_or_model"
    }
}

impl Controller {
    /// Checks `state` against the model; false when it faulted the cell.
    pub(crate) fn cross_check(&mut self, state: &RobotState) -> bool {
        let q = &state.joints_rad;
        if !self.kinematics.within_limits(q) {
            let s = &self.space;
            let axis = (0..6)
                .find(|&i| q[i] < s.joint_min_rad[i] || q[i] > s.joint_max_rad[i])
                .unwrap_or(0);
            self.fault(FaultCause::JointOutsideLimits {
                axis: axis + 1,
                value_deg: q[axis].to_degrees(),
                min_deg: s.joint_min_rad[axis].to_degrees(),
                max_deg: s.joint_max_rad[axis].to_degrees(),
            });
            return false;
        }
        self.pose_mismatch = state.base_from_flange.and_then(|reported| {
            let (position_mm, rotation_deg) =
                pose_distance_mm_deg(&reported, &self.kinematics.base_from_flange(q));
            let agree = position_mm <= POSE_TOLERANCE_MM && rotation_deg <= POSE_TOLERANCE_DEG;
            (!agree).then_some(PoseMismatch {
                position_mm,
                rotation_deg,
            })
        });
        if let Some(m) = self.pose_mismatch
            && self.mode.is_active()
        {
            self.latch(StopCause::KinematicMismatch {
                position_mm: m.position_mm,
                rotation_deg: m.rotation_deg,
            });
        }
        true
    }

    /// Refuses arming while the reported pose disagrees with the model.
    pub(crate) fn pose_agrees(&self) -> Result<(), Refused> {
        match self.pose_mismatch {
            Some(m) => Err(Refused::KinematicMismatch {
                position_mm: m.position_mm,
                rotation_deg: m.rotation_deg,
                likely_cause: m.likely_cause(),
            }),
            None => Ok(()),
        }
    }
}
