//! The emulated KUKA controller (RSI side): [`KukaEmulator::spawn`] starts its cycle thread,
//! which sends `<Rob>` from an ephemeral UDP port to the configured address every cycle and
//! integrates the `<Sen>` replies (see [`controller`] for the semantics).

mod config;
mod controller;
pub mod plant;
mod stats;

pub use config::{KukaEmulatorConfig, LateCounting, RsiFaults};
pub use plant::{RobotPlant, ServoPlant};
pub use stats::{BreakOff, KukaStats, OVERRUN_NS};

use crate::lockstep::Lockstep;
use controller::{Controller, Shared};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A running emulated controller.
#[derive(Debug)]
pub struct KukaEmulator {
    local_addr: SocketAddr,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl KukaEmulator {
    /// Binds the controller's socket and starts sending to `config.target`.
    pub fn spawn(config: KukaEmulatorConfig, plant: Box<dyn RobotPlant>) -> std::io::Result<Self> {
        Self::start(config, plant, None)
    }

    /// As [`KukaEmulator::spawn`], its cycles in lockstep with the cell on `lockstep`'s clock
    /// (see [`crate::lockstep`]); `plant` steps one cycle per `<Rob>`.
    pub fn spawn_in_lockstep(
        config: KukaEmulatorConfig,
        plant: Box<dyn RobotPlant>,
        lockstep: Arc<Lockstep>,
    ) -> std::io::Result<Self> {
        Self::start(config, plant, Some(lockstep))
    }

    fn start(
        config: KukaEmulatorConfig,
        plant: Box<dyn RobotPlant>,
        lockstep: Option<Arc<Lockstep>>,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(config.bind)?;
        let local_addr = socket.local_addr()?;
        let shared = Arc::new(Shared::default());
        let controller = Controller::new(config, socket, plant, Arc::clone(&shared), lockstep);
        let thread = std::thread::Builder::new()
            .name("kuka-emulator".to_owned())
            .spawn(move || controller.run())?;
        Ok(Self {
            local_addr,
            shared,
            thread: Some(thread),
        })
    }

    /// The controller's (ephemeral) source address.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// Replaces the fault knobs from the next cycle on (the seeded random source continues), e.g.
    /// to start duplicates or stale IPOCs in the middle of a session.
    pub fn set_faults(&self, faults: RsiFaults) {
        if let Ok(mut slot) = self.shared.faults.lock() {
            *slot = Some(faults);
        }
    }

    /// Drops the next `cycles` `<Rob>` datagrams: a loss burst, or "the robot stops sending"
    /// for that long. The controller still waits for and counts the replies it does not get,
    /// so a burst of `Timeout` cycles or more ends the session with RSITimeout, as on a KR C4.
    pub fn lose_next(&self, cycles: u64) {
        self.shared.lose_next.store(cycles, Ordering::Relaxed);
    }

    /// A copy of the counters now.
    pub fn stats(&self) -> KukaStats {
        self.shared
            .stats
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// The longest overrun of the controller's cycle since the last call (or start), and
    /// resets it: the host's stall of the emulated controller over a stretch of a test.
    pub fn take_longest_overrun(&self) -> Duration {
        let ns = self
            .shared
            .stats
            .lock()
            .map(|mut s| std::mem::take(&mut s.longest_overrun_ns))
            .unwrap_or(0);
        Duration::from_nanos(ns)
    }

    /// Why the session ended, if it has.
    pub fn outcome(&self) -> Option<BreakOff> {
        self.shared
            .stats
            .lock()
            .ok()
            .and_then(|s| s.outcome.clone())
    }

    /// Waits up to `timeout` for the session to end.
    pub fn wait(&self, timeout: Duration) -> Option<BreakOff> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(outcome) = self.outcome() {
                return Some(outcome);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Stops the controller and returns its final counters.
    pub fn shutdown(mut self) -> KukaStats {
        self.stop_thread();
        self.stats()
    }

    fn stop_thread(&mut self) {
        self.shared.shutdown.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for KukaEmulator {
    fn drop(&mut self) {
        self.stop_thread();
    }
}
