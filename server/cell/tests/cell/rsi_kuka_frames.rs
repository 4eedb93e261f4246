//! KUKA's frame convention at the RSI edge, proven on golden `<Rob>` packets written as a KUKA
//! controller reports them (`$TOOL = $BASE = $NULLFRAME`): RIst is KUKA's `$FLANGE`, X out of the
//! flange face, so the home pose {0, −90, 90, 0, 90, 0} reads A 0, B 90, C 0. The driver turns it
//! into the model's Z-out flange frame, which then matches the model's forward kinematics of
//! AIPos within 1 mm / 0.1°; read as if it were the Z-out frame, it is 90° off.

use featherlift_cell::drivers::rsi::codec::decode_rob;
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig};
use featherlift_cell::sim::load_robot_model;
use featherlift_core::Kinematics;
use featherlift_core::frames::KukaFrame;
use featherlift_core::kinematics::RobotModel;
use featherlift_core::kinematics::kuka_flange::{base_from_kuka_flange, pose_distance_mm_deg};

const HOME_AXES_DEG: [f64; 6] = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];

fn kr300() -> RobotModel {
    let path = format!(
        "{}/../../config/robots/kr300_r2500_ultra.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    load_robot_model(path).unwrap()
}

fn fixture(name: &str) -> Vec<u8> {
    let path = format!(
        "{}/../../tests/fixtures/rsi/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn the_models_home_pose_as_kuka_reports_it_reads_a_0_b_90_c_0() {
    let model = kr300();
    let mapping = AxisMapping::from_model(&model);
    let q = mapping.model_rad_from_kuka_deg(&HOME_AXES_DEG);
    let reported = KukaFrame::from_isometry(&base_from_kuka_flange(&model.base_from_flange(&q)));
    println!("home RIst {reported:?}");
    assert!(reported.a_deg.abs() < 1e-6, "{reported:?}");
    assert!((reported.b_deg - 90.0).abs() < 1e-6, "{reported:?}");
    assert!(reported.c_deg.abs() < 1e-6, "{reported:?}");
}

/// The golden packet's RIst, as the driver hands it to the cell (model frame), against the
/// model's forward kinematics of its AIPos: (mm, deg) apart.
fn driver_view_against_fk(name: &str, config: &RsiConfig) -> (f64, f64) {
    let model = kr300();
    let mapping = AxisMapping::from_model(&model);
    let frame = decode_rob(&fixture(name)).unwrap();
    let q = mapping.model_rad_from_kuka_deg(&frame.measured_axes_deg.unwrap());
    let reported = config
        .wire_frames()
        .flange_z_out(&frame.measured_pose.unwrap().to_isometry());
    pose_distance_mm_deg(&reported, &model.base_from_flange(&q))
}

#[test]
fn golden_kuka_packets_match_the_models_forward_kinematics_within_1_mm_and_0_1_deg() {
    let config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    for name in ["kr300_home_kuka_flange.xml", "kr300_tilted_kuka_flange.xml"] {
        let (mm, deg) = driver_view_against_fk(name, &config);
        assert!(mm < 0.01 && deg < 0.001, "{name}: {mm} mm, {deg} deg");
    }
}

#[test]
fn read_as_the_z_out_frame_a_golden_packet_is_90_deg_off_and_named_a_convention_error() {
    let model = kr300();
    let mapping = AxisMapping::from_model(&model);
    let frame = decode_rob(&fixture("kr300_home_kuka_flange.xml")).unwrap();
    let q = mapping.model_rad_from_kuka_deg(&frame.measured_axes_deg.unwrap());
    let raw = frame.measured_pose.unwrap().to_isometry();
    let (mm, deg) = pose_distance_mm_deg(&raw, &model.base_from_flange(&q));
    assert!(
        mm < 0.01 && (deg - 90.0).abs() < 0.001,
        "{mm} mm, {deg} deg"
    );
    let cause = featherlift_cell::control::likely_pose_mismatch_cause(mm, deg);
    assert!(cause.contains("frame convention"), "{cause}");
}

#[test]
fn a_configured_tool_moves_the_reported_pose_and_the_driver_takes_it_back_out() {
    // $TOOL 200 mm out of the flange ($FLANGE X) and turned 90 deg about it: RIst moves 200 mm,
    // and only with `kuka_tool` configured does the driver's view match the model again.
    let model = kr300();
    let mapping = AxisMapping::from_model(&model);
    let q = mapping.model_rad_from_kuka_deg(&HOME_AXES_DEG);
    let tool = KukaFrame {
        x_mm: 200.0,
        c_deg: 90.0,
        ..KukaFrame::default()
    };
    let rist = base_from_kuka_flange(&model.base_from_flange(&q)) * tool.to_isometry();
    // Flange facing down: the TCP is 200 mm below the flange centre.
    assert!((rist.translation.z * 1e3 - 1344.0).abs() < 1e-6, "{rist:?}");
    let mut config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    let (mm, _) = pose_distance_mm_deg(
        &config.wire_frames().flange_z_out(&rist),
        &model.base_from_flange(&q),
    );
    assert!((mm - 200.0).abs() < 1e-6, "{mm}");
    config.kuka_tool = tool;
    let (mm, deg) = pose_distance_mm_deg(
        &config.wire_frames().flange_z_out(&rist),
        &model.base_from_flange(&q),
    );
    assert!(mm < 1e-6 && deg < 1e-6, "{mm} mm {deg} deg");
}
