//! Forward and analytic inverse kinematics of an ortho-parallel arm with a spherical wrist
//! (the OPW class of Brandstötter et al. 2014: KUKA, ABB, Fanuc six-axis arms).
//!
//! Forward: model joints → geometric angles → wrist centre and wrist rotation → flange pose.
//! Inverse: flange pose → wrist centre → up to 8 candidates (2 shoulder × 2 elbow × 2 wrist)
//! → each mapped to model joints, shifted by whole turns nearest the current joints and checked
//! against the limits → the nearest candidate (in joint-time, `Δq / max_speed`) wins. If that
//! candidate has the wrist stretched (|sin θ5| below the model's threshold) the answer is a
//! [`KinematicsError::Singular`] error, never a silently arbitrary A4/A6 split.

use super::model::RobotModel;
use super::{JointPositions, Kinematics, KinematicsError};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};

/// Axis positions and directions of the chain at one set of joints, all in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainFrames {
    /// A point on each joint axis (1..6): base origin, shoulder, elbow, wrist centre ×3, m.
    pub axis_points: [Point3<f64>; 6],
    /// Unit direction of each axis, for the model joint's positive sense.
    pub axis_directions: [Vector3<f64>; 6],
    /// The flange pose (z out of the flange face, KUKA `$FLANGE` / ROS `tool0` orientation).
    pub base_from_flange: Isometry3<f64>,
}

