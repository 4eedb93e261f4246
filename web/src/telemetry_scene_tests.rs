//! Tests of the frame → scene conversion.

use super::*;
use featherlift_core::kinematics::model::{ArmGeometry, JointSpec};
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::telemetry::{Cause, CellCounters, SupervisorFlags, WireTwist};

/// The panel as the library knows it: mass only, no envelope (the stand-in shape).
const PANEL: MountedShapes = MountedShapes {
    fixture_envelope_m: None,
    payload_envelope_m: None,
    payload_mass_kg: Some(100.0),
};

fn joint(name: &str, sign: f64, offset_deg: f64) -> JointSpec {
    JointSpec {
        name: name.into(),
        min_rad: -6.0,
        max_rad: 6.0,
        max_speed_rad_per_s: 1.8,
        max_accel_rad_per_s2: 1.2,
        geometry_sign: sign,
        geometry_offset_rad: offset_deg.to_radians(),
        kuka_sign: 1.0,
        kuka_offset_rad: 0.0,
    }
}

/// The numbers of config/robots/kr300_r2500_ultra.toml.
fn kr300() -> RobotModel {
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
            joint("A1", -1.0, 0.0),
            joint("A2", 1.0, 90.0),
            joint("A3", 1.0, 0.0),
            joint("A4", -1.0, 0.0),
            joint("A5", 1.0, 0.0),
            joint("A6", -1.0, 0.0),
        ],
        wrist_singularity_rad: 1f64.to_radians(),
        unverified: vec![],
    }
}

fn frame() -> TelemetryFrame {
    TelemetryFrame {
        frame: 1,
        robot_sequence: 1,
        server_time_unix_ms: 0,
        simulated: true,
        mode: Mode::Idle,
        last_stop: None,
        joints_deg: Some([0.0, -90.0, 90.0, 0.0, 90.0, 0.0]),
        tool_pose_in_base: Some(WirePose {
            position_mm: [2000.0, 0.0, 1500.0],
            abc_deg: [0.0, 180.0, 0.0],
        }),
        flange_pose_in_base: Some(WirePose {
            position_mm: [2000.0, 0.0, 1500.0],
            abc_deg: [0.0, 180.0, 0.0],
        }),
        raw_wrench_in_sensor: None,
        external_wrench_in_tool: Some(WireWrench {
            force_n: [1.0, 2.0, 3.0],
            torque_nm: [0.1, 0.2, 0.3],
        }),
        filtered_wrench_in_tool: None,
        commanded_twist_in_base: WireTwist {
            linear_mm_per_s: [0.0; 3],
            angular_deg_per_s: [0.0; 3],
        },
        supervisor: SupervisorFlags::default(),
        lease_holder: None,
        settings_checksum: String::new(),
        calibration_progress: None,
        offset_calibration: None,
        fixture_calibration: None,
        payload_calibration: None,
        pending_calibration: None,
        pending_calibration_id: None,
        calibration_failure: None,
        mounted: MountedLoads {
            fixture: Some(1),
            payload: Some(2),
        },
        residual_at_rest_in_tool: None,
        unload: None,
        fastened: false,
        open_assembly_id: None,
        counters: CellCounters::default(),
        cycle_last_us: 0.0,
        cycle_max_us: 0.0,
        sim: None,
        last_exit: None,
        motion_limit: None,
        approach_speed_cap_mm_per_s: None,
    }
}

