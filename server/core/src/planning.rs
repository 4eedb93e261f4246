//! Calibration pose planning over any arm ([`Kinematics`]).
//!
//! From a start pose, candidate poses tilt the flange by 30-60 degrees about axes perpendicular to
//! its Z axis, at several azimuths, pivoting about a chosen point (e.g. the load's centre, so the
//! part stays where it is). Each candidate is solved by inverse kinematics near the start and kept
//! when it is admissible (see below). A pose set is scored by the A-optimality of the
//! calibration regression ([`PoseSetScore::cost`]: the summed parameter variance per unit noise,
//! lower is better) together with its condition number and direction spread; the planner picks
//! poses greedily, each one the candidate that most reduces that cost ([`CalibrationPlanner::next_best`]).
//! With [`CalibrationPlanner::admitting`], a candidate is kept only when the cell's
//! admissibility rule ([`crate::geometry::AdmissibilityRule`]: joint margin, clearance of the
//! carried boxes and arm links to every obstacle, singularity distance) passes, the same rule the
//! cell applies before it drives there; without it, only the joint limits. The operator reviews
//! the proposed poses before the arm moves.

use crate::calibration::{CalibrationSample, DirectionSpread, checks_public as checks};
use crate::geometry::{AdmissibilityRule, PoseContext};
use crate::{JointPositions, Kinematics, Wrench};
use nalgebra::{DMatrix, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

/// How candidates are generated.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlannerSettings {
    /// Smallest tilt from the start orientation, degrees (default 30).
    pub min_tilt_deg: f64,
    /// Largest tilt, degrees (default 60).
    pub max_tilt_deg: f64,
    /// Number of tilt angles between them, at least 1 (default 3: 30, 45, 60).
    pub tilt_steps: usize,
    /// Number of tilt-axis azimuths around the flange Z axis, at least 3 (default 8).
    pub azimuth_steps: usize,
    /// The point that stays fixed while tilting, in the flange frame, m.
    pub pivot_in_flange: Vector3<f64>,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            min_tilt_deg: 30.0,
            max_tilt_deg: 60.0,
            tilt_steps: 3,
            azimuth_steps: 8,
            pivot_in_flange: Vector3::zeros(),
        }
    }
}

/// One planned, reachable pose.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlannedPose {
    /// Joint positions, rad.
    pub joints: JointPositions,
    /// Flange pose in the base frame.
    pub base_from_flange: Isometry3<f64>,
    /// Sensor orientation in the base frame.
    pub base_from_sensor: UnitQuaternion<f64>,
}

/// How good a pose set is for calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseSetScore {
    /// Summed variance of the regression parameters per unit noise (A-optimality, lower is better;
    /// very large when the set is degenerate).
    pub cost: f64,
    /// Condition number of the regression (as reported by the fit).
    pub condition_number: f64,
    /// Spread of the gravity directions in the sensor frame.
    pub direction_spread: DirectionSpread,
}

