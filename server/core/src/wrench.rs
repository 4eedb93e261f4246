//! Wrenches (force + torque) and twists (linear + angular velocity), and how they move between
//! frames.
//!
//! A wrench measured in frame `b`, with its torque taken about the origin of `b`, is expressed in
//! frame `a` by rotating both parts and adding the moment of the force about `a`'s origin:
//! `F_a = R F_b`, `M_a = R M_b + p × (R F_b)`, where `a_from_b = (R, p)`.

use nalgebra::{Isometry3, Vector3};

/// A force (N) and a torque (N·m), linear part first. The frame is in the variable's name.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque about the frame's origin, N·m.
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// The zero wrench.
    pub const ZERO: Wrench = Wrench {
        force: Vector3::new(0.0, 0.0, 0.0),
        torque: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Builds a wrench from its force and torque.
    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque }
    }

    /// From the paper's component order `[Fx, Fy, Fz, Mx, My, Mz]`.
    pub fn from_array(v: [f64; 6]) -> Self {
        Self {
            force: Vector3::new(v[0], v[1], v[2]),
            torque: Vector3::new(v[3], v[4], v[5]),
        }
    }

    /// To the paper's component order `[Fx, Fy, Fz, Mx, My, Mz]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.force.x,
            self.force.y,
            self.force.z,
            self.torque.x,
            self.torque.y,
            self.torque.z,
        ]
    }

    /// True when all six components are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.torque.iter())
            .all(|c| c.is_finite())
    }

    /// The wrench of a pure force applied at `point` (both in the same frame), taken about the
    /// frame's origin: torque = point × force.
    pub fn from_force_at_point(force: Vector3<f64>, point: Vector3<f64>) -> Self {
        Self {
            force,
            torque: point.cross(&force),
        }
    }

    /// Expresses in frame `a` a wrench given in frame `b` (torque about `b`'s origin becomes torque
    /// about `a`'s origin).
    pub fn transformed(&self, a_from_b: &Isometry3<f64>) -> Self {
        let force = a_from_b.rotation * self.force;
        let torque = a_from_b.rotation * self.torque + a_from_b.translation.vector.cross(&force);
        Self { force, torque }
    }

    /// Rotates both parts without moving the reference point (a change of axes only).
    pub fn rotated(&self, rotation: &nalgebra::UnitQuaternion<f64>) -> Self {
        Self {
            force: rotation * self.force,
            torque: rotation * self.torque,
        }
    }
}

impl std::ops::Add for Wrench {
    type Output = Wrench;
    fn add(self, rhs: Wrench) -> Wrench {
        Wrench::new(self.force + rhs.force, self.torque + rhs.torque)
    }
}

impl std::ops::Sub for Wrench {
    type Output = Wrench;
    fn sub(self, rhs: Wrench) -> Wrench {
        Wrench::new(self.force - rhs.force, self.torque - rhs.torque)
    }
}

impl std::ops::Neg for Wrench {
    type Output = Wrench;
    fn neg(self) -> Wrench {
        Wrench::new(-self.force, -self.torque)
    }
}

impl std::ops::Mul<f64> for Wrench {
    type Output = Wrench;
    fn mul(self, k: f64) -> Wrench {
        Wrench::new(self.force * k, self.torque * k)
    }
}

/// A linear velocity (m/s) and an angular velocity (rad/s), linear part first.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Twist {
    /// Linear velocity of the frame's origin, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
}

impl Twist {
    /// Standing still.
    pub const ZERO: Twist = Twist {
        linear: Vector3::new(0.0, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Builds a twist from its linear and angular parts.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// True when all six components are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(self.angular.iter())
            .all(|c| c.is_finite())
    }

    /// True when both parts are exactly zero.
    pub fn is_zero(&self) -> bool {
        self.linear == Vector3::zeros() && self.angular == Vector3::zeros()
    }

    /// Rotates both parts into other axes (the reference point stays where it is).
    pub fn rotated(&self, rotation: &nalgebra::UnitQuaternion<f64>) -> Self {
        Self {
            linear: rotation * self.linear,
            angular: rotation * self.angular,
        }
    }
}

impl std::ops::Mul<f64> for Twist {
    type Output = Twist;
    fn mul(self, k: f64) -> Twist {
        Twist::new(self.linear * k, self.angular * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    fn iso(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2])),
        )
    }

    #[test]
    fn force_at_a_lever_gives_the_hand_computed_torque() {
        // 10 N along -Z applied 0.5 m out along +X: torque +5 N·m about +Y.
        let w =
            Wrench::from_force_at_point(Vector3::new(0.0, 0.0, -10.0), Vector3::new(0.5, 0.0, 0.0));
        assert_eq!(w.torque, Vector3::new(0.0, 5.0, 0.0));
    }

    #[test]
    fn shifting_the_reference_point_adds_p_cross_f() {
        let w_b = Wrench::new(Vector3::new(0.0, 0.0, -100.0), Vector3::zeros());
        let a_from_b = iso([0.2, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let w_a = w_b.transformed(&a_from_b);
        assert!((w_a.torque - Vector3::new(0.0, 20.0, 0.0)).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn transform_round_trip_is_identity(
            t in prop::array::uniform3(-2.0f64..2.0), r in prop::array::uniform3(-3.0f64..3.0),
            f in prop::array::uniform3(-500.0f64..500.0), m in prop::array::uniform3(-50.0f64..50.0),
        ) {
            let a_from_b = iso(t, r);
            let w = Wrench::new(Vector3::from(f), Vector3::from(m));
            let back = w.transformed(&a_from_b).transformed(&a_from_b.inverse());
            prop_assert!((back - w).to_array().iter().all(|d| d.abs() < 1e-9));
        }

        #[test]
        fn transform_agrees_with_a_force_at_a_point(
            t in prop::array::uniform3(-2.0f64..2.0), r in prop::array::uniform3(-3.0f64..3.0),
            f in prop::array::uniform3(-500.0f64..500.0), p in prop::array::uniform3(-1.0f64..1.0),
        ) {
            // A force at a point in b, moved to a, equals the same force at the moved point.
            let a_from_b = iso(t, r);
            let w_b = Wrench::from_force_at_point(Vector3::from(f), Vector3::from(p));
            let p_a = a_from_b * nalgebra::Point3::from(Vector3::from(p));
            let w_a = Wrench::from_force_at_point(a_from_b.rotation * Vector3::from(f), p_a.coords);
            prop_assert!((w_b.transformed(&a_from_b) - w_a).to_array().iter().all(|d| d.abs() < 1e-9));
        }

        #[test]
        fn composition_of_transforms_matches_composed_transform(
            t1 in prop::array::uniform3(-2.0f64..2.0), r1 in prop::array::uniform3(-3.0f64..3.0),
            t2 in prop::array::uniform3(-2.0f64..2.0), r2 in prop::array::uniform3(-3.0f64..3.0),
            f in prop::array::uniform3(-500.0f64..500.0), m in prop::array::uniform3(-50.0f64..50.0),
        ) {
            let a_from_b = iso(t1, r1);
            let b_from_c = iso(t2, r2);
            let w = Wrench::new(Vector3::from(f), Vector3::from(m));
            let two_steps = w.transformed(&b_from_c).transformed(&a_from_b);
            let one_step = w.transformed(&(a_from_b * b_from_c));
            prop_assert!((two_steps - one_step).to_array().iter().all(|d| d.abs() < 1e-8));
        }
    }
}
