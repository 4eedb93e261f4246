//! The simulated cell against independent ground truth: description files, the sensor reading
//! (offset + gravity + hand, computed here from the load files and forward kinematics), the
//! driver-trait behaviour, determinism for a seed, and no allocation in a steady-state cycle.

use featherlift_cell::driver::{
    CellClock, LinkError, RobotCommand, RobotLink, WrenchSample, WrenchSensor,
};
use featherlift_cell::sim::{
    HandAction, LoadSpec, SimCell, SimConfig, SimParts, load_load_spec, load_robot_model,
    load_spec_from_toml_str, robot_model_from_toml_str,
};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::{Kinematics, Wrench};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::time::Duration;

fn config_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

fn robot() -> RobotModel {
    load_robot_model(config_dir().join("robots/kr300_r2500_ultra.toml")).unwrap()
}

fn load(name: &str) -> LoadSpec {
    load_load_spec(config_dir().join("loads").join(name)).unwrap()
}

fn cycle(parts: &mut SimParts, command: RobotCommand) -> Vec<WrenchSample> {
    parts.link.wait_state(Duration::from_millis(100)).unwrap();
    let mut samples = Vec::new();
    parts.sensor.poll(&mut |s| samples.push(*s)).unwrap();
    parts.link.send_command(&command).unwrap();
    samples
}

#[test]
fn description_files_give_the_documented_model() {
    let model = robot();
    assert_eq!(model.name, "KUKA KR 300 R2500 ultra");
    assert!(
        model.unverified.len() >= 4,
        "unverified values must be listed"
    );
    let frames = model.chain_frames(&[0.0; 6]);
    // At q = 0 the wrist centre is at (a1 + a2 + d4, 0, d1 + a3) = (2.500, 0, 0.634), the
    // flange d6 beyond it at (2.740, 0, 0.634).
    assert!((frames.axis_points[3] - Point3::new(2.5, 0.0, 0.634)).norm() < 1e-12);
    let flange = frames.base_from_flange.translation.vector;
    assert!((flange - Vector3::new(2.74, 0.0, 0.634)).norm() < 1e-12);
    assert!((model.joints[4].max_rad.to_degrees() - 122.5).abs() < 1e-12);
    assert!((model.joints[5].max_speed_rad_per_s.to_degrees() - 206.0).abs() < 1e-12);
    let json = serde_json::to_string(&model).unwrap();
    let back: RobotModel = serde_json::from_str(&json).unwrap();
    assert_eq!(back.name, model.name);
    for (a, b) in back.joints.iter().zip(&model.joints) {
        assert!((a.max_rad - b.max_rad).abs() < 1e-15 && a.name == b.name);
    }

    let panel = load("cabin_panel_100kg.toml");
    assert_eq!(panel.mass_kg, 100.0);
    assert_eq!(panel.pin_holes.len(), 2);
    assert!((panel.envelope_m - Vector3::new(1.5, 1.5, 0.03)).norm() < 1e-12);
    assert_eq!(load("onboard_unit_46kg.toml").mass_kg, 46.0);
    assert!(load("fixture_frame.toml").mass_kg > 0.0);
}

#[test]
fn bad_description_files_are_refused_with_the_field() {
    let text = std::fs::read_to_string(config_dir().join("robots/kr300_r2500_ultra.toml")).unwrap();
    let bad = text.replacen(
        "max_speed_deg_per_s = 105.0",
        "max_speed_deg_per_s = -1.0",
        1,
    );
    let err = robot_model_from_toml_str(&bad).unwrap_err().to_string();
    assert!(err.contains("A1") && err.contains("max_speed"), "{err}");
    let err = robot_model_from_toml_str("name = 3")
        .unwrap_err()
        .to_string();
    assert!(err.contains("<string>"), "{err}");
    let panel = std::fs::read_to_string(config_dir().join("loads/cabin_panel_100kg.toml")).unwrap();
    let bad = panel.replacen("mass_kg = 100.0", "mass_kg = 0.0", 1);
    let err = load_spec_from_toml_str(&bad).unwrap_err().to_string();
    assert!(err.contains("mass_kg"), "{err}");
    let bad = panel.replacen("[18.758, 18.758, 37.5", "[1.0, 1.0, 37.5", 1);
    assert!(
        load_spec_from_toml_str(&bad).is_err(),
        "triangle inequality"
    );
}

