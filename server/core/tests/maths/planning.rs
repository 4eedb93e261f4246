//! The calibration planner over the `Kinematics` trait, with a test arm: a Cartesian gantry with a
//! Z-Y-X wrist (exact inverse kinematics, one configurable wrist limit), so that the planner's own
//! logic is what is tested here; the KR 300 model has its own tests.

use crate::common::{Omega191, options};
use featherlift_core::calibration::fit_joint;
use featherlift_core::planning::{
    CalibrationPlanner, PlannerSettings, PlanningError, score_pose_set,
};
use featherlift_core::{JointPositions, Kinematics, KinematicsError};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};

struct GantryWrist {
    wrist_b_limit_rad: f64,
}

impl Kinematics for GantryWrist {
    fn base_from_flange(&self, j: &JointPositions) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(j[0], j[1], j[2]),
            UnitQuaternion::from_euler_angles(j[5], j[4], j[3]),
        )
    }

    fn inverse(
        &self,
        pose: &Isometry3<f64>,
        _near: &JointPositions,
    ) -> Result<JointPositions, KinematicsError> {
        let (roll, pitch, yaw) = pose.rotation.euler_angles();
        let t = pose.translation.vector;
        let j = [t.x, t.y, t.z, yaw, pitch, roll];
        if pitch.abs() > self.wrist_b_limit_rad {
            let excess_deg = (pitch.abs() - self.wrist_b_limit_rad).to_degrees();
            return Err(KinematicsError::JointLimits {
                joint: 5,
                excess_deg,
            });
        }
        Ok(j)
    }

    fn jacobian(&self, j: &JointPositions) -> Matrix6<f64> {
        // Central differences of the flange pose (test double only).
        let mut jac = Matrix6::zeros();
        let p0 = self.base_from_flange(j);
        for k in 0..6 {
            let mut a = *j;
            a[k] += 1e-6;
            let p1 = self.base_from_flange(&a);
            let dv = (p1.translation.vector - p0.translation.vector) / 1e-6;
            let dw = (p1.rotation * p0.rotation.inverse()).scaled_axis() / 1e-6;
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&dv);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(&dw);
        }
        jac
    }

    fn within_limits(&self, j: &JointPositions) -> bool {
        j[4].abs() <= self.wrist_b_limit_rad + 1e-12
    }
}

/// Flange down (roll = pi) over the table.
const START: JointPositions = [1.5, 0.0, 1.2, 0.0, 0.0, std::f64::consts::PI];

fn planner(arm: &GantryWrist) -> CalibrationPlanner<'_, GantryWrist> {
    CalibrationPlanner::new(
        arm,
        Isometry3::identity(),
        -Vector3::z_axis(),
        PlannerSettings::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn proposed_poses_make_a_well_conditioned_accurate_calibration() {
    let arm = GantryWrist {
        wrist_b_limit_rad: 2.0,
    };
    let plan = planner(&arm)
        .propose(&START, 12)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plan.len(), 12);
    assert_eq!(plan[0].joints, START);
    let orientations: Vec<_> = plan.iter().map(|p| p.base_from_sensor).collect();
    for (i, a) in orientations.iter().enumerate() {
        assert!(arm.within_limits(&plan[i].joints));
        // Tilts stay within 60 degrees of the start (the part does not turn over).
        assert!(a.angle_to(&orientations[0]) <= 60f64.to_radians() + 1e-9);
        for b in &orientations[i + 1..] {
            assert!(a.angle_to(b) > 1e-3, "duplicate pose");
        }
    }
    let score = score_pose_set(&orientations, &-Vector3::z_axis());
    assert!(score.condition_number < 50.0, "{score:?}");
    assert!(score.direction_spread.plane > 0.3, "{score:?}");
    let mut sensor = Omega191::new(41, 30.0).with_payload(100.0, 0.5);
    let r = fit_joint(&sensor.samples(&orientations), &options()).unwrap_or_else(|e| panic!("{e}"));
    assert!((r.mass_kg - sensor.total().mass_kg).abs() < 0.05);
    assert!((r.com_in_sensor - sensor.total().com_in_sensor).norm() < 1e-3);
}

#[test]
fn greedy_choice_beats_taking_candidates_in_order() {
    let arm = GantryWrist {
        wrist_b_limit_rad: 2.0,
    };
    let p = planner(&arm);
    let down = -Vector3::z_axis();
    let chosen: Vec<_> = p
        .propose(&START, 6)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|x| x.base_from_sensor)
        .collect();
    let in_order: Vec<_> = p
        .candidates(&START)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .take(6)
        .map(|x| x.base_from_sensor)
        .collect();
    assert!(score_pose_set(&chosen, &down).cost < score_pose_set(&in_order, &down).cost);
}

#[test]
fn next_best_is_the_candidate_that_most_reduces_the_cost() {
    let arm = GantryWrist {
        wrist_b_limit_rad: 2.0,
    };
    let p = planner(&arm);
    let down = -Vector3::z_axis();
    let taken: Vec<_> = p
        .propose(&START, 3)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|x| x.base_from_sensor)
        .collect();
    let next = p
        .next_best(&taken, &START)
        .unwrap_or_else(|e| panic!("{e}"));
    let cost_with = |r: UnitQuaternion<f64>| {
        let mut s = taken.clone();
        s.push(r);
        score_pose_set(&s, &down).cost
    };
    let best = cost_with(next.base_from_sensor);
    assert!(best < score_pose_set(&taken, &down).cost);
    for c in p.candidates(&START).unwrap_or_else(|e| panic!("{e}")) {
        if taken.iter().all(|t| t.angle_to(&c.base_from_sensor) > 1e-3) {
            assert!(best <= cost_with(c.base_from_sensor) + 1e-12);
        }
    }
}

#[test]
fn refusals_of_the_planner() {
    // A wrist whose pitch axis barely moves reaches only the tilts about the flange X axis
    // (azimuths 0 and 180 degrees, at 30 and 60 degrees of tilt) besides the start.
    let stiff = GantryWrist {
        wrist_b_limit_rad: 10f64.to_radians(),
    };
    let p = planner(&stiff);
    assert_eq!(
        p.propose(&START, 12),
        Err(PlanningError::NotEnoughReachable {
            wanted: 12,
            reachable: 5
        })
    );
    let arm = GantryWrist {
        wrist_b_limit_rad: 2.0,
    };
    assert_eq!(
        planner(&arm).propose(&START, 2),
        Err(PlanningError::TooFewRequested { requested: 2 })
    );
    let mut bad = START;
    bad[2] = f64::NAN;
    assert_eq!(
        planner(&arm).propose(&bad, 6),
        Err(PlanningError::NonFinite {
            what: "start joints"
        })
    );
    let settings = PlannerSettings {
        max_tilt_deg: 120.0,
        ..PlannerSettings::default()
    };
    let e =
        CalibrationPlanner::new(&arm, Isometry3::identity(), -Vector3::z_axis(), settings).err();
    assert!(
        matches!(
            e,
            Some(PlanningError::InvalidSetting {
                field: "max_tilt_deg",
                ..
            })
        ),
        "{e:?}"
    );
}
