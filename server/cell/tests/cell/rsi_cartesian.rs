//! Cartesian (RKorr) corrections over a real socket, checked against forward kinematics of the
//! KR 300 R2500 ultra description: absolute mode sends the flange displacement from the pose
//! latched on the first packet (RSol), relative mode the step since the previous target. The
//! emulated controller reports RSol as a KUKA controller does (KUKA's X-out `$FLANGE`); one
//! reported in the model's Z-out frame is refused at the first packet instead of commanding a
//! 90 deg jump.

use featherlift_cell::driver::{RobotCommand, RobotLink};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::rsi::codec::{RobStyle, SenLayout, decode_sen, encode_rob};
use featherlift_cell::drivers::rsi::{
    CorrectionMode, CorrectionSpace, RobFrame, RsiConfig, RsiDriver, SharedKinematics,
};
use featherlift_cell::sim::load_robot_model;
use featherlift_core::frames::{KukaFrame, abc_deg_from_rotation};
use featherlift_core::kinematics::kuka_flange;
use std::net::UdpSocket;
use std::sync::Arc;
use std::time::Duration;

const Q0: [f64; 6] = [0.0, -1.396_263_4, 1.745_329_3, 0.0, 1.221_730_5, 0.0];

fn corrections(mode: CorrectionMode, targets: &[[f64; 6]]) -> (Vec<[f64; 6]>, SharedKinematics) {
    corrections_reported(mode, targets, |k| {
        KukaFrame::from_isometry(&kuka_flange::base_from_kuka_flange(
            &k.base_from_flange(&Q0),
        ))
    })
    .unwrap()
}

/// The corrections for `targets`, the controller reporting RSol = `rsol(model)`; the first
/// packet's error if the driver refuses it.
fn corrections_reported(
    mode: CorrectionMode,
    targets: &[[f64; 6]],
    rsol: impl Fn(&SharedKinematics) -> KukaFrame,
) -> Result<(Vec<[f64; 6]>, SharedKinematics), featherlift_cell::driver::LinkError> {
    let path = format!(
        "{}/../../config/robots/kr300_r2500_ultra.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let kinematics: SharedKinematics = Arc::new(load_robot_model(path).unwrap());
    let mut config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    config.correction_space = CorrectionSpace::Cartesian;
    config.correction_mode = mode;
    let tags = config.tags.clone();
    let mut driver = RsiDriver::bind(
        config,
        Arc::new(MonotonicClock::new()),
        Some(kinematics.clone()),
    )
    .unwrap();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let sol = rsol(&kinematics);
    let axes = Q0.map(f64::to_degrees);
    let layout = SenLayout {
        tags: &tags,
        space: CorrectionSpace::Cartesian,
        decimals: 6,
    };
    let mut out = Vec::new();
    for (i, target) in targets.iter().enumerate() {
        let frame = RobFrame {
            ipoc: 100 + i as u64,
            measured_pose: Some(sol),
            setpoint_pose: Some(sol),
            measured_axes_deg: Some(axes),
            setpoint_axes_deg: Some(axes),
            delay: Some(0),
        };
        let mut buf = [0u8; 1024];
        let style = RobStyle {
            decimals: 9,
            upper_case_type: false,
            pretty: false,
        };
        let n = encode_rob(&frame, &style, &mut buf).unwrap();
        robot
            .send_to(&buf[..n], driver.local_addr().unwrap())
            .unwrap();
        driver.wait_state(Duration::from_secs(2))?;
        driver
            .send_command(&RobotCommand::JointTarget(*target))
            .unwrap();
        let n = robot.recv(&mut buf).unwrap();
        let sen = decode_sen(&buf[..n], &layout).unwrap();
        assert_eq!(sen.ipoc, frame.ipoc);
        out.push(sen.correction.unwrap());
    }
    Ok((out, kinematics))
}

fn displacement(k: &SharedKinematics, to: &[f64; 6], from: &[f64; 6]) -> [f64; 6] {
    let (a, b) = (k.base_from_flange(to), k.base_from_flange(from));
    let d = (a.translation.vector - b.translation.vector) * 1e3;
    let (za, yb, xc) = abc_deg_from_rotation(&(a.rotation * b.rotation.inverse()));
    [d.x, d.y, d.z, za, yb, xc]
}

fn assert_close(got: &[f64; 6], want: &[f64; 6]) {
    for i in 0..6 {
        assert!(
            (got[i] - want[i]).abs() < 1e-4,
            "component {i}: {got:?} vs {want:?}"
        );
    }
}

#[test]
fn absolute_rkorr_is_the_flange_displacement_from_the_latched_pose() {
    let mut q1 = Q0;
    q1[0] += 0.01;
    let mut q2 = q1;
    q2[4] -= 0.02;
    let (sent, k) = corrections(CorrectionMode::Absolute, &[Q0, q1, q2]);
    assert_close(&sent[0], &[0.0; 6]);
    assert_close(&sent[1], &displacement(&k, &q1, &Q0));
    assert_close(&sent[2], &displacement(&k, &q2, &Q0));
    // A1 turns the arm about the vertical: the flange moves sideways by about reach · 0.01.
    assert!(sent[1][1].abs() > 5.0, "{:?}", sent[1]);
}

#[test]
fn relative_rkorr_is_the_step_since_the_previous_target() {
    let mut q1 = Q0;
    q1[1] += 0.005;
    let mut q2 = q1;
    q2[2] -= 0.005;
    let (sent, k) = corrections(CorrectionMode::Relative, &[q1, q2]);
    assert_close(&sent[0], &displacement(&k, &q1, &Q0));
    assert_close(&sent[1], &displacement(&k, &q2, &q1));
}

#[test]
fn an_rsol_in_the_models_z_out_frame_is_refused_at_the_first_packet_not_commanded() {
    let err = corrections_reported(CorrectionMode::Absolute, &[Q0], |k| {
        KukaFrame::from_isometry(&k.base_from_flange(&Q0))
    })
    .map(|_| ())
    .unwrap_err();
    let text = format!("{err:?}");
    assert!(
        text.contains("90.00 deg") && text.contains("X-out $FLANGE"),
        "{text}"
    );
}

#[test]
fn at_rest_the_first_cartesian_correction_is_zero_and_small_steps_stay_small() {
    // A target 0.1 mrad per cycle away on every axis: a few tenths of a millimetre, never a
    // frame jump (0.1 mm / 4 ms = 25 mm/s, well below the 250 mm/s limit).
    let mut q1 = Q0;
    for q in &mut q1 {
        *q += 1e-4;
    }
    let (sent, _) = corrections(CorrectionMode::Absolute, &[Q0, Q0, q1]);
    assert_close(&sent[0], &[0.0; 6]);
    assert_close(&sent[1], &[0.0; 6]);
    let translation_mm = (sent[2][0].powi(2) + sent[2][1].powi(2) + sent[2][2].powi(2)).sqrt();
    let rotation_deg = sent[2][3..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(translation_mm < 1.0 && rotation_deg < 0.05, "{:?}", sent[2]);
}