/// Why no plan was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanningError {
    /// Fewer than 3 poses asked for.
    #[error("{requested} poses requested, at least 3 are needed")]
    TooFewRequested {
        /// Poses asked for.
        requested: usize,
    },
    /// Not enough candidates are reachable.
    #[error(
        "only {reachable} of the candidate poses are reachable and admissible (joint margin, clearance, singularity), {wanted} wanted"
    )]
    NotEnoughReachable {
        /// Poses wanted.
        wanted: usize,
        /// Reachable candidates.
        reachable: usize,
    },
    /// Every candidate is already in the set, or none is reachable.
    #[error("no further reachable candidate pose")]
    NoCandidate,
    /// Bad input.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// Bad settings.
    #[error("planner setting {field} is {value}, allowed: {allowed}")]
    InvalidSetting {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// Scores a set of sensor orientations for a calibration under gravity `down_in_base`.
pub fn score_pose_set(
    base_from_sensor: &[UnitQuaternion<f64>],
    down_in_base: &Unit<Vector3<f64>>,
) -> PoseSetScore {
    let samples: Vec<CalibrationSample> = base_from_sensor
        .iter()
        .map(|r| CalibrationSample {
            base_from_sensor: *r,
            wrench_in_sensor: Wrench::ZERO,
        })
        .collect();
    let mut info_f = DMatrix::<f64>::zeros(4, 4);
    let mut info_t = DMatrix::<f64>::zeros(6, 6);
    for r in base_from_sensor {
        let u = r.inverse_transform_vector(down_in_base);
        let mut af = DMatrix::<f64>::zeros(3, 4);
        af.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        af.view_mut((0, 3), (3, 1)).copy_from(&u);
        let mut at = DMatrix::<f64>::zeros(3, 6);
        at.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        at.view_mut((0, 3), (3, 3)).copy_from(&(-u.cross_matrix()));
        info_f += af.transpose() * af;
        info_t += at.transpose() * at;
    }
    let regularised_trace = |m: DMatrix<f64>| {
        let n = m.nrows();
        (m + DMatrix::identity(n, n) * 1e-6)
            .try_inverse()
            .map_or(f64::INFINITY, |inv| inv.trace())
    };
    PoseSetScore {
        cost: regularised_trace(info_f) + regularised_trace(info_t),
        condition_number: checks::design_condition_number(&samples, down_in_base, 1.0),
        direction_spread: checks::direction_spread(&samples, down_in_base),
    }
}

/// Plans calibration poses for one arm, sensor mounting and gravity direction.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationPlanner<'a, K: Kinematics> {
    kinematics: &'a K,
    flange_from_sensor: Isometry3<f64>,
    down_in_base: Unit<Vector3<f64>>,
    settings: PlannerSettings,
    admissibility: Option<(AdmissibilityRule, PoseContext<'a>)>,
}

impl<'a, K: Kinematics> CalibrationPlanner<'a, K> {
    /// A planner; the settings are checked.
    pub fn new(
        kinematics: &'a K,
        flange_from_sensor: Isometry3<f64>,
        down_in_base: Unit<Vector3<f64>>,
        settings: PlannerSettings,
    ) -> Result<Self, PlanningError> {
        let s = &settings;
        let bad = |field, value, allowed| {
            Err(PlanningError::InvalidSetting {
                field,
                value,
                allowed,
            })
        };
        if !(s.min_tilt_deg.is_finite() && s.min_tilt_deg > 0.0 && s.min_tilt_deg <= s.max_tilt_deg)
        {
            return bad(
                "min_tilt_deg",
                s.min_tilt_deg,
                "0 < min_tilt_deg <= max_tilt_deg",
            );
        }
        if !(s.max_tilt_deg.is_finite() && s.max_tilt_deg <= 90.0) {
            return bad("max_tilt_deg", s.max_tilt_deg, "max_tilt_deg <= 90");
        }
        if s.tilt_steps == 0 || s.tilt_steps > 10 {
            return bad("tilt_steps", s.tilt_steps as f64, "1..=10");
        }
        if s.azimuth_steps < 3 || s.azimuth_steps > 36 {
            return bad("azimuth_steps", s.azimuth_steps as f64, "3..=36");
        }
        if !s.pivot_in_flange.iter().all(|v| v.is_finite()) {
            return Err(PlanningError::NonFinite {
                what: "pivot_in_flange",
            });
        }
        Ok(Self {
            kinematics,
            flange_from_sensor,
            down_in_base,
            settings,
            admissibility: None,
        })
    }

    /// Keeps only candidates that `rule` admits for what `context` carries.
    pub fn admitting(mut self, rule: AdmissibilityRule, context: PoseContext<'a>) -> Self {
        self.admissibility = Some((rule, context));
        self
    }

    /// True when the planner may propose `joints`.
    fn admissible(&self, joints: &JointPositions) -> bool {
        match &self.admissibility {
            Some((rule, context)) => rule.check(self.kinematics, joints, context).is_ok(),
            None => self.kinematics.within_limits(joints),
        }
    }

    fn pose(&self, joints: JointPositions) -> PlannedPose {
        let base_from_flange = self.kinematics.base_from_flange(&joints);
        let base_from_sensor = (base_from_flange * self.flange_from_sensor).rotation;
        PlannedPose {
            joints,
            base_from_flange,
            base_from_sensor,
        }
    }

    /// Every admissible candidate around `start` (the start pose itself first, admissible or
    /// not: it is where the arm stands).
    pub fn candidates(&self, start: &JointPositions) -> Result<Vec<PlannedPose>, PlanningError> {
        if !start.iter().all(|j| j.is_finite()) {
            return Err(PlanningError::NonFinite {
                what: "start joints",
            });
        }
        let start_pose = self.pose(*start);
        let mut out = vec![start_pose];
        let s = &self.settings;
        let pivot = Translation3::from(s.pivot_in_flange);
        for t in 0..s.tilt_steps {
            let frac = if s.tilt_steps > 1 {
                t as f64 / (s.tilt_steps - 1) as f64
            } else {
                0.0
            };
            let tilt = (s.min_tilt_deg + frac * (s.max_tilt_deg - s.min_tilt_deg)).to_radians();
            for k in 0..s.azimuth_steps {
                let phi = std::f64::consts::TAU * (k as f64 + 0.5 * (t % 2) as f64)
                    / s.azimuth_steps as f64;
                let axis = Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
                let rot = UnitQuaternion::from_axis_angle(&axis, tilt);
                let flange_motion = Isometry3::from_parts(pivot, rot)
                    * Isometry3::from_parts(pivot.inverse(), UnitQuaternion::identity());
                let target = start_pose.base_from_flange * flange_motion;
                if let Ok(joints) = self.kinematics.inverse(&target, start)
                    && self.admissible(&joints)
                {
                    out.push(self.pose(joints));
                }
            }
        }
        Ok(out)
    }

    /// Proposes `n` poses (the start pose first), chosen greedily for the lowest cost.
    pub fn propose(
        &self,
        start: &JointPositions,
        n: usize,
    ) -> Result<Vec<PlannedPose>, PlanningError> {
        if n < 3 {
            return Err(PlanningError::TooFewRequested { requested: n });
        }
        let mut pool = self.candidates(start)?;
        if pool.len() < n {
            return Err(PlanningError::NotEnoughReachable {
                wanted: n,
                reachable: pool.len(),
            });
        }
        let mut chosen = vec![pool.remove(0)];
        while chosen.len() < n {
            let taken: Vec<UnitQuaternion<f64>> =
                chosen.iter().map(|p| p.base_from_sensor).collect();
            let best = self
                .best_index(&taken, &pool)
                .ok_or(PlanningError::NoCandidate)?;
            chosen.push(pool.remove(best));
        }
        Ok(chosen)
    }

    /// The reachable candidate around `start` that most reduces the cost of `taken` (sensor
    /// orientations already measured).
    pub fn next_best(
        &self,
        taken: &[UnitQuaternion<f64>],
        start: &JointPositions,
    ) -> Result<PlannedPose, PlanningError> {
        let pool = self.candidates(start)?;
        let best = self
            .best_index(taken, &pool)
            .ok_or(PlanningError::NoCandidate)?;
        Ok(pool[best])
    }

    fn best_index(&self, taken: &[UnitQuaternion<f64>], pool: &[PlannedPose]) -> Option<usize> {
        let mut set: Vec<UnitQuaternion<f64>> = taken.to_vec();
        set.push(UnitQuaternion::identity());
        let mut best: Option<(usize, f64)> = None;
        for (i, p) in pool.iter().enumerate() {
            if taken.iter().any(|t| t.angle_to(&p.base_from_sensor) < 1e-3) {
                continue;
            }
            if let Some(last) = set.last_mut() {
                *last = p.base_from_sensor;
            }
            let cost = score_pose_set(&set, &self.down_in_base).cost;
            if best.is_none_or(|(_, c)| cost < c) {
                best = Some((i, cost));
            }
        }
        best.map(|(i, _)| i)
    }
}
