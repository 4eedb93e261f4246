//! The inertial wrench of an accelerating load.
//!
//! A 100 kg panel that the arm accelerates at 0.5 m/s² needs 50 N to do so, well above Fmin: without
//! compensation the part "pushes back" on the hand. The sensor reads
//! `offset + gravity + external − D`, where `D` is the wrench that accelerates the load:
//! `D.force = m a_c` and `D.torque = c × m a_c + I_c α + ω × I_c ω` about the sensor origin, with
//! `a_c = a + α × c + ω × (ω × c)` the acceleration of the centre of mass `c`. The cell takes `a`,
//! `ω`, `α` from the commanded (or measured) motion, expressed in the sensor frame, and the external
//! wrench is corrected by adding `D` back ([`crate::external`]). The inertia comes from the load's
//! box dimensions.

use crate::Wrench;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Mass, centre of mass and rotational inertia (about the centre of mass) of a rigid load, all in
/// the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RigidBodyInertia {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
    /// Inertia tensor about the centre of mass, sensor axes, kg·m².
    pub inertia_at_com_in_sensor: Matrix3<f64>,
}

impl RigidBodyInertia {
    /// Nothing attached.
    pub fn none() -> Self {
        Self {
            mass_kg: 0.0,
            com_in_sensor: Vector3::zeros(),
            inertia_at_com_in_sensor: Matrix3::zeros(),
        }
    }

    /// A homogeneous solid box of edge lengths `dims_m` (along the box's own axes), centred at
    /// `com_in_sensor`, with its axes rotated by `sensor_from_box`.
    /// `I = m/12 · diag(y²+z², x²+z², x²+y²)` in box axes.
    pub fn solid_box(
        mass_kg: f64,
        dims_m: Vector3<f64>,
        com_in_sensor: Vector3<f64>,
        sensor_from_box: &UnitQuaternion<f64>,
    ) -> Self {
        let (x2, y2, z2) = (dims_m.x.powi(2), dims_m.y.powi(2), dims_m.z.powi(2));
        let in_box =
            Matrix3::from_diagonal(&Vector3::new(y2 + z2, x2 + z2, x2 + y2)) * (mass_kg / 12.0);
        let r = sensor_from_box.to_rotation_matrix();
        Self {
            mass_kg,
            com_in_sensor,
            inertia_at_com_in_sensor: r.matrix() * in_box * r.matrix().transpose(),
        }
    }

    /// Two rigidly joined bodies as one (parallel-axis theorem).
    pub fn combined(&self, other: &RigidBodyInertia) -> Self {
        let mass_kg = self.mass_kg + other.mass_kg;
        if mass_kg <= 0.0 {
            return Self::none();
        }
        let com =
            (self.com_in_sensor * self.mass_kg + other.com_in_sensor * other.mass_kg) / mass_kg;
        let shift = |b: &RigidBodyInertia| {
            let d = b.com_in_sensor - com;
            b.inertia_at_com_in_sensor
                + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass_kg
        };
        Self {
            mass_kg,
            com_in_sensor: com,
            inertia_at_com_in_sensor: shift(self) + shift(other),
        }
    }

    /// The wrench `D` (about the sensor origin, sensor axes) that produces this motion of the load.
    /// The sensor reads `−D` on top of gravity and contact.
    pub fn inertial_wrench_in_sensor(&self, motion: &Motion) -> Wrench {
        let c = self.com_in_sensor;
        let w = motion.angular_velocity_in_sensor;
        let alpha = motion.angular_accel_in_sensor;
        let a_com = motion.linear_accel_in_sensor + alpha.cross(&c) + w.cross(&w.cross(&c));
        let force = a_com * self.mass_kg;
        let i = &self.inertia_at_com_in_sensor;
        let torque = c.cross(&force) + i * alpha + w.cross(&(i * w));
        Wrench::new(force, torque)
    }
}

/// The motion of the sensor frame, in sensor axes. Accelerations are kinematic (gravity is not
/// included: it is in the gravity model).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Motion {
    /// Linear acceleration of the sensor origin, m/s².
    pub linear_accel_in_sensor: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity_in_sensor: Vector3<f64>,
    /// Angular acceleration, rad/s².
    pub angular_accel_in_sensor: Vector3<f64>,
}

impl Motion {
    /// Standing still.
    pub const REST: Motion = Motion {
        linear_accel_in_sensor: Vector3::new(0.0, 0.0, 0.0),
        angular_velocity_in_sensor: Vector3::new(0.0, 0.0, 0.0),
        angular_accel_in_sensor: Vector3::new(0.0, 0.0, 0.0),
    };

