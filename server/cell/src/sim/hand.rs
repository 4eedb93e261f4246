//! The virtual hand: turns a [`HandAction`] into the wrench it applies to the held load (base
//! frame, torque about the base origin), given where the load is now. Evaluated every sample, so
//! "push towards" follows the part as it moves.

use super::control::HandAction;
use featherlift_core::Wrench;
use nalgebra::{Isometry3, Point3, Vector3};

/// The hand's wrench on the load at `base_from_load`.
pub(crate) fn hand_wrench(action: &HandAction, base_from_load: &Isometry3<f64>) -> Wrench {
    match *action {
        HandAction::LetGo => Wrench::ZERO,
        HandAction::Wrench {
            point_in_load_m,
            force_in_base_n,
            torque_in_base_n_m,
        } => {
            let at = base_from_load * Point3::from(point_in_load_m);
            Wrench::from_force_at_point(force_in_base_n, at.coords)
                + Wrench::new(Vector3::zeros(), torque_in_base_n_m)
        }
        HandAction::PushTowards {
            point_in_load_m,
            target_in_base_m,
            force_n,
            stop_within_m,
        } => {
            let at = base_from_load * Point3::from(point_in_load_m);
            let to_target = target_in_base_m - at;
            let distance = to_target.norm();
            if distance < 1e-9 {
                return Wrench::ZERO;
            }
            let fade = if stop_within_m > 0.0 {
                (distance / stop_within_m).min(1.0)
            } else {
                1.0
            };
            Wrench::from_force_at_point(to_target / distance * force_n * fade, at.coords)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_towards_points_at_the_target_and_fades_out() {
        let pose = Isometry3::translation(1.0, 0.0, 1.0);
        let action = HandAction::PushTowards {
            point_in_load_m: Vector3::new(0.1, 0.0, 0.0),
            target_in_base_m: Point3::new(1.1, 0.0, 0.0),
            force_n: 30.0,
            stop_within_m: 0.01,
        };
        let w = hand_wrench(&action, &pose);
        assert!((w.force - Vector3::new(0.0, 0.0, -30.0)).norm() < 1e-12);
        // Torque about the base origin: p × F with p = (1.1, 0, 1).
        assert!((w.torque - Vector3::new(0.0, 33.0, 0.0)).norm() < 1e-12);
        let near = Isometry3::translation(1.0, 0.0, 0.005);
        assert!((hand_wrench(&action, &near).force.norm() - 15.0).abs() < 1e-9);
    }
}
