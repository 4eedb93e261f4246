//! The follow law: from the external wrench to a commanded twist (paper sec. 2.3).
//!
//! Per cycle: the external wrench in the tool frame comes in. If |F| > Fmax or |M| > Mmax the law
//! requests a stop (collision protection, on the full wrench before any lock). Otherwise the locked
//! axes are removed (in the tool or the base frame), and the translation speed `S_F(|F|)` along
//! `F/|F|` and the rotation speed `S_M(|M|)` about `M/|M|` are taken from the S-curves
//! ([`SCurve`]). The result is the target twist of the tool in tool axes; the
//! [`TwistLimiter`] then bounds its acceleration and jerk. Allocation-free.

mod approach;
mod limiter;
mod load_limits;
mod scurve;

pub use approach::ApproachSlowdown;
pub use limiter::{ChannelLimits, MotionLimits, TwistLimiter};
pub use load_limits::{CarriedInertia, GuidingUncertainty, guiding_limits};
pub use scurve::SCurve;

use crate::{Thresholds, Twist, Wrench};
use nalgebra::{UnitQuaternion, Vector3};

/// The frame in which axis locks are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LockFrame {
    /// The tool's axes (move along the part's own axes, e.g. pin insertion along tool Z).
    #[default]
    Tool,
    /// The robot base's axes (e.g. keep the part level: lock rotation about base X and Y).
    Base,
}

/// Which of the six axes may not move (`true` = locked).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct AxisLocks {
    /// The frame of the axes below.
    pub frame: LockFrame,
    /// Translation along X, Y, Z.
    pub linear: [bool; 3],
    /// Rotation about X, Y, Z.
    pub angular: [bool; 3],
}

impl AxisLocks {
    /// True when nothing is locked.
    pub fn is_free(&self) -> bool {
        self.linear.iter().chain(self.angular.iter()).all(|l| !l)
    }

    /// Zeroes the locked components of a wrench given in the tool frame.
    pub fn apply_in_tool(
        &self,
        wrench_in_tool: &Wrench,
        base_from_tool: &UnitQuaternion<f64>,
    ) -> Wrench {
        let mask = |v: &Vector3<f64>, lock: &[bool; 3]| {
            Vector3::new(
                if lock[0] { 0.0 } else { v.x },
                if lock[1] { 0.0 } else { v.y },
                if lock[2] { 0.0 } else { v.z },
            )
        };
        match self.frame {
            LockFrame::Tool => Wrench::new(
                mask(&wrench_in_tool.force, &self.linear),
                mask(&wrench_in_tool.torque, &self.angular),
            ),
            LockFrame::Base => {
                let in_base = wrench_in_tool.rotated(base_from_tool);
                let locked = Wrench::new(
                    mask(&in_base.force, &self.linear),
                    mask(&in_base.torque, &self.angular),
                );
                locked.rotated(&base_from_tool.inverse())
            }
        }
    }
}

/// Why the follow law asks the cell to stop at once.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum StopReason {
    /// |F| above Fmax.
    ForceAboveMax {
        /// |F|, N.
        force_n: f64,
        /// Fmax, N.
        max_n: f64,
    },
    /// |M| above Mmax.
    TorqueAboveMax {
        /// |M|, N·m.
        torque_nm: f64,
        /// Mmax, N·m.
        max_nm: f64,
    },
    /// The wrench had a NaN or infinite component.
    NonFiniteWrench,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::ForceAboveMax { force_n, max_n } => {
                write!(
                    f,
                    "external force {force_n:.1} N is above Fmax {max_n:.1} N"
                )
            }
            StopReason::TorqueAboveMax { torque_nm, max_nm } => {
                write!(
                    f,
                    "external torque {torque_nm:.2} N·m is above Mmax {max_nm:.2} N·m"
                )
            }
            StopReason::NonFiniteWrench => write!(f, "external wrench is not finite"),
        }
    }
}

/// What the follow law commands for one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowCommand {
    /// The target twist of the tool, in tool axes (zero when `stop` is set).
    pub twist_in_tool: Twist,
    /// Set when the cell must stop at once: it then commands standstill through its protective
    /// stop (not through the [`TwistLimiter`], whose gentle limits are for following), and
    /// resets the limiter once the arm is still.
    pub stop: Option<StopReason>,
}

/// The S-curve follow law with its axis locks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowLaw {
    force_curve: SCurve,
    torque_curve: SCurve,
    locks: AxisLocks,
}

impl FollowLaw {
    /// From validated thresholds ([`Thresholds::validate`]).
    pub fn new(t: &Thresholds) -> Self {
        Self {
            force_curve: SCurve {
                x_min: t.force_min_n,
                x_max: t.force_max_n,
                y_max: t.linear_speed_max_m_per_s,
            },
            torque_curve: SCurve {
                x_min: t.torque_min_nm,
                x_max: t.torque_max_nm,
                y_max: t.angular_speed_max_rad_per_s,
            },
            locks: t.locks,
        }
    }

