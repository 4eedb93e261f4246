//! The KR 300 R2500 ultra model with the numbers of `config/robots/kr300_r2500_ultra.toml`
//! (featherlift-cell tests that the file gives the same model), for the core's tests, which do
//! not read files.

use featherlift_core::kinematics::{ArmGeometry, JointSpec, RobotModel};

pub fn deg(v: f64) -> f64 {
    v.to_radians()
}

fn joint(
    name: &str,
    min: f64,
    max: f64,
    speed: f64,
    accel: f64,
    sign: f64,
    offset: f64,
) -> JointSpec {
    JointSpec {
        name: name.to_string(),
        min_rad: deg(min),
        max_rad: deg(max),
        max_speed_rad_per_s: deg(speed),
        max_accel_rad_per_s2: accel,
        geometry_sign: sign,
        geometry_offset_rad: deg(offset),
        kuka_sign: 1.0,
        kuka_offset_rad: 0.0,
    }
}

pub fn kr300() -> RobotModel {
    RobotModel {
        name: "KUKA KR 300 R2500 ultra".into(),
        geometry: ArmGeometry {
            shoulder_height_m: 0.675,
            shoulder_offset_m: 0.350,
            upper_arm_m: 1.150,
            elbow_offset_m: -0.041,
            forearm_m: 1.000,
            flange_m: 0.240,
        },
        joints: [
            joint("A1", -185.0, 185.0, 105.0, 1.60, -1.0, 0.0),
            joint("A2", -140.0, -5.0, 101.0, 1.18, 1.0, 90.0),
            joint("A3", -120.0, 168.0, 107.0, 1.25, 1.0, 0.0),
            joint("A4", -350.0, 350.0, 136.0, 5.27, -1.0, 0.0),
            joint("A5", -122.5, 122.5, 129.0, 5.02, 1.0, 0.0),
            joint("A6", -350.0, 350.0, 206.0, 5.14, -1.0, 0.0),
        ],
        wrist_singularity_rad: deg(1.0),
        unverified: vec![],
    }
}