impl RobotModel {
    /// The flange pose and every joint axis for `q` (used by the Jacobian and to draw the arm).
    pub fn chain_frames(&self, q: &JointPositions) -> ChainFrames {
        let g = &self.geometry;
        let t = self.geometric_from_model(q);
        let phi = t[1] + t[2];
        let rot_base = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t[0]);
        let rot_forearm = rot_base * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), phi);
        let rot_a5 = rot_forearm * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t[3]);
        let rot_flange = rot_a5
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), t[4])
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t[5]);
        let shoulder =
            Point3::from(rot_base * Vector3::new(g.shoulder_offset_m, 0.0, g.shoulder_height_m));
        let (s2, c2) = t[1].sin_cos();
        let elbow = shoulder + rot_base * Vector3::new(g.upper_arm_m * s2, 0.0, g.upper_arm_m * c2);
        let wrist = elbow + rot_forearm * Vector3::new(-g.elbow_offset_m, 0.0, g.forearm_m);
        let flange = wrist + rot_flange * Vector3::new(0.0, 0.0, g.flange_m);
        let geometric_axes = [
            Vector3::z(),
            rot_base * Vector3::y(),
            rot_base * Vector3::y(),
            rot_forearm * Vector3::z(),
            rot_a5 * Vector3::y(),
            rot_flange * Vector3::z(),
        ];
        ChainFrames {
            axis_points: [Point3::origin(), shoulder, elbow, wrist, wrist, wrist],
            axis_directions: std::array::from_fn(|i| {
                geometric_axes[i] * self.joints[i].geometry_sign
            }),
            base_from_flange: Isometry3::from_parts(Translation3::from(flange.coords), rot_flange),
        }
    }

    /// Every inverse-kinematics candidate for `base_from_flange` (model joints, not yet shifted
    /// by turns or checked against limits), with its wrist measure |sin θ5|.
    fn ik_candidates(
        &self,
        base_from_flange: &Isometry3<f64>,
        near: &JointPositions,
        out: &mut [([f64; 6], f64); 8],
    ) -> Result<usize, KinematicsError> {
        let g = &self.geometry;
        let rot = base_from_flange.rotation.to_rotation_matrix().into_inner();
        let wrist = base_from_flange.translation.vector - rot * Vector3::new(0.0, 0.0, g.flange_m);
        let radial = wrist.x.hypot(wrist.y);
        let theta1_front = if radial < 1e-9 {
            // Wrist centre on axis 1: any θ1 works; keep the current one.
            self.geometric_from_model(near)[0]
        } else {
            wrist.y.atan2(wrist.x)
        };
        let k = g.forearm_m.hypot(g.elbow_offset_m);
        let beta = (-g.elbow_offset_m).atan2(g.forearm_m);
        let mut count = 0;
        let mut closest_distance = f64::INFINITY;
        for (theta1, r) in [
            (theta1_front, radial - g.shoulder_offset_m),
            (theta1_front + PI, -radial - g.shoulder_offset_m),
        ] {
            let s = wrist.z - g.shoulder_height_m;
            let d2 = r * r + s * s;
            closest_distance = closest_distance.min(d2.sqrt());
            let cos_gamma = (d2 - g.upper_arm_m.powi(2) - k * k) / (2.0 * g.upper_arm_m * k);
            if cos_gamma.abs() > 1.0 {
                continue;
            }
            let gamma0 = cos_gamma.acos();
            for gamma in [gamma0, -gamma0] {
                let theta3 = gamma - beta;
                let (a, b) = (g.upper_arm_m + k * gamma.cos(), k * gamma.sin());
                let theta2 = r.atan2(s) - b.atan2(a);
                let rot_forearm = rotz(theta1) * roty(theta2 + theta3);
                let m = rot_forearm.transpose() * rot;
                for (theta4, theta5, theta6) in self.wrist_solutions(&m, near) {
                    let theta = [theta1, theta2, theta3, theta4, theta5, theta6];
                    out[count] = (self.model_from_geometric(&theta), theta5.sin().abs());
                    count += 1;
                }
            }
        }
        if count == 0 {
            return Err(KinematicsError::OutOfReach {
                distance_m: closest_distance,
                reach_m: self.wrist_reach_m(),
            });
        }
        Ok(count)
    }

    /// The two ZYZ decompositions `m = Rz(θ4) Ry(θ5) Rz(θ6)`. At a stretched wrist only θ4 + θ6
    /// is defined: θ4 is then kept at the current joints' value.
    fn wrist_solutions(&self, m: &Matrix3<f64>, near: &JointPositions) -> [(f64, f64, f64); 2] {
        let sin5 = m[(0, 2)].hypot(m[(1, 2)]);
        let theta5 = sin5.atan2(m[(2, 2)]);
        if sin5 < 1e-9 {
            let theta4 = self.geometric_from_model(near)[3];
            // m = Rz(θ4 + θ6) (θ5 = 0) or Rz(θ4 − θ6)·Ry(π) (θ5 = π).
            let angle = m[(1, 0)].atan2(m[(0, 0)]);
            let theta6 = if m[(2, 2)] > 0.0 {
                angle - theta4
            } else {
                theta4 - angle
            };
            return [(theta4, theta5, theta6), (theta4, theta5, theta6)];
        }
        [
            (
                m[(1, 2)].atan2(m[(0, 2)]),
                theta5,
                m[(2, 1)].atan2(-m[(2, 0)]),
            ),
            (
                (-m[(1, 2)]).atan2(-m[(0, 2)]),
                -theta5,
                (-m[(2, 1)]).atan2(m[(2, 0)]),
            ),
        ]
    }

    /// Shifts each joint by whole turns to the in-limit value nearest `near`; returns the worst
    /// limit violation (joint index, excess rad) if no shift fits.
    fn fit_turns(&self, q: &mut [f64; 6], near: &JointPositions) -> Option<(usize, f64)> {
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..6 {
            let j = &self.joints[i];
            let base = q[i] + TAU * ((near[i] - q[i]) / TAU).round();
            let mut best: Option<f64> = None;
            let mut least_excess = f64::INFINITY;
            for turns in [0.0, -1.0, 1.0, -2.0, 2.0] {
                let v = base + TAU * turns;
                let excess = (j.min_rad - v).max(v - j.max_rad).max(0.0);
                if excess == 0.0 && best.is_none_or(|b| (v - near[i]).abs() < (b - near[i]).abs()) {
                    best = Some(v);
                }
                least_excess = least_excess.min(excess);
            }
            match best {
                Some(v) => q[i] = v,
                None => {
                    if worst.is_none_or(|(_, e)| least_excess > e) {
                        worst = Some((i, least_excess));
                    }
                }
            }
        }
        worst
    }

    /// Cost of moving from `near` to `q`: squared joint-time.
    fn joint_time_cost(&self, q: &[f64; 6], near: &JointPositions) -> f64 {
        (0..6)
            .map(|i| ((q[i] - near[i]) / self.joints[i].max_speed_rad_per_s).powi(2))
            .sum()
    }

    /// The full inverse-kinematics answer: the nearest in-limit solution and its wrist measure.
    pub fn inverse_with_wrist_measure(
        &self,
        base_from_flange: &Isometry3<f64>,
        near: &JointPositions,
    ) -> Result<(JointPositions, f64), KinematicsError> {
        let t = &base_from_flange.translation.vector;
        if !(t.iter().all(|v| v.is_finite())
            && base_from_flange
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite()))
        {
            return Err(KinematicsError::NonFinite {
                what: "target flange pose",
            });
        }
        if !near.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::NonFinite {
                what: "current joints",
            });
        }
        let mut candidates = [([0.0; 6], 0.0); 8];
        let count = self.ik_candidates(base_from_flange, near, &mut candidates)?;
        let mut best: Option<([f64; 6], f64, f64)> = None;
        let mut least_violation: Option<(usize, f64)> = None;
        for (q, wrist_measure) in candidates.iter_mut().take(count) {
            if let Some((joint, excess)) = self.fit_turns(q, near) {
                if least_violation.is_none_or(|(_, e)| excess < e) {
                    least_violation = Some((joint, excess));
                }
                continue;
            }
            let cost = self.joint_time_cost(q, near);
            if best.is_none_or(|(_, _, c)| cost < c) {
                best = Some((*q, *wrist_measure, cost));
            }
        }
        match (best, least_violation) {
            (Some((q, measure, _)), _) => Ok((q, measure)),
            (None, Some((joint, excess))) => Err(KinematicsError::JointLimits {
                joint: joint + 1,
                excess_deg: excess.to_degrees(),
            }),
            (None, None) => Err(KinematicsError::OutOfReach {
                distance_m: f64::NAN,
                reach_m: self.wrist_reach_m(),
            }),
        }
    }
}

