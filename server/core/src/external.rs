//! The external (hand and contact) wrench, in the tool frame (paper eqs. 8-15).
//!
//! Per cycle: the sensor reading `wrench_in_sensor` and the tool pose `base_from_tool` come in;
//! the [`CompensationModel`] predicts offset plus load gravity for that orientation (for any
//! gravity direction), the inertial wrench of the moving load is added back (see
//! [`crate::inertial`]), and what remains is expressed in the tool frame with its torque about the
//! tool origin. This is equivalent to the paper's eq. 15 evaluated in the tool frame, but the
//! subtraction is done in the sensor frame, where the offset is constant.

use crate::{CompensationModel, Wrench};
use nalgebra::Isometry3;

/// The external wrench in the sensor frame: reading − (offset + gravity) + inertial.
/// `inertial_in_sensor` is `D` from [`crate::inertial::RigidBodyInertia::inertial_wrench_in_sensor`]
/// (pass [`Wrench::ZERO`] when standing still).
pub fn external_wrench_in_sensor(
    model: &CompensationModel,
    base_from_tool: &Isometry3<f64>,
    wrench_in_sensor: &Wrench,
    inertial_in_sensor: &Wrench,
) -> Wrench {
    let base_from_sensor = model.base_from_sensor_rotation(base_from_tool);
    *wrench_in_sensor - model.predicted_reading_in_sensor(&base_from_sensor) + *inertial_in_sensor
}

/// The external wrench in the tool frame, torque about the tool origin (eq. 15).
pub fn external_wrench_in_tool(
    model: &CompensationModel,
    base_from_tool: &Isometry3<f64>,
    wrench_in_sensor: &Wrench,
    inertial_in_sensor: &Wrench,
) -> Wrench {
    external_wrench_in_sensor(model, base_from_tool, wrench_in_sensor, inertial_in_sensor)
        .transformed(&model.sensor_from_tool.inverse())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoadParameters;
    use crate::gravity::Mounting;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn model(mounting: Mounting) -> CompensationModel {
        CompensationModel {
            offset_in_sensor: Wrench::from_array([3.0, -2.0, 5.0, 0.4, -0.3, 0.2]),
            load: LoadParameters {
                mass_kg: 46.0,
                com_in_sensor: Vector3::new(0.1, -0.05, 0.3),
            },
            down_in_base: mounting.down_in_base().unwrap_or(Vector3::z_axis()),
            sensor_from_tool: Isometry3::from_parts(
                Translation3::new(0.0, 0.02, 0.25),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
            ),
        }
    }

    #[test]
    fn the_paper_eq_15_in_the_tool_frame_gives_the_same_wrench() {
        // The paper's way (Y down): gravity and offset expressed in the tool frame, then subtracted.
        let m = model(Mounting::PaperYDown);
        let base_from_tool = Isometry3::from_parts(
            Translation3::new(1.2, 0.3, 1.5),
            UnitQuaternion::from_euler_angles(0.4, -0.7, 1.1),
        );
        let hand_in_tool =
            Wrench::from_force_at_point(Vector3::new(12.0, -4.0, 7.0), Vector3::new(0.3, 0.1, 0.0));
        let tool_from_sensor = m.sensor_from_tool.inverse();
        // Sensor reading = offset + gravity + hand, all in the sensor frame.
        let base_from_sensor = m.base_from_sensor_rotation(&base_from_tool);
        let reading = m.predicted_reading_in_sensor(&base_from_sensor)
            + hand_in_tool.transformed(&m.sensor_from_tool);
        // Eqs. 9-15.
        let g_tool = base_from_tool.rotation.inverse() * Vector3::new(0.0, m.load.weight_n(), 0.0);
        let com_tool = m.com_in_tool();
        let gravity_tool = Wrench::new(g_tool, com_tool.cross(&g_tool));
        let f3_tool = reading.transformed(&tool_from_sensor);
        let f0_tool = m.offset_in_sensor.transformed(&tool_from_sensor);
        let paper = f3_tool - gravity_tool - f0_tool;
        let ours = external_wrench_in_tool(&m, &base_from_tool, &reading, &Wrench::ZERO);
        assert!(
            (paper - hand_in_tool)
                .to_array()
                .iter()
                .all(|d| d.abs() < 1e-9),
            "{paper:?}"
        );
        assert!(
            (ours - hand_in_tool)
                .to_array()
                .iter()
                .all(|d| d.abs() < 1e-9),
            "{ours:?}"
        );
    }

    #[test]
    fn floor_mount_flange_down_hand_lift_is_seen_as_upward_force() {
        // Floor mount, tool Z pointing straight down (C = 180 deg), sensor = tool.
        let mut m = model(Mounting::Floor);
        m.sensor_from_tool = Isometry3::identity();
        m.offset_in_sensor = Wrench::ZERO;
        m.load.com_in_sensor = Vector3::zeros();
        let base_from_tool = Isometry3::from_parts(
            Translation3::identity(),
            crate::rotation_from_abc_deg(0.0, 0.0, 180.0),
        );
        // The load's weight pulls along tool +Z (down); a hand lifting with 20 N reduces it.
        let reading = Wrench::new(
            Vector3::new(0.0, 0.0, m.load.weight_n() - 20.0),
            Vector3::zeros(),
        );
        let ext = external_wrench_in_tool(&m, &base_from_tool, &reading, &Wrench::ZERO);
        let ext_in_base = base_from_tool.rotation * ext.force;
        assert!(
            (ext_in_base - Vector3::new(0.0, 0.0, 20.0)).norm() < 1e-9,
            "{ext_in_base}"
        );
    }
}
