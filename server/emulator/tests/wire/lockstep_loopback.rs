//! Lockstep on loopback, with the simulated cell behind both emulators and the real drivers: the
//! host's scheduling does not reach the cell. The driver side stalls on purpose for up to four
//! robot cycles between a state and its answer, and still:
//! - every state is 4 ms of cell time after the last (no gap, no late state);
//! - every state comes with exactly the samples of the cycle it reports (the box's rate times
//!   the cycle), the newest no older than the state;
//! - the emulated controller counts no late reply, and the cell time simulated equals the
//!   cycles run.
//!
//! And an injected fault is cell time: a `<Rob>` delayed by 30 ms arrives 34 ms of cell time
//! after the one before it, and its reply counts as late.

use featherlift_cell::driver::{RobotCommand, RobotLink, RobotState, WrenchSensor};
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig, RsiDriver};
use featherlift_cell::sim::{SimConfig, load_load_spec, load_robot_model};
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig, RsiFaults};
use featherlift_emulator::lockstep::Lockstep;
use featherlift_emulator::netft::{NetFtEmulator, NetFtEmulatorConfig};
use featherlift_emulator::sim::sim_backends;
use std::sync::Arc;
use std::time::Duration;

const RATE_HZ: u32 = 1000;
const CYCLE_NS: u64 = 4_000_000;
const SAMPLES_PER_CYCLE: usize = (RATE_HZ / 250) as usize;

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

struct Bench {
    driver: RsiDriver,
    sensor: NetFtSensor,
    kuka: KukaEmulator,
    _netft: NetFtEmulator,
    lockstep: Arc<Lockstep>,
}

fn bench() -> Bench {
    let robot = load_robot_model(repo("config/robots/kr300_r2500_ultra.toml")).unwrap();
    let fixture = load_load_spec(repo("config/loads/fixture_frame.toml")).unwrap();
    let mut sim = SimConfig::new(robot.clone(), Some(fixture), None, 0.05);
    sim.sensor.sample_rate_hz = f64::from(RATE_HZ);
    let (arm, ft, _control) = sim_backends(sim, 3).unwrap();
    let lockstep = Lockstep::new(1.0);
    let clock = lockstep.clock();
    let mut rsi = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    rsi.axis_mapping = AxisMapping::from_model(&robot);
    let driver = RsiDriver::bind(rsi, clock.clone(), None).unwrap();
    let box_config = NetFtEmulatorConfig {
        rate_hz: RATE_HZ,
        ..NetFtEmulatorConfig::default()
    };
    let netft =
        NetFtEmulator::spawn_in_lockstep(box_config, Box::new(ft), Arc::clone(&lockstep)).unwrap();
    let mut ft_config = NetFtConfig::new(netft.rdt_addr());
    ft_config.local_address = "127.0.0.1:0".parse().unwrap();
    ft_config.rate_hz = RATE_HZ;
    ft_config.counts = CountsSource::Readcalinfo {
        port: netft.tcp_addr().unwrap().port(),
    };
    let sensor = NetFtSensor::connect(ft_config, clock).unwrap();
    let kuka = KukaEmulator::spawn_in_lockstep(
        KukaEmulatorConfig::new(driver.local_addr().unwrap()),
        Box::new(arm),
        Arc::clone(&lockstep),
    )
    .unwrap();
    Bench {
        driver,
        sensor,
        kuka,
        _netft: netft,
        lockstep,
    }
}

/// One cycle on the driver side: the state, its samples (count, newest timestamp), then the
/// answer after `stall`.
fn cycle(b: &mut Bench, stall: Duration) -> (RobotState, usize, Option<u64>) {
    let state = b.driver.wait_state(Duration::from_secs(2)).unwrap();
    let (mut count, mut newest) = (0, None);
    b.sensor
        .poll(&mut |s| {
            count += 1;
            newest = Some(s.timestamp_ns);
        })
        .unwrap();
    std::thread::sleep(stall);
    b.driver.send_command(&RobotCommand::Hold).unwrap();
    (state, count, newest)
}

#[test]
fn a_stalled_cell_sees_neither_a_gap_nor_a_stale_sample_nor_a_late_reply() {
    let mut b = bench();
    // The first states also bring the stream's first record (the load before any step).
    let (mut previous, _, _) = cycle(&mut b, Duration::ZERO);
    for _ in 0..2 {
        previous = cycle(&mut b, Duration::ZERO).0;
    }
    let stalls_ms = [0u64, 3, 9, 16, 1, 12, 0, 5];
    for k in 0..120 {
        let stall = Duration::from_millis(stalls_ms[k % stalls_ms.len()]);
        let (state, samples, newest) = cycle(&mut b, stall);
        assert_eq!(
            state.timestamp_ns - previous.timestamp_ns,
            CYCLE_NS,
            "cycle {k}: states 4 ms of cell time apart"
        );
        assert_eq!(
            samples, SAMPLES_PER_CYCLE,
            "cycle {k}: the samples of exactly one cycle ({} ns of cell time)",
            state.timestamp_ns
        );
        assert!(newest.is_some_and(|t| t <= state.timestamp_ns));
        previous = state;
    }
    let stats = b.kuka.stats();
    assert_eq!(stats.late, 0, "no late reply: {stats:?}");
    assert!(stats.replies_on_time >= 122, "{stats:?}");
    // Cell time is the cycles run: at most the next cycle has begun.
    let now_ns = b.lockstep.now_ns();
    assert!(now_ns == previous.timestamp_ns || now_ns == previous.timestamp_ns + CYCLE_NS);
}

#[test]
fn an_injected_delay_is_cell_time_and_its_replies_are_late() {
    let mut b = bench();
    for _ in 0..5 {
        cycle(&mut b, Duration::ZERO);
    }
    let (mut previous, _, _) = cycle(&mut b, Duration::ZERO);
    b.kuka.set_faults(RsiFaults {
        delay_us: 30_000,
        ..RsiFaults::default()
    });
    // The knobs take effect at the controller's next cycle or the one after.
    let mut gaps_ns = Vec::new();
    for _ in 0..12 {
        let (state, _, _) = cycle(&mut b, Duration::ZERO);
        gaps_ns.push(state.timestamp_ns - previous.timestamp_ns);
        previous = state;
    }
    let late = b.kuka.stats().late;
    b.kuka.set_faults(RsiFaults::default());
    let delayed = gaps_ns
        .iter()
        .filter(|&&g| g == CYCLE_NS + 30_000_000)
        .count();
    let on_cycle = gaps_ns.iter().filter(|&&g| g == CYCLE_NS).count();
    assert_eq!(
        (delayed, on_cycle),
        (1, gaps_ns.len() - 1),
        "one state 34 ms of cell time after the last, then every 4 ms: {gaps_ns:?} ns"
    );
    assert!(
        (10..=12).contains(&late),
        "every delayed cycle's reply late for the controller: {late}"
    );
}