#[test]
fn the_chain_starts_at_the_base_and_ends_at_the_model_flange() {
    let model = kr300();
    let j = [10.0, -80.0, 70.0, 5.0, 40.0, -20.0];
    let pts = chain(&model, &j).unwrap();
    assert_eq!(pts[0], Point3::origin());
    assert_eq!(pts[1], Point3::new(0.0, 0.0, 0.675));
    let q = j.map(f64::to_radians);
    let flange = model.chain_frames(&q).base_from_flange.translation.vector;
    assert!((pts.last().unwrap().coords - flange).norm() < 1e-12);
    // Links have the model's lengths.
    assert!(((pts[3] - pts[2]).norm() - 1.150).abs() < 1e-9);
    assert!(chain(&model, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_none());
}

#[test]
fn wire_units_become_si() {
    let p = isometry(&WirePose {
        position_mm: [1000.0, -250.0, 30.0],
        abc_deg: [90.0, 0.0, 0.0],
    })
    .unwrap();
    assert!((p.translation.vector - Vector3::new(1.0, -0.25, 0.03)).norm() < 1e-12);
    assert!((p.rotation * Vector3::x() - Vector3::y()).norm() < 1e-12);
    assert!(
        isometry(&WirePose {
            position_mm: [f64::NAN, 0.0, 0.0],
            abc_deg: [0.0; 3]
        })
        .is_none()
    );
    assert!(
        wrench(&WireWrench {
            force_n: [0.0, f64::INFINITY, 0.0],
            torque_nm: [0.0; 3]
        })
        .is_none()
    );
}

#[test]
fn loads_stack_on_the_tool_and_the_structure_sits_below_the_part() {
    let mut scene = SceneInput::default();
    let mut structure = None;
    let mut f = frame();
    f.payload_calibration = Some(FitSummary {
        stage: Stage::Payload,
        r: 0.99,
        sigma_n: 1.0,
        sigma_nm: 0.1,
        mass_kg: 100.0,
        com_in_tool_mm: [1.0, -2.0, 135.0],
        offset_in_sensor: WireWrench {
            force_n: [0.0; 3],
            torque_nm: [0.0; 3],
        },
        valid: true,
        pose_count: 8,
    });
    update(&mut scene, &f, Some(&kr300()), &PANEL, &mut structure);
    let part = scene.part.unwrap();
    assert!((part.tool_from_box.translation.vector.z - (0.12 + 0.015)).abs() < 1e-12);
    assert_eq!(part.com_in_tool_m, Some(Vector3::new(0.001, -0.002, 0.135)));
    assert!(scene.fixture.unwrap().com_in_tool_m.is_none());
    // Tool z points down (B = 180°): the mating face is 150 mm lower, the structure below it.
    let (pose, half) = structure.unwrap();
    let top_z = pose.translation.vector.z + half.z;
    assert!(
        (top_z - (1.5 - 0.15 - STRUCTURE_STANDOFF_M)).abs() < 1e-9,
        "{top_z}"
    );
    // Fixed once: a later pose does not move it.
    f.tool_pose_in_base = Some(WirePose {
        position_mm: [1000.0, 0.0, 1000.0],
        abc_deg: [0.0, 180.0, 0.0],
    });
    update(&mut scene, &f, Some(&kr300()), &PANEL, &mut structure);
    assert_eq!(structure.unwrap().0, pose);
    // The COM estimate stays after the calibration is no longer in the frame.
    f.payload_calibration = None;
    update(&mut scene, &f, Some(&kr300()), &PANEL, &mut structure);
    assert!(scene.part.unwrap().com_in_tool_m.is_some());
    assert_eq!(scene.chain_in_base_m.len(), 6);
}

#[test]
fn a_force_limit_stop_marks_the_shell() {
    let mut scene = SceneInput::default();
    let mut f = frame();
    f.mode = Mode::ProtectiveStop {
        cause: Cause::new("force_limit", "41 N > 30 N", Default::default()),
    };
    update(&mut scene, &f, None, &MountedShapes::default(), &mut None);
    assert!(scene.limit_tripped);
    assert!(scene.chain_in_base_m.is_empty());
    f.mode = Mode::Idle;
    update(&mut scene, &f, None, &MountedShapes::default(), &mut None);
    assert!(!scene.limit_tripped);
}

#[test]
fn loads_are_drawn_to_the_scale_of_their_declared_envelopes() {
    let mut scene = SceneInput::default();
    let f = frame();
    let shapes = MountedShapes {
        fixture_envelope_m: MountedShapes::envelope_m(Some([400.0, 300.0, 80.0])),
        payload_envelope_m: MountedShapes::envelope_m(Some([450.0, 300.0, 450.0])),
        payload_mass_kg: Some(100.0),
    };
    update(&mut scene, &f, None, &shapes, &mut None);
    let fixture = scene.fixture.unwrap();
    assert!((fixture.half_extents_m - Vector3::new(0.2, 0.15, 0.04)).norm() < 1e-12);
    let part = scene.part.unwrap();
    assert!((part.half_extents_m - Vector3::new(0.225, 0.15, 0.225)).norm() < 1e-12);
    // Stacked: the part's box starts at the fixture's far face (80 mm), centred 225 mm on.
    assert!((part.tool_from_box.translation.vector.z - (0.08 + 0.225)).abs() < 1e-12);
    // A heavy part without an envelope is still the panel; a bad envelope is no envelope.
    assert_eq!(MountedShapes::envelope_m(Some([0.0, 1.0, 1.0])), None);
    assert_eq!(MountedShapes::envelope_m(Some([f64::NAN, 1.0, 1.0])), None);
}

#[test]
fn the_structure_is_drawn_behind_the_cells_mounting_face() {
    // A face 1.2 m in front of the base, its normal towards the robot (-x): the block lies
    // beyond it (+x), as wide as the face, with its near side on the face.
    let face = WirePose {
        position_mm: [1200.0, 100.0, 800.0],
        abc_deg: [0.0, -90.0, 0.0],
    };
    let (base_from_box, half) = structure_from_face(&face, [500.0, 400.0]).expect("a structure");
    assert!((half - Vector3::new(0.5, 0.4, STRUCTURE_HALF_M[2])).norm() < 1e-12);
    let normal = isometry(&face).unwrap().rotation * Vector3::z();
    assert!(
        (normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9,
        "{normal}"
    );
    let near_side = base_from_box * Point3::new(0.0, 0.0, half.z);
    assert!(
        (near_side - Point3::new(1.2, 0.1, 0.8)).norm() < 1e-9,
        "{near_side}"
    );
    let centre = base_from_box.translation.vector;
    assert!(
        (centre - Vector3::new(1.2 + half.z, 0.1, 0.8)).norm() < 1e-9,
        "{centre}"
    );
    // What the cell says wins over the stand-in guessed from the first pose.
    let mut scene = SceneInput::default();
    let mut structure = Some((base_from_box, half));
    update(&mut scene, &frame(), None, &PANEL, &mut structure);
    assert_eq!(scene.structure, Some((base_from_box, half)));
    assert_eq!(structure_from_face(&face, [0.0, 400.0]), None);
    assert_eq!(structure_from_face(&face, [f64::NAN, 400.0]), None);
}
