//! The cell over the wire, for the wire scenarios and the fault matrix.
//!
//! ```text
//!  SimCell (featherlift_cell::sim) ─┬─ SimRobot ─ RecordingPlant ─ KukaEmulator ──UDP <Rob>/<Sen>──┐
//!                                   └─ SimWrench ─────────────── NetFtEmulator ──UDP RDT, TCP ──┐ │
//!  test thread: SimControl (hand, loads), CellHandle (commands, snapshots)                     │ │
//!  cell thread (spawn_cell) ◀── NetFtSensor::connect ◀─────────────────────────────────────────┘ │
//!                           ◀── RsiDriver::bind ◀────────────────────────────────────────────────┘
//! ```
//! Everything runs on 127.0.0.1, the emulated devices in lockstep with the cell on one virtual
//! clock paced in real time (`featherlift_emulator::lockstep`): the KUKA emulator's 4 ms cycle
//! clocks the cell thread and steps the simulation, and a stall of the host delays the whole
//! cell instead of making a reply late or a sample stale. The rig's times ([`WireRig::now`],
//! [`Applied::at`], snapshots through [`WireRig::clock_origin`]) are cell time. [`RecordingPlant`] logs every axis command the emulated
//! controller applies to the arm (after HOLDON and AXISCORR), so a test can prove what the robot
//! was actually made to do. The cell rigs' helpers (robot model, cell configuration, holder) come
//! from the cell crate's `control_support`, shared through `#[path]`.

#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

#[path = "../../../cell/tests/control_support/mod.rs"]
pub mod control_support;
pub mod matrix;
pub mod steps;
pub mod trace;

use control_support::{HOLDER, cell_config_for, config_path, fast_settings, kr300};
use featherlift_cell::control::{CellCommand, CellConfig, CellHandle, CellMode, CellSnapshot};
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig, RsiDriver};
use featherlift_cell::sim::{SimConfig, SimControl, SimTruth, load_load_spec};
use featherlift_core::frames::KukaFrame;
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig, RobotPlant};
use featherlift_emulator::lockstep::Lockstep;
use featherlift_emulator::netft::{NetFtEmulator, NetFtEmulatorConfig};
use featherlift_emulator::realtime::{RealtimeOnce, RealtimeSource};
use featherlift_emulator::sim::{SimRobot, sim_backends};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The F/T rate of the wire tests, Hz (the Omega191's box streams up to 7000; 1 kHz keeps the
/// suite light on two cores and still gives four fresh samples per robot cycle).
pub const SENSOR_RATE_HZ: u32 = 1000;

/// One axis command the emulated controller applied to the arm.
#[derive(Debug, Clone, Copy)]
pub struct Applied {
    /// When it was applied, cell time ([`RigClock::now`]).
    pub at: Instant,
    /// A1..A6, degrees.
    pub axes_deg: [f64; 6],
    /// The flange pose of those axes.
    pub flange: KukaFrame,
    /// The simulation's ground truth after the cycle these axes drove.
    pub truth: SimTruth,
    /// How long the simulated cycle took to compute, on the emulator's thread.
    pub step: Duration,
}

/// Every applied command, in order: the emulator thread sends, the test drains (no lock the
/// test thread could hold while the real-time emulator thread waits).
pub struct CommandLog {
    incoming: Receiver<Applied>,
    seen: Mutex<Vec<Applied>>,
}

impl CommandLog {
    fn all(&self) -> std::sync::MutexGuard<'_, Vec<Applied>> {
        let mut seen = self.seen.lock().unwrap();
        seen.extend(self.incoming.try_iter());
        seen
    }
}

/// How much longer than its cell time a wait may last on the wall clock.
const WALL_GRACE: Duration = Duration::from_secs(1);

/// Real-time priority of the rig's threads (cell, emulated controller, emulated sensor) when
/// the system allows SCHED_FIFO: the suite shares two cores with compilers in CI.
pub const RT_PRIORITY: u8 = 20;

/// SCHED_FIFO for an emulated device's thread at its first call (silently stays normal where
/// not allowed).
fn realtime_once(device: &'static str) -> RealtimeOnce {
    RealtimeOnce::new(Some(RT_PRIORITY), device, |_, _| {})
}

/// The rig's clock: cell time as an `Instant` (the wall instant of cell time 0 plus the
/// lockstep clock), so that rig times compare and subtract like instants.
#[derive(Debug, Clone)]
pub struct RigClock {
    origin: Instant,
    lockstep: Arc<Lockstep>,
}

impl RigClock {
    /// Cell time now.
    pub fn now(&self) -> Instant {
        self.origin + Duration::from_nanos(self.lockstep.now_ns())
    }
}

/// The simulated arm, logging each command the controller applies before moving.
pub struct RecordingPlant {
    inner: SimRobot,
    log: Sender<Applied>,
    realtime: RealtimeOnce,
    slowest_step_ns: Arc<AtomicU64>,
    clock: RigClock,
}

