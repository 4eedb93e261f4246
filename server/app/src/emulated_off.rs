//! Built without the `harness` feature: no protocol emulators, so `[sim] over_the_wire = true`
//! is refused at start with a message naming the key and the feature. The in-process simulated
//! cell and the real drivers are unaffected.

use featherlift_cell::driver::{RobotLink, WrenchSensor};
use featherlift_cell::sim::{SimConfig, SimControl};
use std::sync::Arc;

/// No emulators in this build (a value of this type cannot exist).
#[derive(Debug)]
pub enum Emulators {}

/// The drivers connected to the emulators, as in the harness build.
pub type EmulatedCell = (
    Box<dyn RobotLink>,
    Box<dyn WrenchSensor>,
    SimControl,
    Emulators,
    crate::metrics::DriverStats,
);

/// How the emulated devices would keep time, as in the harness build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeviceTiming {
    /// On the wall clock.
    WallClock {
        /// SCHED_FIFO priority of the device threads.
        realtime_priority: Option<u8>,
    },
    /// In lockstep with the cell.
    Lockstep,
}

/// Refuses: this build has no emulators.
pub fn start(
    _sim: SimConfig,
    _seed: u64,
    _kinematics: Arc<dyn featherlift_core::Kinematics + Send + Sync>,
    _timing: DeviceTiming,
) -> Result<EmulatedCell, String> {
    Err(
        "sim.over_the_wire = true needs the protocol emulators, and this server was built \
         without them (cargo feature `harness` of featherlift); use over_the_wire = false or a \
         build with default features"
            .to_owned(),
    )
}
