//! The whole chain on loopback with the simulated cell behind both emulators: the RSI driver sees
//! the simulated arm's joints (through the KUKA axis mapping and 4-decimal `<Rob>` text) and the
//! Net F/T driver reads the simulated fixture's weight (through RDT counts and READCALINFO).

use featherlift_cell::driver::{LinkError, RobotCommand, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig, RsiDriver};
use featherlift_cell::sim::config::DEFAULT_INITIAL_JOINTS_RAD;
use featherlift_cell::sim::{SimConfig, load_load_spec, load_robot_model};
use featherlift_core::{STANDARD_GRAVITY_M_PER_S2, Wrench};
use featherlift_emulator::kuka::{BreakOff, KukaEmulator, KukaEmulatorConfig};
use featherlift_emulator::netft::{NetFtEmulator, NetFtEmulatorConfig};
use featherlift_emulator::sim::sim_backends;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn drivers_see_the_simulated_arm_and_fixture_weight() {
    let robot = load_robot_model(repo("config/robots/kr300_r2500_ultra.toml")).unwrap();
    let fixture = load_load_spec(repo("config/loads/fixture_frame.toml")).unwrap();
    let mass_kg = fixture.mass_kg;
    let mut sim = SimConfig::new(robot.clone(), Some(fixture), None, 0.05);
    sim.sensor = sim.sensor.noiseless();
    sim.sensor.initial_offset = Wrench::ZERO;
    let (arm, ft, _control) = sim_backends(sim, 3).unwrap();

    let clock = Arc::new(MonotonicClock::new());
    let mut rsi = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    rsi.axis_mapping = AxisMapping::from_model(&robot);
    let mut driver = RsiDriver::bind(rsi, clock.clone(), None).unwrap();
    let box_ = NetFtEmulator::spawn(NetFtEmulatorConfig::default(), Box::new(ft)).unwrap();
    let mut kuka = KukaEmulatorConfig::new(driver.local_addr().unwrap());
    kuka.max_cycles = Some(50);
    let emulator = KukaEmulator::spawn(kuka, Box::new(arm)).unwrap();
    let mut netft = NetFtConfig::new(box_.rdt_addr());
    netft.local_address = "127.0.0.1:0".parse().unwrap();
    netft.counts = CountsSource::Readcalinfo {
        port: box_.tcp_addr().unwrap().port(),
    };
    let mut sensor = NetFtSensor::connect(netft, clock).unwrap();

    let mut last_force = None;
    let mut states = 0u64;
    let deadline = Instant::now() + Duration::from_secs(20);
    // Until the controller has ended the session (50 cycles) and nothing is left in flight: a
    // quiet gap alone could be a scheduling stall on a loaded machine.
    loop {
        let ended = emulator.outcome().is_some();
        let state = match driver.wait_state(Duration::from_millis(50)) {
            Ok(state) => state,
            Err(LinkError::Timeout { .. }) if ended => break,
            Err(LinkError::Timeout { .. } | LinkError::Malformed { .. }) => {
                assert!(Instant::now() < deadline, "the session never ended");
                continue;
            }
            Err(e) => panic!("{e}"),
        };
        for (q, q0) in state
            .joints_rad
            .iter()
            .zip(DEFAULT_INITIAL_JOINTS_RAD.iter())
        {
            assert!((q - q0).abs() < 1e-5, "{:?}", state.joints_rad);
        }
        driver.send_command(&RobotCommand::Hold).unwrap();
        sensor
            .poll(&mut |s| last_force = Some(s.wrench_in_sensor.force))
            .unwrap();
        states += 1;
    }
    let kuka_stats = emulator.shutdown();
    assert_eq!(kuka_stats.outcome, Some(BreakOff::Finished));
    assert_eq!(states, kuka_stats.sent);
    let force = last_force.expect("the sensor delivered samples");
    let weight_n = mass_kg * STANDARD_GRAVITY_M_PER_S2;
    assert!(
        (force.norm() - weight_n).abs() < 0.6,
        "|F| = {} N, fixture weighs {weight_n} N",
        force.norm()
    );
}