impl RobotPlant for RecordingPlant {
    fn setpoint_axes_deg(&self) -> [f64; 6] {
        self.inner.setpoint_axes_deg()
    }

    fn step(&mut self, commanded_axes_deg: &[f64; 6], dt_s: f64) -> [f64; 6] {
        self.realtime.raise();
        let flange = self.inner.pose(commanded_axes_deg).unwrap_or_default();
        let (at, wall) = (self.clock.now(), Instant::now());
        let measured = self.inner.step(commanded_axes_deg, dt_s);
        let step = wall.elapsed();
        let _ = self.log.send(Applied {
            at,
            axes_deg: *commanded_axes_deg,
            flange,
            truth: *self.inner.truth(),
            step,
        });
        let took_ns = u64::try_from(step.as_nanos()).unwrap_or(u64::MAX);
        self.slowest_step_ns.fetch_max(took_ns, Ordering::Relaxed);
        measured
    }

    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame> {
        self.inner.pose(axes_deg)
    }

    fn axes_of(&self, pose: &KukaFrame, near_deg: &[f64; 6]) -> Option<[f64; 6]> {
        self.inner.axes_of(pose, near_deg)
    }
}

/// A cell thread on the real drivers against both emulators of one simulated cell.
pub struct WireRig {
    pub handle: CellHandle,
    pub sim: SimControl,
    pub config: SimConfig,
    pub kuka: KukaEmulator,
    pub netft: NetFtEmulator,
    pub log: CommandLog,
    /// Cell time when the rig was up.
    pub started: Instant,
    /// Cell time 0 as an `Instant`: a snapshot's `timestamp_ns` after it is cell time.
    pub clock_origin: Instant,
    pub clock: RigClock,
    slowest_step_ns: Arc<AtomicU64>,
}

/// The paper's cell with the fixture frame and `payload` (a file under config/loads/), the
/// structure `standoff_m` below the part.
pub fn paper_cell(payload: Option<&str>, standoff_m: f64) -> SimConfig {
    let fixture = load_load_spec(config_path("loads/fixture_frame.toml")).expect("fixture loads");
    let payload =
        payload.map(|p| load_load_spec(config_path(&format!("loads/{p}"))).expect("payload loads"));
    let mut sim = SimConfig::new(kr300(), Some(fixture), payload, standoff_m);
    sim.sensor.sample_rate_hz = f64::from(SENSOR_RATE_HZ);
    sim
}

impl WireRig {
    /// Starts the emulators on `sim` and the cell thread on the real drivers (quicker
    /// calibration settling than the product's defaults, as the in-process rigs use).
    pub fn start(sim: SimConfig, seed: u64) -> WireRig {
        Self::start_with(sim, seed, fast_settings)
    }

    /// As [`WireRig::start`], with a chance to adjust the cell configuration.
    pub fn start_with(sim: SimConfig, seed: u64, adjust: impl FnOnce(&mut CellConfig)) -> WireRig {
        let (arm, ft, control) = sim_backends(sim.clone(), seed).expect("simulated cell");
        let lockstep = Lockstep::new(1.0);
        let clock = lockstep.clock();
        let rig_clock = RigClock {
            origin: Instant::now(),
            lockstep: Arc::clone(&lockstep),
        };
        let clock_origin = rig_clock.origin;
        let mut rsi = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
        rsi.axis_mapping = AxisMapping::from_model(&sim.robot);
        let driver = RsiDriver::bind(rsi, clock.clone(), None).expect("RSI driver binds");
        let box_config = NetFtEmulatorConfig {
            rate_hz: SENSOR_RATE_HZ,
            ..NetFtEmulatorConfig::default()
        };
        let source = RealtimeSource::new(Box::new(ft), realtime_once("netft"));
        let netft =
            NetFtEmulator::spawn_in_lockstep(box_config, Box::new(source), Arc::clone(&lockstep))
                .expect("Net F/T emulator");
        let mut ft_config = NetFtConfig::new(netft.rdt_addr());
        ft_config.local_address = "127.0.0.1:0".parse().unwrap();
        ft_config.rate_hz = SENSOR_RATE_HZ;
        ft_config.counts = CountsSource::Readcalinfo {
            port: netft.tcp_addr().unwrap().port(),
        };
        let sensor = NetFtSensor::connect(ft_config, clock).expect("Net F/T driver connects");
        let mut config = cell_config_for(&sim);
        config.realtime_priority = Some(RT_PRIORITY);
        adjust(&mut config);
        let (sender, incoming) = std::sync::mpsc::channel();
        let slowest_step_ns = Arc::new(AtomicU64::new(0));
        let log = CommandLog {
            incoming,
            seen: Mutex::new(Vec::new()),
        };
        let plant = RecordingPlant {
            inner: arm,
            log: sender,
            realtime: realtime_once("kuka"),
            slowest_step_ns: slowest_step_ns.clone(),
            clock: rig_clock.clone(),
        };
        let kuka = KukaEmulator::spawn_in_lockstep(
            KukaEmulatorConfig::wide_axis_window(driver.local_addr().unwrap()),
            Box::new(plant),
            lockstep,
        )
        .expect("KUKA emulator");
        let handle =
            featherlift_cell::control::spawn_cell(Box::new(driver), Box::new(sensor), config)
                .expect("cell thread");
        let rig = WireRig {
            handle,
            sim: control,
            config: sim,
            kuka,
            netft,
            log,
            started: rig_clock.now(),
            clock_origin,
            clock: rig_clock,
            slowest_step_ns,
        };
        rig.wait_until(Duration::from_secs(3), |s| s.mode == CellMode::Idle);
        assert_eq!(rig.snapshot().mode, CellMode::Idle, "the cell connects");
        rig
    }