/// What the sensor must read, computed independently: loads' gravity at their centres of mass
/// and the hand's force at its point, moved to the sensor frame, plus the offset.
fn expected_reading(
    config: &SimConfig,
    q: &[f64; 6],
    hand_point: Vector3<f64>,
    hand_force: Vector3<f64>,
) -> Wrench {
    let base_from_sensor = config.robot.base_from_flange(q) * config.flange_from_sensor;
    let mut total = Wrench::ZERO;
    for m in [&config.fixture, &config.payload].into_iter().flatten() {
        let com = base_from_sensor * m.sensor_from_load * Point3::from(m.load.com_in_load_m);
        total = total
            + Wrench::from_force_at_point(
                config.gravity_in_base_m_per_s2 * m.load.mass_kg,
                com.coords,
            );
    }
    let Some(payload) = &config.payload else {
        unreachable!()
    };
    let at = base_from_sensor * payload.sensor_from_load * Point3::from(hand_point);
    total = total + Wrench::from_force_at_point(hand_force, at.coords);
    total.transformed(&base_from_sensor.inverse()) + config.sensor.initial_offset
}

#[test]
fn noiseless_sensor_reads_offset_plus_gravity_plus_hand_at_random_poses() {
    let model = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..30 {
        let q: [f64; 6] = std::array::from_fn(|i| {
            rng.random_range(model.joints[i].min_rad..model.joints[i].max_rad)
        });
        let mut config = SimConfig::new(
            model.clone(),
            Some(load("fixture_frame.toml")),
            Some(load("cabin_panel_100kg.toml")),
            0.03,
        );
        config.structure = None;
        config.initial_joints_rad = q;
        config.sensor = config.sensor.noiseless();
        let hand_point = Vector3::new(
            rng.random_range(-0.7..0.7),
            rng.random_range(-0.7..0.7),
            0.015,
        );
        let hand_force = Vector3::new(
            rng.random_range(-200.0..200.0),
            rng.random_range(-200.0..200.0),
            rng.random_range(-200.0..200.0),
        );
        let expected = expected_reading(&config, &q, hand_point, hand_force);
        let mut parts = SimCell::new(config.clone(), 1).unwrap();
        let action = HandAction::Wrench {
            point_in_load_m: hand_point,
            force_in_base_n: hand_force,
            torque_in_base_n_m: Vector3::zeros(),
        };
        parts.control.set_hand(action, None).unwrap();
        cycle(&mut parts, RobotCommand::Hold); // the hand is taken at the start of a cycle
        let samples = cycle(&mut parts, RobotCommand::Hold);
        assert_eq!(samples.len(), 28);
        let (fres, tres) = (
            config.sensor.force_resolution_n,
            config.sensor.torque_resolution_n_m,
        );
        for s in &samples {
            assert_eq!(s.status, 0);
            for k in 0..3 {
                assert!(
                    (s.wrench_in_sensor.force[k] - expected.force[k]).abs() <= fres / 2.0 + 1e-9,
                    "F{k}: {} vs {}",
                    s.wrench_in_sensor.force[k],
                    expected.force[k]
                );
                assert!(
                    (s.wrench_in_sensor.torque[k] - expected.torque[k]).abs() <= tres / 2.0 + 1e-9,
                    "M{k}"
                );
                // Exactly quantised.
                let counts = s.wrench_in_sensor.force[k] / fres;
                assert!((counts - counts.round()).abs() < 1e-9);
            }
        }
        let truth = parts.control.truth();
        let truth_reading = truth.true_wrench_in_sensor + truth.sensor_offset;
        assert!((truth_reading.force - expected.force).norm() < 1e-8);
        assert!((truth_reading.torque - expected.torque).norm() < 1e-8);
    }
}

#[test]
fn driver_traits_behave_like_the_robot_and_sensor() {
    let config = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        0.03,
    );
    let mut parts = SimCell::new(config, 3).unwrap();
    assert_eq!(
        parts.link.send_command(&RobotCommand::Hold),
        Err(LinkError::NothingToAnswer)
    );
    assert_eq!(parts.link.cycle(), Duration::from_millis(4));
    let mut last_seq = 0;
    for n in 1..=5u64 {
        let state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
        assert_eq!(state.sequence, n);
        assert_eq!(state.timestamp_ns, n * 4_000_000);
        assert_eq!(parts.clock.now_ns(), state.timestamp_ns);
        let mut got = Vec::new();
        parts.sensor.poll(&mut |s| got.push(*s)).unwrap();
        assert_eq!(got.len(), 28);
        for s in &got {
            assert_eq!(s.sequence, last_seq + 1);
            last_seq = s.sequence;
            assert!(
                s.timestamp_ns > state.timestamp_ns - 4_000_000
                    && s.timestamp_ns <= state.timestamp_ns
            );
        }
        if n != 3 {
            parts.link.send_command(&RobotCommand::Hold).unwrap();
        }
    }
    let state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
    assert_eq!(state.late_reply_count, Some(1), "cycle 3 was not answered");
    // Stop: the arm holds and further targets are ignored until resumed.
    parts.link.send_command(&RobotCommand::Stop).unwrap();
    let mut target = state.joints_rad;
    target[0] += 0.1;
    for _ in 0..50 {
        cycle(&mut parts, RobotCommand::JointTarget(target));
    }
    let truth = parts.control.truth();
    assert!(truth.stopped);
    assert!((truth.joints_rad[0] - state.joints_rad[0]).abs() < 1e-9);
    parts.control.resume();
    for _ in 0..500 {
        cycle(&mut parts, RobotCommand::JointTarget(target));
    }
    assert!((parts.control.truth().joints_rad[0] - target[0]).abs() < 1e-6);
}