    /// Translation speed (m/s) versus |F| (N).
    pub fn force_curve(&self) -> &SCurve {
        &self.force_curve
    }

    /// Rotation speed (rad/s) versus |M| (N·m).
    pub fn torque_curve(&self) -> &SCurve {
        &self.torque_curve
    }

    /// Replaces the axis locks (the operator may change them while guiding).
    pub fn set_locks(&mut self, locks: AxisLocks) {
        self.locks = locks;
    }

    /// The target twist for this external wrench (tool frame, torque about the tool origin).
    /// `base_from_tool` is needed only for locks in the base frame.
    pub fn command(
        &self,
        wrench_in_tool: &Wrench,
        base_from_tool: &UnitQuaternion<f64>,
    ) -> FollowCommand {
        let stop = |reason| FollowCommand {
            twist_in_tool: Twist::ZERO,
            stop: Some(reason),
        };
        if !wrench_in_tool.is_finite() {
            return stop(StopReason::NonFiniteWrench);
        }
        let force_n = wrench_in_tool.force.norm();
        if force_n > self.force_curve.x_max {
            return stop(StopReason::ForceAboveMax {
                force_n,
                max_n: self.force_curve.x_max,
            });
        }
        let torque_nm = wrench_in_tool.torque.norm();
        if torque_nm > self.torque_curve.x_max {
            return stop(StopReason::TorqueAboveMax {
                torque_nm,
                max_nm: self.torque_curve.x_max,
            });
        }
        let free = self.locks.apply_in_tool(wrench_in_tool, base_from_tool);
        let along = |v: &Vector3<f64>, curve: &SCurve| {
            let n = v.norm();
            if n > 0.0 {
                v * (curve.value(n) / n)
            } else {
                Vector3::zeros()
            }
        };
        FollowCommand {
            twist_in_tool: Twist::new(
                along(&free.force, &self.force_curve),
                along(&free.torque, &self.torque_curve),
            ),
            stop: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(f: [f64; 3], m: [f64; 3]) -> Wrench {
        Wrench::new(Vector3::from(f), Vector3::from(m))
    }

    #[test]
    fn direction_follows_the_wrench_and_speed_the_curve() {
        let law = FollowLaw::new(&Thresholds::default());
        let id = UnitQuaternion::identity();
        // |F| = 20 N along (3,4,0)/5: half of v_max.
        let c = law.command(&w([12.0, 16.0, 0.0], [0.0, 0.0, 0.0]), &id);
        assert_eq!(c.stop, None);
        assert!((c.twist_in_tool.linear - Vector3::new(0.6, 0.8, 0.0) * 0.125).norm() < 1e-12);
        assert_eq!(c.twist_in_tool.angular, Vector3::zeros());
        // Below Fmin and Mmin: standstill.
        let c = law.command(&w([9.9, 0.0, 0.0], [0.0, 1.9, 0.0]), &id);
        assert!(c.twist_in_tool.is_zero() && c.stop.is_none());
    }

    #[test]
    fn above_the_maximum_is_a_stop_even_on_a_locked_axis() {
        let mut t = Thresholds::default();
        t.locks.linear = [false, false, true];
        let law = FollowLaw::new(&t);
        let c = law.command(&w([0.0, 0.0, 31.0], [0.0; 3]), &UnitQuaternion::identity());
        assert_eq!(
            c.stop,
            Some(StopReason::ForceAboveMax {
                force_n: 31.0,
                max_n: 30.0
            })
        );
        let c = law.command(&w([0.0; 3], [5.5, 0.0, 0.0]), &UnitQuaternion::identity());
        assert!(matches!(c.stop, Some(StopReason::TorqueAboveMax { .. })));
        let c = law.command(
            &w([f64::NAN, 0.0, 0.0], [0.0; 3]),
            &UnitQuaternion::identity(),
        );
        assert_eq!(c.stop, Some(StopReason::NonFiniteWrench));
        assert!(c.twist_in_tool.is_zero());
    }

    #[test]
    fn base_frame_locks_keep_the_part_from_moving_vertically() {
        let t = Thresholds {
            locks: AxisLocks {
                frame: LockFrame::Base,
                linear: [false, false, true],
                angular: [false; 3],
            },
            ..Thresholds::default()
        };
        let law = FollowLaw::new(&t);
        // Tool rotated 90 deg about base X: tool Y is base Z.
        let base_from_tool =
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        let c = law.command(&w([0.0, 25.0, 0.0], [0.0; 3]), &base_from_tool);
        assert!(
            c.twist_in_tool.linear.norm() < 1e-12,
            "{:?}",
            c.twist_in_tool
        );
        let c = law.command(&w([25.0, 0.0, 0.0], [0.0; 3]), &base_from_tool);
        assert!(c.twist_in_tool.linear.x > 0.2);
    }
}