    pub fn snapshot(&self) -> CellSnapshot {
        self.handle.snapshot()
    }

    /// Sends a command and waits for its answer.
    pub fn send(
        &self,
        command: CellCommand,
    ) -> Result<featherlift_cell::control::CommandAck, featherlift_cell::control::Refusal> {
        // In lockstep the cell answers at its next cycle, which a busy host delays on the wall.
        self.handle.submit(command)?.wait_within(WALL_GRACE)
    }

    /// Polls the snapshot every 2 ms until `done` or `timeout`; true when `done` said so.
    pub fn wait_until(&self, timeout: Duration, done: impl FnMut(&CellSnapshot) -> bool) -> bool {
        self.poll(timeout, None, done)
    }

    /// As [`WireRig::wait_until`], sending the enabling heartbeat every 50 ms meanwhile (the
    /// operator keeps the hold-to-run pressed).
    pub fn wait_enabled(&self, timeout: Duration, done: impl FnMut(&CellSnapshot) -> bool) -> bool {
        self.poll(timeout, Some(HOLDER), done)
    }

    fn poll(
        &self,
        timeout: Duration,
        holder: Option<u64>,
        mut done: impl FnMut(&CellSnapshot) -> bool,
    ) -> bool {
        // The test thread is the operator's hold-to-run: starved for 200 ms, the enabling lapses.
        let _ = featherlift_cell::control::thread::configure_realtime(Some(RT_PRIORITY), false);
        // `timeout` is cell time; the wall guard ends the wait where cell time stops (the
        // emulated controller broke the session off) or the host holds it back for long.
        let (end, wall_end) = (self.now() + timeout, Instant::now() + timeout + WALL_GRACE);
        let beat = Duration::from_millis(50);
        let mut last_beat: Option<(Instant, Instant)> = None;
        loop {
            if let Some(holder_id) = holder
                && last_beat
                    .is_none_or(|(cell, wall)| self.now() >= cell + beat || wall.elapsed() >= beat)
            {
                let _ = self
                    .handle
                    .submit(CellCommand::EnablingHeartbeat { holder_id });
                last_beat = Some((self.now(), Instant::now()));
            }
            if done(&self.snapshot()) {
                return true;
            }
            if self.now() >= end || Instant::now() >= wall_end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Cell time now.
    pub fn now(&self) -> Instant {
        self.clock.now()
    }

    /// The applied commands from `since` (cell time) on.
    pub fn applied_since(&self, since: Instant) -> Vec<Applied> {
        let log = self.log.all();
        log.iter().filter(|a| a.at >= since).copied().collect()
    }

    /// The emulated controller's longest cycle so far (between two applied commands) and when
    /// it ended, s after start: tells a slow emulator thread from a slow cell.
    pub fn longest_cycle(&self) -> (Duration, f64) {
        let log = self.log.all();
        log.windows(2)
            .map(|w| (w[1].at - w[0].at, (w[1].at - self.started).as_secs_f64()))
            .max_by(|a, b| a.0.cmp(&b.0))
            .unwrap_or_default()
    }

    /// The slowest step of the simulated arm (one simulated cycle, on the emulator's thread).
    pub fn slowest_step(&self) -> Duration {
        Duration::from_nanos(self.slowest_step_ns.load(Ordering::Relaxed))
    }

    /// The last applied command.
    pub fn last_applied(&self) -> Applied {
        *self
            .log
            .all()
            .last()
            .expect("the controller applied commands")
    }
}

/// Distance between two flange positions, mm.
pub fn distance_mm(a: &KukaFrame, b: &KukaFrame) -> f64 {
    ((a.x_mm - b.x_mm).powi(2) + (a.y_mm - b.y_mm).powi(2) + (a.z_mm - b.z_mm).powi(2)).sqrt()
}

/// Largest axis difference, degrees.
pub fn axes_diff_deg(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}
