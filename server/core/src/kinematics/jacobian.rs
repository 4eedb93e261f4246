//! The geometric Jacobian of the flange and the measures derived from it: manipulability,
//! condition number, and the distance of each joint to its limits.
//!
//! Column `i` of the Jacobian is `(zᵢ × (p_flange − pᵢ), zᵢ)` for the model joint `i`, with
//! `zᵢ` the axis direction and `pᵢ` a point on the axis (both in the base frame, from
//! [`RobotModel::chain_frames`]), so `(v, ω) = J · q̇` for the flange origin.

use super::JointPositions;
use super::model::RobotModel;
use nalgebra::{Matrix6, Vector6};

/// How far each joint is from its nearest limit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LimitMargins {
    /// Signed distance to the nearest limit per joint (negative: outside), rad.
    pub per_joint_rad: [f64; 6],
    /// The smallest of them, rad.
    pub min_rad: f64,
    /// Which joint (0-based) has the smallest margin.
    pub min_joint: usize,
}

impl RobotModel {
    /// The geometric Jacobian of the flange origin in the base frame: rows (v, ω), columns model
    /// joints.
    pub fn geometric_jacobian(&self, q: &JointPositions) -> Matrix6<f64> {
        let frames = self.chain_frames(q);
        let p_flange = frames.base_from_flange.translation.vector;
        let mut jac = Matrix6::zeros();
        for i in 0..6 {
            let z = frames.axis_directions[i];
            let v = z.cross(&(p_flange - frames.axis_points[i].coords));
            jac.set_column(i, &Vector6::new(v.x, v.y, v.z, z.x, z.y, z.z));
        }
        jac
    }

    /// Yoshikawa's manipulability `sqrt(det(J Jᵀ))` of the length-normalised Jacobian (linear
    /// rows divided by the wrist reach, so the number has no units); 0 at a singularity.
    pub fn manipulability(&self, q: &JointPositions) -> f64 {
        let jac = self.normalised_jacobian(q);
        (jac * jac.transpose()).determinant().max(0.0).sqrt()
    }

    /// Condition number σ_max / σ_min of the length-normalised Jacobian (≥ 1; infinite at a
    /// singularity). Large values mean some Cartesian directions need huge joint speeds.
    pub fn condition_number(&self, q: &JointPositions) -> f64 {
        let sv = self.normalised_jacobian(q).singular_values();
        let max = sv.max();
        let min = sv.min();
        if min <= max * 1e-15 {
            f64::INFINITY
        } else {
            max / min
        }
    }

    /// Distance of each joint to its nearest limit.
    pub fn limit_margins(&self, q: &JointPositions) -> LimitMargins {
        let per_joint_rad: [f64; 6] = std::array::from_fn(|i| {
            let j = &self.joints[i];
            (q[i] - j.min_rad).min(j.max_rad - q[i])
        });
        let (min_joint, min_rad) =
            per_joint_rad
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |best, (i, m)| if m < best.1 { (i, m) } else { best },
                );
        LimitMargins {
            per_joint_rad,
            min_rad,
            min_joint,
        }
    }

    fn normalised_jacobian(&self, q: &JointPositions) -> Matrix6<f64> {
        let mut jac = self.geometric_jacobian(q);
        let length = self.wrist_reach_m() + self.geometry.flange_m;
        for r in 0..3 {
            for c in 0..6 {
                jac[(r, c)] /= length;
            }
        }
        jac
    }
}
