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
//! cell host keeps it). They stand in for real-time devices: with a real-time priority
//! configured for the cell (`[cell] realtime_priority`), their threads take the same SCHED_FIFO
//! priority where the system allows it (both sleep to their deadlines). The scenarios over the
//! wire set priority 20 (`scenario::over_the_wire_overrides`): on normal scheduling the Net F/T
//! thread, woken 2 ms late, sent the newest sample from earlier in the robot's cycle than the
//! inertial compensation assumes, and one cycle read 5.2-5.5 N·m against Mmax (4 panel runs in
//! 6). A configuration that sets `[sim] over_the_wire` itself keeps its own priority (0, normal
//! scheduling, in `config/default.toml`).

use featherlift_cell::driver::{CellClock, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_cell::drivers::rsi::{AxisMapping, RsiConfig, RsiDriver};
use featherlift_cell::sim::{SimConfig, SimControl};
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig};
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

/// Starts both emulators on free loopback ports with `sim` behind them and connects the real
/// drivers to them; the emulators' device threads take `realtime_priority` (SCHED_FIFO) where
/// allowed.
pub fn start(
    sim: SimConfig,
    seed: u64,
    kinematics: Arc<dyn featherlift_core::Kinematics + Send + Sync>,
    realtime_priority: Option<u8>,
) -> Result<EmulatedCell, String> {
    let mapping = AxisMapping::from_model(&sim.robot);
    let (arm, wrench, control) = sim_backends(sim, seed).map_err(|e| e.to_string())?;
    let arm = RealtimePlant::new(
        Box::new(arm),
        RealtimeOnce::new(realtime_priority, "kuka", log_realtime),
    );
    let wrench = RealtimeSource::new(
        Box::new(wrench),
        RealtimeOnce::new(realtime_priority, "netft", log_realtime),
    );
    let clock: Arc<dyn CellClock> = Arc::new(MonotonicClock::new());
    let mut rsi = RsiConfig::new(([127, 0, 0, 1], 0).into(), 4);
    rsi.axis_mapping = mapping;
    let driver = RsiDriver::bind(rsi, clock.clone(), Some(kinematics))
        .map_err(|e| format!("RSI driver: {e}"))?;
    let box_config = NetFtEmulatorConfig {
        rate_hz: SENSOR_RATE_HZ,
        ..NetFtEmulatorConfig::default()
    };
    let netft = NetFtEmulator::spawn(box_config, Box::new(wrench))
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
    let kuka = Arc::new(
        KukaEmulator::spawn(KukaEmulatorConfig::wide_axis_window(target), Box::new(arm))
            .map_err(|e| format!("KUKA emulator: {e}"))?,
    );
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
