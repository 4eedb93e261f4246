//! The load both the allocation test and the cycle-chain bench run the guiding chain with: a
//! 130 kg panel on its fixture, its compensation model and rigid-body inertia, at a working pose.
//! Shared by `tests/no_alloc.rs` (through `common`) and `benches/cycle_chain.rs` (by path).

use featherlift_core::inertial::RigidBodyInertia;
use featherlift_core::{CompensationModel, LoadParameters, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Mass of panel and fixture together, kg.
pub const MASS_KG: f64 = 130.0;

/// The compensation model of the calibrated load and the load's inertia, sensor and tool axes
/// parallel (tool 250 mm out along the sensor's z).
pub fn panel_load() -> (CompensationModel, RigidBodyInertia) {
    let com_in_sensor = Vector3::new(0.05, -0.1, 0.35);
    let model = CompensationModel {
        offset_in_sensor: Wrench::from_array([12.0, -8.0, 30.0, 1.2, -0.8, 0.4]),
        load: LoadParameters {
            mass_kg: MASS_KG,
            com_in_sensor,
        },
        down_in_base: -Vector3::z_axis(),
        sensor_from_tool: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.25),
            UnitQuaternion::identity(),
        ),
    };
    let body = RigidBodyInertia::solid_box(
        MASS_KG,
        Vector3::new(1.5, 1.5, 0.03),
        com_in_sensor,
        &UnitQuaternion::identity(),
    );
    (model, body)
}

/// The tool pose in the robot base at the working pose, tilted `tilt_b_deg` about B.
pub fn base_from_tool(tilt_b_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(1.6, 0.2, 1.1),
        featherlift_core::rotation_from_abc_deg(10.0, tilt_b_deg, 175.0),
    )
}