#[test]
fn saturation_sets_the_net_ft_status_bits() {
    let config = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        0.03,
    );
    let mut parts = SimCell::new(config, 4).unwrap();
    let action = HandAction::Wrench {
        point_in_load_m: Vector3::zeros(),
        force_in_base_n: Vector3::new(9000.0, 0.0, 0.0),
        torque_in_base_n_m: Vector3::zeros(),
    };
    parts
        .control
        .set_hand(action, Some(Duration::from_millis(10)))
        .unwrap();
    cycle(&mut parts, RobotCommand::Hold);
    let samples = cycle(&mut parts, RobotCommand::Hold);
    assert!(samples.iter().all(|s| s.status == 0x8002_0000));
    assert!(parts.control.truth().saturated);
    // The hand's 10 ms end during the third cycle: healthy from the fourth on.
    cycle(&mut parts, RobotCommand::Hold);
    let samples = cycle(&mut parts, RobotCommand::Hold);
    assert!(samples.iter().all(|s| s.status == 0));
}

fn run(seed: u64) -> Vec<WrenchSample> {
    let config = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        0.002,
    );
    let mut parts = SimCell::new(config, seed).unwrap();
    let target = Point3::new(1.6, 0.1, 0.9);
    parts
        .control
        .push_towards(
            Vector3::new(0.5, 0.5, 0.03),
            target,
            30.0,
            Duration::from_millis(200),
        )
        .unwrap();
    let mut all = Vec::new();
    for i in 0..150 {
        let state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
        parts.sensor.poll(&mut |s| all.push(*s)).unwrap();
        let mut q = state.joints_rad;
        q[1] += 2e-4 * (i as f64 * 0.05).sin();
        parts
            .link
            .send_command(&RobotCommand::JointTarget(q))
            .unwrap();
    }
    all
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let a = run(5);
    let b = run(5);
    assert_eq!(a, b);
    let c = run(6);
    assert_eq!(a.len(), c.len());
    assert_ne!(a, c);
}

#[test]
fn a_steady_state_cycle_does_not_allocate() {
    let config = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        -0.0005,
    );
    let mut parts = SimCell::new(config, 7).unwrap();
    parts
        .control
        .push_towards(
            Vector3::new(0.3, 0.0, 0.0),
            Point3::new(2.0, 0.0, 1.0),
            20.0,
            Duration::from_secs(60),
        )
        .unwrap();
    let mut sum = 0.0;
    for _ in 0..20 {
        cycle(&mut parts, RobotCommand::Hold);
    }
    let info = allocation_counter::measure(|| {
        for _ in 0..200 {
            let state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
            parts
                .sensor
                .poll(&mut |s| sum += s.wrench_in_sensor.force.z)
                .unwrap();
            parts
                .link
                .send_command(&RobotCommand::JointTarget(state.joints_rad))
                .unwrap();
            let _ = parts.control.truth();
        }
    });
    assert_eq!(
        info.count_total, 0,
        "allocations in 200 steady-state cycles"
    );
    assert!(
        parts.control.truth().in_contact,
        "the bench scenario computes contact"
    );
    assert!(sum.is_finite());
}

#[test]
fn realtime_pacing_follows_simulated_time() {
    let mut config = SimConfig::new(robot(), None, None, 0.0);
    config.pacing = featherlift_cell::sim::Pacing::Realtime;
    let mut parts = SimCell::new(config, 8).unwrap();
    let wall = std::time::Instant::now();
    for _ in 0..5 {
        cycle(&mut parts, RobotCommand::Hold);
    }
    // Five paced cycles cannot finish before five cycles of wall time have passed.
    assert!(wall.elapsed() >= Duration::from_millis(20));
    assert_eq!(parts.clock.now_ns(), 20_000_000);
}