fn rotz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn roty(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

impl Kinematics for RobotModel {
    fn base_from_flange(&self, joints: &JointPositions) -> Isometry3<f64> {
        self.chain_frames(joints).base_from_flange
    }

    /// Nearest in-limit solution; [`KinematicsError::Singular`] (`"wrist"`) when that solution
    /// has |sin θ5| below `sin(wrist_singularity_rad)`.
    fn inverse(
        &self,
        base_from_flange: &Isometry3<f64>,
        near: &JointPositions,
    ) -> Result<JointPositions, KinematicsError> {
        let (q, wrist_measure) = self.inverse_with_wrist_measure(base_from_flange, near)?;
        if wrist_measure < self.wrist_singularity_rad.sin() {
            return Err(KinematicsError::Singular {
                which: "wrist",
                measure: wrist_measure,
            });
        }
        Ok(q)
    }

    fn jacobian(&self, joints: &JointPositions) -> nalgebra::Matrix6<f64> {
        self.geometric_jacobian(joints)
    }

    fn within_limits(&self, joints: &JointPositions) -> bool {
        self.joints
            .iter()
            .zip(joints)
            .all(|(j, q)| q.is_finite() && *q >= j.min_rad && *q <= j.max_rad)
    }

    fn chain_points(&self, joints: &JointPositions) -> Option<[Vector3<f64>; 4]> {
        let c = self.chain_frames(joints);
        let p = &c.axis_points;
        Some([
            p[1].coords,
            p[2].coords,
            p[3].coords,
            c.base_from_flange.translation.vector,
        ])
    }
}
