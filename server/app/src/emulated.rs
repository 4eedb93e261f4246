//! The simulated cell behind the protocol emulators (`[sim] over_the_wire = true`): the cell
//! thread drives it with the real KUKA RSI and ATI Net F/T drivers over loopback UDP, the same
//! bytes the real devices exchange, while the server keeps the simulation's control handle
//! (virtual hand, loads, fastening) for `/api/sim/...`.
//!
//! ```text
//!   SimConfig ─▶ sim_backends ─┬─ SimRobot  ─▶ KukaEmulator (4 ms, <Rob>/<Sen>) ◀─UDP─▶ RsiDriver
//!                              ├─ SimWrench ─▶ NetFtEmulator (RDT 7 kHz, READCALINFO) ─▶ NetFtSensor
//!                              └─ SimControl ─▶ the server (/api/sim)
//! ```
//! The emulators run on their own threads for as long as the [`Emulators`] value lives (the
//! cell host keeps it). They keep time one of two ways ([`DeviceTiming`], `[sim] lockstep`):
//! - on the wall clock, as real devices: the controller's 4 ms deadlines and the box's 7 kHz
//!   schedule, their threads at the cell's SCHED_FIFO priority where the system allows it
//!   (`[cell] realtime_priority`). On normal scheduling a box thread woken 2 ms late sends, with
//!   a state, a sample from earlier in the robot's cycle than the inertial compensation assumes,
//!   and a late reply makes the controller hold a cycle: how the product behaves on a busy host.
//! - in lockstep with the cell on one virtual clock (`featherlift_emulator::lockstep`), paced in
//!   real time: every state comes with exactly the samples of the cycle it reports, and only an
//!   injected fault makes a reply late. The tests over the wire run this way.

use featherlift_cell::driver::{CellClock, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig, RsiDriver};
use featherlift_cell::sim::{SimConfig, SimControl};
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig};
use featherlift_emulator::lockstep::Lockstep;
use featherlift_emulator::netft::{NetFtEmulator, NetFtEmulatorConfig};
use featherlift_emulator::realtime::{RealtimeOnce, RealtimePlant, RealtimeSource};
use featherlift_emulator::sim::sim_backends;
use std::sync::Arc;

/// The Omega191's rate over RDT, Hz.
const SENSOR_RATE_HZ: u32 = 7000;

/// The running emulators (dropping them ends the devices' threads).
pub struct Emulators {
    _kuka: Arc<KukaEmulator>,
    _netft: NetFtEmulator,
}

/// Logs why the emulated controller ended its RSI session (as a real one shows a KSS message),
/// for as long as the emulator lives.
fn watch_session(kuka: &Arc<KukaEmulator>) {
    let weak = Arc::downgrade(kuka);
    let _ = std::thread::Builder::new()
        .name("kuka-emulator-watch".into())
        .spawn(move || {
            while let Some(kuka) = weak.upgrade() {
                if let Some(ended) = kuka.wait(std::time::Duration::from_millis(500)) {
                    let stats = kuka.stats();
                    tracing::error!(
                        ?ended,
                        cycles = stats.cycles,
                        late = stats.late,
                        "the emulated KUKA controller ended the RSI session"
                    );
                    return;
                }
            }
        });
}

impl std::fmt::Debug for Emulators {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Emulators { kuka, netft }")
    }
}

/// The drivers connected to the emulators of `sim`, the simulation's control and the emulators.
pub type EmulatedCell = (
    Box<dyn RobotLink>,
    Box<dyn WrenchSensor>,
    SimControl,
    Emulators,
    crate::metrics::DriverStats,
);

/// Logs what an emulated device thread's real-time set-up achieved.
fn log_realtime(device: &'static str, setup: &featherlift_cell::control::thread::RealtimeSetup) {
    match setup.fifo_priority {
        Some(p) => tracing::info!(device, priority = p, "emulator thread on SCHED_FIFO"),
        None => {
            tracing::warn!(device, warnings = ?setup.warnings, "emulator thread on normal scheduling")
        }
    }
}

