//! The one admissibility rule for a pose the cell drives to by itself (a calibration pose):
//! joints inside their limits minus the margin, every carried box and arm link at least the
//! clearance margin from every obstacle, and the Jacobian's condition number below the hold
//! threshold. The calibration planner keeps only candidates that pass it, and the cell refuses a
//! plan with a pose that does not.

use super::{CarriedShapes, Clearance, CollisionScene, Margins};
use crate::{JointPositions, Kinematics};
use nalgebra::{Isometry3, Matrix6};

/// The thresholds of the rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmissibilityRule {
    /// Lowest joint positions of the arm model, rad.
    pub joint_min_rad: JointPositions,
    /// Highest joint positions of the arm model, rad.
    pub joint_max_rad: JointPositions,
    /// Joint limits are narrowed by this on each side, rad.
    pub joint_margin_rad: f64,
    /// At or above this Jacobian condition number a pose is too near a singularity.
    pub singularity_hold_condition: f64,
    /// Clearance margins (automatic motion never uses the approach margin).
    pub margins: Margins,
}

/// What the arm carries and where the tool sits on the flange.
#[derive(Debug, Clone, Copy)]
pub struct PoseContext<'a> {
    /// The cell's obstacles.
    pub scene: &'a CollisionScene,
    /// The boxes carried now.
    pub carried: &'a CarriedShapes,
    /// The tool frame on the flange.
    pub flange_from_tool: Isometry3<f64>,
}

/// Why a pose is not admissible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inadmissible {
    /// A joint is outside its limit minus the margin.
    JointMargin {
        /// Joint index, 0-based.
        joint: usize,
        /// Its position, rad.
        position_rad: f64,
        /// The limit with the margin applied, rad.
        limit_rad: f64,
    },
    /// A shape pair is closer than its margin.
    Clearance(Clearance),
    /// The Jacobian's condition number is at or above the hold threshold.
    Singularity {
        /// The pose's condition number.
        condition: f64,
        /// The threshold.
        hold_condition: f64,
    },
}

impl std::fmt::Display for Inadmissible {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::JointMargin {
                joint,
                position_rad,
                limit_rad,
            } => write!(
                f,
                "joint A{} at {:.2} deg is beyond its limit with margin {:.2} deg",
                joint + 1,
                position_rad.to_degrees(),
                limit_rad.to_degrees()
            ),
            Self::Clearance(c) => write!(
                f,
                "{} is {:.1} mm from {} (margin {:.1} mm)",
                c.shape,
                c.distance_m * 1000.0,
                c.obstacle,
                c.margin_m * 1000.0
            ),
            Self::Singularity {
                condition,
                hold_condition,
            } => write!(
                f,
                "too near a singularity (condition number {condition:.1}, hold at {hold_condition:.1})"
            ),
        }
    }
}

/// The Jacobian's condition number (σ_max / σ_min; infinite when singular).
pub fn condition_number(jacobian: &Matrix6<f64>) -> f64 {
    let sv = jacobian.singular_values();
    let (max, min) = (sv.max(), sv.min());
    if min > 0.0 && max.is_finite() {
        max / min
    } else {
        f64::INFINITY
    }
}

impl AdmissibilityRule {
    /// Ok when the arm may go to `joints` carrying what `context` says.
    pub fn check<K: Kinematics + ?Sized>(
        &self,
        kinematics: &K,
        joints: &JointPositions,
        context: &PoseContext<'_>,
    ) -> Result<(), Inadmissible> {
        for (i, &q) in joints.iter().enumerate() {
            let lo = self.joint_min_rad[i] + self.joint_margin_rad;
            let hi = self.joint_max_rad[i] - self.joint_margin_rad;
            if !(q >= lo && q <= hi) {
                return Err(Inadmissible::JointMargin {
                    joint: i,
                    position_rad: q,
                    limit_rad: if q > hi { hi } else { lo },
                });
            }
        }
        let base_from_tool = kinematics.base_from_flange(joints) * context.flange_from_tool;
        let points = kinematics.chain_points(joints);
        if let Some(worst) = context.scene.worst(
            context.carried,
            &base_from_tool,
            points.as_ref(),
            &self.margins,
            None,
        ) && worst.violates()
        {
            return Err(Inadmissible::Clearance(worst));
        }
        let condition = condition_number(&kinematics.jacobian(joints));
        if condition.is_nan() || condition >= self.singularity_hold_condition {
            return Err(Inadmissible::Singularity {
                condition,
                hold_condition: self.singularity_hold_condition,
            });
        }
        Ok(())
    }
}
