//! Rigid-body terms of the loads the sensor carries: gravity at the centre of mass, and the
//! inertial wrench `m·a_com` and `I·α + ω × I·ω` from the sensor's motion, which the engine
//! takes from finite differences of the last three sensor poses (one sensor sample apart).

use super::load::MountedLoad;
use featherlift_core::Wrench;
use nalgebra::{Isometry3, Point3, Vector3};

/// Motion of the sensor frame at the latest of three poses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SensorMotion {
    pub base_from_sensor: Isometry3<f64>,
    pub accel: Vector3<f64>,
    pub omega: Vector3<f64>,
    pub alpha: Vector3<f64>,
}

impl SensorMotion {
    /// From poses `dt` apart, oldest first.
    pub fn from_poses(poses: &[Isometry3<f64>; 3], dt: f64) -> Self {
        let [p0, p1, p2] = poses;
        let v_now = (p2.translation.vector - p1.translation.vector) / dt;
        let v_before = (p1.translation.vector - p0.translation.vector) / dt;
        let omega = (p2.rotation * p1.rotation.inverse()).scaled_axis() / dt;
        let omega_before = (p1.rotation * p0.rotation.inverse()).scaled_axis() / dt;
        Self {
            base_from_sensor: *p2,
            accel: (v_now - v_before) / dt,
            omega,
            alpha: (omega - omega_before) / dt,
        }
    }
}

/// Gravity wrench and inertial wrench (d(momentum)/dt) of one load, base frame, torque about the
/// base origin.
pub(crate) fn load_gravity_and_inertia(
    motion: &SensorMotion,
    mounted: &MountedLoad,
    gravity_in_base: &Vector3<f64>,
) -> (Wrench, Wrench) {
    let load = &mounted.load;
    let base_from_load = motion.base_from_sensor * mounted.sensor_from_load;
    let com = base_from_load * Point3::from(load.com_in_load_m);
    let r = com - Point3::from(motion.base_from_sensor.translation.vector);
    let (w, alpha) = (motion.omega, motion.alpha);
    let a_com = motion.accel + alpha.cross(&r) + w.cross(&w.cross(&r));
    let rot = base_from_load.rotation.to_rotation_matrix();
    let inertia_in_base = rot.matrix() * load.inertia_about_com_kg_m2 * rot.matrix().transpose();
    let spin = inertia_in_base * alpha + w.cross(&(inertia_in_base * w));
    let gravity = Wrench::from_force_at_point(gravity_in_base * load.mass_kg, com.coords);
    let inertia = Wrench::from_force_at_point(a_com * load.mass_kg, com.coords)
        + Wrench::new(Vector3::zeros(), spin);
    (gravity, inertia)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::load::{LoadKind, LoadSpec};
    use nalgebra::{Matrix3, UnitQuaternion};

    #[test]
    fn spinning_load_needs_the_centripetal_force() {
        let mounted = MountedLoad {
            load: LoadSpec {
                name: "point-like".into(),
                kind: LoadKind::Payload,
                mass_kg: 10.0,
                envelope_m: Vector3::new(0.1, 0.1, 0.1),
                com_in_load_m: Vector3::new(0.5, 0.0, 0.0),
                inertia_about_com_kg_m2: Matrix3::from_diagonal_element(0.01),
                mating_face_m: 0.1,
                contact_points_in_load_m: vec![],
                pin_holes: vec![],
            },
            sensor_from_load: Isometry3::identity(),
        };
        // Sensor turning about base z at 2 rad/s, sampled at 7 kHz.
        let dt = 1.0 / 7000.0;
        let omega = 2.0;
        let pose = |k: f64| {
            Isometry3::from_parts(
                Default::default(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), omega * k * dt),
            )
        };
        let motion = SensorMotion::from_poses(&[pose(0.0), pose(1.0), pose(2.0)], dt);
        let (g, inertia) =
            load_gravity_and_inertia(&motion, &mounted, &Vector3::new(0.0, 0.0, -9.81));
        assert!((g.force - Vector3::new(0.0, 0.0, -98.1)).norm() < 1e-12);
        // m ω² r towards the axis: 10 · 4 · 0.5 = 20 N.
        assert!(
            (inertia.force.norm() - 20.0).abs() < 1e-3,
            "{}",
            inertia.force.norm()
        );
        let com = pose(2.0) * Point3::new(0.5, 0.0, 0.0);
        assert!(inertia.force.normalize().dot(&(-com.coords.normalize())) > 0.9999);
    }
}