/// How the emulated devices keep time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeviceTiming {
    /// On the wall clock, as real devices: the controller's 4 ms deadlines, the box's 7 kHz
    /// schedule; the device threads take this SCHED_FIFO priority where allowed.
    WallClock {
        /// SCHED_FIFO priority of the device threads (none: normal scheduling).
        realtime_priority: Option<u8>,
    },
    /// In lockstep with the cell on one virtual clock, paced in real time
    /// (`featherlift_emulator::lockstep`): the host's scheduling cannot make a reply late or a
    /// sample stale.
    Lockstep,
}

/// Starts both emulators on free loopback ports with `sim` behind them and connects the real
/// drivers to them, the devices keeping time as `timing` says.
pub fn start(
    sim: SimConfig,
    seed: u64,
    kinematics: Arc<dyn featherlift_core::Kinematics + Send + Sync>,
    timing: DeviceTiming,
) -> Result<EmulatedCell, String> {
    let mapping = AxisMapping::from_model(&sim.robot);
    let (arm, wrench, control) = sim_backends(sim, seed).map_err(|e| e.to_string())?;
    let (lockstep, realtime_priority) = match timing {
        DeviceTiming::WallClock { realtime_priority } => (None, realtime_priority),
        DeviceTiming::Lockstep => (Some(Lockstep::new(1.0)), None),
    };
    let arm = RealtimePlant::new(
        Box::new(arm),
        RealtimeOnce::new(realtime_priority, "kuka", log_realtime),
    );
    let wrench = RealtimeSource::new(
        Box::new(wrench),
        RealtimeOnce::new(realtime_priority, "netft", log_realtime),
    );
    let clock: Arc<dyn CellClock> = match &lockstep {
        Some(l) => l.clock(),
        None => Arc::new(MonotonicClock::new()),
    };
    let mut rsi = RsiConfig::new(([127, 0, 0, 1], 0).into(), 4);
    rsi.axis_mapping = mapping;
    let driver = RsiDriver::bind(rsi, clock.clone(), Some(kinematics))
        .map_err(|e| format!("RSI driver: {e}"))?;
    let box_config = NetFtEmulatorConfig {
        rate_hz: SENSOR_RATE_HZ,
        ..NetFtEmulatorConfig::default()
    };
    let netft = match &lockstep {
        Some(l) => NetFtEmulator::spawn_in_lockstep(box_config, Box::new(wrench), Arc::clone(l)),
        None => NetFtEmulator::spawn(box_config, Box::new(wrench)),
    }
    .map_err(|e| format!("Net F/T emulator: {e}"))?;
    let mut ft = NetFtConfig::new(netft.rdt_addr());
    ft.local_address = ([127, 0, 0, 1], 0).into();
    ft.rate_hz = SENSOR_RATE_HZ;
    let tcp = netft
        .tcp_addr()
        .ok_or("the Net F/T emulator has no TCP port")?;
    ft.counts = CountsSource::Readcalinfo { port: tcp.port() };
    let sensor = NetFtSensor::connect(ft, clock).map_err(|e| format!("Net F/T driver: {e}"))?;
    let target = driver
        .local_addr()
        .map_err(|e| format!("RSI driver: {e}"))?;
    let kuka_config = KukaEmulatorConfig::wide_axis_window(target);
    let kuka = match lockstep {
        Some(l) => KukaEmulator::spawn_in_lockstep(kuka_config, Box::new(arm), l),
        None => KukaEmulator::spawn(kuka_config, Box::new(arm)),
    }
    .map_err(|e| format!("KUKA emulator: {e}"))?;
    let kuka = Arc::new(kuka);
    watch_session(&kuka);
    let stats = crate::metrics::DriverStats {
        rsi: driver.stats_reader(),
        netft: sensor.stats_reader(),
    };
    Ok((
        Box::new(driver),
        Box::new(sensor),
        control,
        Emulators {
            _kuka: kuka,
            _netft: netft,
        },
        stats,
    ))
}
