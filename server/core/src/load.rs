//! The calibrated load and the gravity model built from it.
//!
//! A calibration (see [`crate::calibration`]) yields a [`LoadParameters`] (mass and centre of mass
//! in the sensor frame) and the sensor's offset wrench. Together with gravity's direction in the
//! base frame and the sensor-to-tool transform (paper eq. 7) they form a [`CompensationModel`]: the
//! cell predicts from it, every cycle, what the sensor reads with no contact, and subtracts that
//! ([`crate::external`]).

use crate::{STANDARD_GRAVITY_M_PER_S2, Wrench};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

/// Mass and centre of mass of a rigid load hanging on the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LoadParameters {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
}

impl LoadParameters {
    /// Nothing attached.
    pub const NONE: LoadParameters = LoadParameters {
        mass_kg: 0.0,
        com_in_sensor: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Weight, N (standard gravity).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * STANDARD_GRAVITY_M_PER_S2
    }

    /// Two loads on the same sensor as one: masses add, centres of mass average by mass.
    /// (This is exact for gravity; fixture + payload of the paper's eqs. 9-12.)
    pub fn combined(&self, other: &LoadParameters) -> LoadParameters {
        let mass_kg = self.mass_kg + other.mass_kg;
        if mass_kg <= 0.0 {
            return LoadParameters::NONE;
        }
        let com_in_sensor =
            (self.com_in_sensor * self.mass_kg + other.com_in_sensor * other.mass_kg) / mass_kg;
        LoadParameters {
            mass_kg,
            com_in_sensor,
        }
    }

    /// The wrench the load's weight puts on the sensor, in the sensor frame, given gravity's unit
    /// direction in the sensor frame: force `m g d`, torque `c × m g d` (paper eqs. 9-12).
    pub fn gravity_wrench_in_sensor(&self, down_in_sensor: &Vector3<f64>) -> Wrench {
        let force = down_in_sensor * self.weight_n();
        Wrench::new(force, self.com_in_sensor.cross(&force))
    }
}

/// Everything needed to predict the sensor's no-contact reading at any pose.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CompensationModel {
    /// The sensor's offset (bias) wrench, in the sensor frame. Constant in the sensor frame.
    pub offset_in_sensor: Wrench,
    /// The load carried (fixture plus payload).
    pub load: LoadParameters,
    /// Gravity's unit direction in the robot base frame.
    pub down_in_base: Unit<Vector3<f64>>,
    /// The tool frame in the sensor frame (paper eq. 7: `T_tool^sensor`).
    pub sensor_from_tool: Isometry3<f64>,
}

impl CompensationModel {
    /// The sensor's orientation in the base frame, from the tool's (eq. 8) and eq. 7.
    pub fn base_from_sensor_rotation(
        &self,
        base_from_tool: &Isometry3<f64>,
    ) -> UnitQuaternion<f64> {
        base_from_tool.rotation * self.sensor_from_tool.rotation.inverse()
    }

    /// The reading the sensor gives at this orientation with no contact and no motion.
    pub fn predicted_reading_in_sensor(&self, base_from_sensor: &UnitQuaternion<f64>) -> Wrench {
        let down_in_sensor = base_from_sensor.inverse_transform_vector(&self.down_in_base);
        self.offset_in_sensor + self.load.gravity_wrench_in_sensor(&down_in_sensor)
    }

    /// The centre of mass in the tool frame (eq. 7 applied to the calibrated P).
    pub fn com_in_tool(&self) -> Vector3<f64> {
        self.sensor_from_tool
            .inverse_transform_point(&self.load.com_in_sensor.into())
            .coords
    }
}