#[test]
fn invalid_configs_are_refused_with_the_field() {
    let good = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        0.03,
    );
    let mut bad = good.clone();
    bad.cycle = Duration::ZERO;
    let err = SimCell::new(bad, 1).unwrap_err().to_string();
    assert!(err.contains("cycle"), "{err}");
    let mut bad = good.clone();
    bad.structure
        .as_mut()
        .unwrap()
        .contact
        .normal_stiffness_n_per_m = -1.0;
    let err = SimCell::new(bad, 1).unwrap_err().to_string();
    assert!(err.contains("normal_stiffness"), "{err}");
    let mut bad = good.clone();
    bad.payload.as_mut().unwrap().load.mass_kg = f64::NAN;
    let err = SimCell::new(bad, 1).unwrap_err().to_string();
    assert!(err.contains("mass_kg"), "{err}");
    let mut bad = good;
    bad.sensor.sample_rate_hz = 10.0;
    assert!(SimCell::new(bad, 1).is_err());
}

#[test]
fn accelerating_arm_adds_the_inertial_force_of_the_loads() {
    let mut config = SimConfig::new(
        robot(),
        Some(load("fixture_frame.toml")),
        Some(load("cabin_panel_100kg.toml")),
        0.03,
    );
    config.structure = None;
    config.sensor = config.sensor.noiseless();
    let loads = [
        config.fixture.clone().unwrap(),
        config.payload.clone().unwrap(),
    ];
    let mut parts = SimCell::new(config.clone(), 9).unwrap();
    let mut target = config.initial_joints_rad;
    target[0] += 1.0;
    // A1 accelerates at its 1.6 rad/s² limit for the first ~0.7 s.
    let mut coms = Vec::new();
    let mut truths = Vec::new();
    for _ in 0..52 {
        cycle(&mut parts, RobotCommand::JointTarget(target));
        let truth = parts.control.truth();
        coms.push(loads.clone().map(|m| {
            truth.base_from_sensor * m.sensor_from_load * Point3::from(m.load.com_in_load_m)
        }));
        truths.push(truth);
    }
    // Acceleration of each centre of mass from its positions one robot cycle apart (independent
    // of the simulation's own 7 kHz differences).
    let dt = 0.004;
    let k = 50;
    let mut expected =
        config.gravity_in_base_m_per_s2 * (loads[0].load.mass_kg + loads[1].load.mass_kg);
    for (i, m) in loads.iter().enumerate() {
        let a =
            (coms[k + 1][i] - 2.0 * coms[k][i].coords + coms[k - 1][i].coords).coords / (dt * dt);
        expected -= a * m.load.mass_kg;
    }
    let truth = truths[k];
    let measured = truth.base_from_sensor.rotation * truth.true_wrench_in_sensor.force;
    let static_only = config.gravity_in_base_m_per_s2 * 118.0;
    println!("force in base: measured {measured:?}, expected {expected:?}, static {static_only:?}");
    assert!(
        (expected - static_only).norm() > 50.0,
        "the test must see a sizeable inertial force"
    );
    assert!(
        (measured - expected).norm() < 2.0,
        "measured {measured:?} vs expected {expected:?}"
    );
}

#[test]
fn a_structure_can_be_set_for_a_payload_mounted_later() {
    use featherlift_cell::sim::{LoadSlot, MountedLoad, StructureConfig};
    let mut config = SimConfig::new(robot(), Some(load("fixture_frame.toml")), None, 0.0);
    config.sensor = config.sensor.noiseless();
    assert!(config.structure.is_none());
    let mut parts = SimCell::new(config.clone(), 10).unwrap();
    let panel = MountedLoad {
        load: load("cabin_panel_100kg.toml"),
        sensor_from_load: nalgebra::Isometry3::translation(0.0, 0.0, 0.12),
    };
    parts.control.mount(LoadSlot::Payload, panel.clone());
    cycle(&mut parts, RobotCommand::Hold);
    let truth = parts.control.truth();
    assert!(truth.payload_on_arm && !truth.structure_present);
    // A structure the panel already presses 1 mm into.
    let base_from_panel = truth.base_from_sensor * panel.sensor_from_load;
    let mut structure = StructureConfig::facing(&panel.load, &base_from_panel, -0.001);
    structure.contact.normal_stiffness_n_per_m = -1.0;
    assert!(parts.control.set_structure(structure.clone()).is_err());
    structure.contact.normal_stiffness_n_per_m = 2.0e5;
    parts.control.set_structure(structure).unwrap();
    cycle(&mut parts, RobotCommand::Hold);
    let truth = parts.control.truth();
    assert!(truth.structure_present && truth.in_contact && truth.pins_engaged);
    // Eight points, 1 mm deep, 2e5 N/m each.
    assert!((truth.weight_carried_by_structure_n - 8.0 * 200.0).abs() < 1.0);
}
