//! The inertial wrench against an independent, numerical Newton-Euler: a box moved along a smooth
//! trajectory; the force is m times the numerically differentiated centre-of-mass acceleration,
//! the torque about the centre of mass is the numerically differentiated angular momentum.
//! The sensor then reads gravity + external − D, and the external wrench estimate recovers the
//! hand wrench while the load accelerates.

use featherlift_core::external::external_wrench_in_sensor;
use featherlift_core::inertial::{Motion, RigidBodyInertia};
use featherlift_core::{CompensationModel, LoadParameters, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Sensor pose in the base frame at time t: a translation wobble and a rotation about a moving axis.
fn base_from_sensor(t: f64) -> Isometry3<f64> {
    let p = Vector3::new(
        1.2 + 0.3 * (1.3 * t).sin(),
        0.2 * (0.7 * t).cos(),
        1.0 + 0.1 * (2.1 * t).sin(),
    );
    let r =
        UnitQuaternion::from_euler_angles(0.4 * (0.9 * t).sin(), 0.3 * (1.7 * t).cos(), 0.5 * t);
    Isometry3::from_parts(Translation3::from(p), r)
}

#[test]
fn inertial_wrench_matches_numerical_newton_euler() {
    let com = Vector3::new(0.1, -0.2, 0.4);
    let body = RigidBodyInertia::solid_box(
        100.0,
        Vector3::new(1.5, 1.5, 0.03),
        com,
        &UnitQuaternion::from_euler_angles(0.2, 0.1, 0.3),
    );
    let h = 1e-4;
    for &t in &[0.0, 0.37, 1.1, 2.9] {
        let pose = |t: f64| base_from_sensor(t);
        let com_at = |t: f64| (pose(t) * nalgebra::Point3::from(com)).coords;
        let a_com_base = (com_at(t + h) - 2.0 * com_at(t) + com_at(t - h)) / (h * h);
        // Angular velocity in base from the rotation's derivative; angular momentum about the COM.
        let omega = |t: f64| {
            (pose(t + h).rotation * pose(t - h).rotation.inverse()).scaled_axis() / (2.0 * h)
        };
        let momentum = |t: f64| {
            let r = pose(t).rotation.to_rotation_matrix();
            r.matrix() * body.inertia_at_com_in_sensor * r.matrix().transpose() * omega(t)
        };
        let torque_at_com_base = (momentum(t + h) - momentum(t - h)) / (2.0 * h);
        let alpha_base = (omega(t + h) - omega(t - h)) / (2.0 * h);
        let origin = |t: f64| pose(t).translation.vector;
        let a_origin = (origin(t + h) - 2.0 * origin(t) + origin(t - h)) / (h * h);
        let r = pose(t).rotation;
        let motion = Motion::from_base(&r, &Vector3::zeros(), &a_origin, &omega(t), &alpha_base);
        let d = body.inertial_wrench_in_sensor(&motion);
        let force_base = a_com_base * body.mass_kg;
        let com_base = com_at(t) - origin(t);
        let torque_base = torque_at_com_base + com_base.cross(&force_base);
        assert!(
            (r * d.force - force_base).norm() < 1e-3 * (1.0 + force_base.norm()),
            "t={t}: {} vs {force_base}",
            r * d.force
        );
        assert!(
            (r * d.torque - torque_base).norm() < 1e-3 * (1.0 + torque_base.norm()),
            "t={t}: {} vs {torque_base}",
            r * d.torque
        );
    }
}

#[test]
fn accelerating_the_panel_does_not_push_back_on_the_hand() {
    let com = Vector3::new(0.0, 0.0, 0.3);
    let body = RigidBodyInertia::solid_box(
        100.0,
        Vector3::new(1.5, 1.5, 0.03),
        com,
        &UnitQuaternion::identity(),
    );
    let model = CompensationModel {
        offset_in_sensor: Wrench::from_array([5.0, 1.0, -3.0, 0.2, 0.1, -0.1]),
        load: LoadParameters {
            mass_kg: 100.0,
            com_in_sensor: com,
        },
        down_in_base: -Vector3::z_axis(),
        sensor_from_tool: Isometry3::identity(),
    };
    let pose = base_from_sensor(0.8);
    let motion = Motion {
        linear_accel_in_sensor: Vector3::new(0.5, -0.2, 0.1),
        angular_velocity_in_sensor: Vector3::new(0.1, 0.3, -0.2),
        angular_accel_in_sensor: Vector3::new(0.4, 0.0, 0.2),
    };
    let d = body.inertial_wrench_in_sensor(&motion);
    let hand = Wrench::new(Vector3::new(12.0, 0.0, 4.0), Vector3::new(0.0, 1.0, 0.0));
    let reading = model.predicted_reading_in_sensor(&pose.rotation) + hand - d;
    let compensated = external_wrench_in_sensor(&model, &pose, &reading, &d);
    let static_only = external_wrench_in_sensor(&model, &pose, &reading, &Wrench::ZERO);
    assert!(
        (compensated - hand)
            .to_array()
            .iter()
            .all(|e| e.abs() < 1e-9)
    );
    // Without the inertial term, the hand would feel the panel push back by tens of newtons.
    assert!((static_only - hand).force.norm() > 50.0);
}