    /// From the motion of a reference point (e.g. the TCP) given in base axes: `point_to_sensor`
    /// is the vector from that point to the sensor origin, in base axes. The sensor origin's
    /// acceleration is `a + α × r + ω × (ω × r)`.
    pub fn from_base(
        base_from_sensor: &UnitQuaternion<f64>,
        point_to_sensor_in_base: &Vector3<f64>,
        linear_accel_in_base: &Vector3<f64>,
        angular_velocity_in_base: &Vector3<f64>,
        angular_accel_in_base: &Vector3<f64>,
    ) -> Self {
        let r = point_to_sensor_in_base;
        let w = angular_velocity_in_base;
        let a = linear_accel_in_base + angular_accel_in_base.cross(r) + w.cross(&w.cross(r));
        Self {
            linear_accel_in_sensor: base_from_sensor.inverse_transform_vector(&a),
            angular_velocity_in_sensor: base_from_sensor.inverse_transform_vector(w),
            angular_accel_in_sensor: base_from_sensor
                .inverse_transform_vector(angular_accel_in_base),
        }
    }

    /// True when all nine numbers are finite.
    pub fn is_finite(&self) -> bool {
        self.linear_accel_in_sensor
            .iter()
            .chain(self.angular_velocity_in_sensor.iter())
            .chain(self.angular_accel_in_sensor.iter())
            .all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_inertia_is_the_textbook_value() {
        // The paper's 1500 x 1500 x 30 mm, 100 kg panel: Izz = m/12 (1.5² + 1.5²) = 37.5 kg·m².
        let b = RigidBodyInertia::solid_box(
            100.0,
            Vector3::new(1.5, 1.5, 0.03),
            Vector3::zeros(),
            &UnitQuaternion::identity(),
        );
        assert!((b.inertia_at_com_in_sensor[(2, 2)] - 37.5).abs() < 1e-12);
        assert!(
            (b.inertia_at_com_in_sensor[(0, 0)] - 100.0 / 12.0 * (2.25 + 0.0009)).abs() < 1e-12
        );
    }

    #[test]
    fn linear_acceleration_of_an_offset_mass() {
        // 46 kg, COM 0.3 m along +Z, accelerated 0.5 m/s² along +X: F = 23 N along X,
        // torque c × F = 0.3 z × 23 x = 6.9 N·m about +Y.
        let b = RigidBodyInertia::solid_box(
            46.0,
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, 0.3),
            &UnitQuaternion::identity(),
        );
        let m = Motion {
            linear_accel_in_sensor: Vector3::new(0.5, 0.0, 0.0),
            ..Motion::REST
        };
        let d = b.inertial_wrench_in_sensor(&m);
        assert!((d.force - Vector3::new(23.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((d.torque - Vector3::new(0.0, 6.9, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn spinning_gives_centripetal_force_and_gyroscopic_torque() {
        // Point mass 10 kg at 0.5 m on X spinning 2 rad/s about Z: centripetal force m ω² r
        // = 20 N towards the axis (-X); no torque about Z.
        let b = RigidBodyInertia::solid_box(
            10.0,
            Vector3::zeros(),
            Vector3::new(0.5, 0.0, 0.0),
            &UnitQuaternion::identity(),
        );
        let m = Motion {
            angular_velocity_in_sensor: Vector3::new(0.0, 0.0, 2.0),
            ..Motion::REST
        };
        let d = b.inertial_wrench_in_sensor(&m);
        assert!((d.force - Vector3::new(-20.0, 0.0, 0.0)).norm() < 1e-12);
        assert!(d.torque.norm() < 1e-12);
    }

    #[test]
    fn combining_two_halves_gives_the_whole_box() {
        let id = UnitQuaternion::identity();
        let whole = RigidBodyInertia::solid_box(
            20.0,
            Vector3::new(0.4, 0.2, 0.1),
            Vector3::new(0.1, 0.0, 0.2),
            &id,
        );
        let left = RigidBodyInertia::solid_box(
            10.0,
            Vector3::new(0.2, 0.2, 0.1),
            Vector3::new(0.0, 0.0, 0.2),
            &id,
        );
        let right = RigidBodyInertia::solid_box(
            10.0,
            Vector3::new(0.2, 0.2, 0.1),
            Vector3::new(0.2, 0.0, 0.2),
            &id,
        );
        let both = left.combined(&right);
        assert!((both.com_in_sensor - whole.com_in_sensor).norm() < 1e-12);
        assert!((both.inertia_at_com_in_sensor - whole.inertia_at_com_in_sensor).norm() < 1e-12);
    }
}
