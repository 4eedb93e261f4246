//! The emulated ATI Net F/T box: RDT over UDP ([`rdt`]), READCALINFO over TCP and
//! `/netftapi2.xml` over HTTP ([`side`]), each on its own thread, all on configurable ports.

mod config;
mod rdt;
mod side;

pub use config::{ConstantWrench, NetFtEmulatorConfig, SensorFaults, WrenchSource};
pub use rdt::NetFtEmulatorStats;
pub use side::netftapi2_xml;

use crate::lockstep::Lockstep;
use rdt::{RdtServer, RuntimeFaults, Shared};
use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// A running emulated Net F/T box.
#[derive(Debug)]
pub struct NetFtEmulator {
    rdt_addr: SocketAddr,
    tcp_addr: Option<SocketAddr>,
    http_addr: Option<SocketAddr>,
    shared: Arc<Shared>,
    side_shutdown: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

fn spawn_named(name: &str, f: impl FnOnce() + Send + 'static) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new().name(name.to_owned()).spawn(f)
}

impl NetFtEmulator {
    /// Binds the configured ports and starts serving; `source` is what the transducer feels.
    pub fn spawn(
        config: NetFtEmulatorConfig,
        source: Box<dyn WrenchSource>,
    ) -> std::io::Result<Self> {
        Self::start(config, source, None)
    }

    /// As [`NetFtEmulator::spawn`], the RDT stream in lockstep with the controller on
    /// `lockstep` (see [`crate::lockstep`]): `source`'s readings go out as each plant step ends.
    pub fn spawn_in_lockstep(
        config: NetFtEmulatorConfig,
        source: Box<dyn WrenchSource>,
        lockstep: Arc<Lockstep>,
    ) -> std::io::Result<Self> {
        Self::start(config, source, Some(lockstep))
    }

    fn start(
        config: NetFtEmulatorConfig,
        source: Box<dyn WrenchSource>,
        lockstep: Option<Arc<Lockstep>>,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(config.rdt_bind)?;
        let rdt_addr = socket.local_addr()?;
        let shared = Arc::new(Shared::default());
        let side_shutdown = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        let mut tcp_addr = None;
        if let Some(bind) = config.tcp_bind {
            let listener = TcpListener::bind(bind)?;
            tcp_addr = Some(listener.local_addr()?);
            let (c, stop) = (config.clone(), Arc::clone(&side_shutdown));
            threads.push(spawn_named("netft-tcp", move || {
                side::accept_loop(listener, stop, |s| side::serve_tcp(s, &c));
            })?);
        }
        let mut http_addr = None;
        if let Some(bind) = config.http_bind {
            let listener = TcpListener::bind(bind)?;
            http_addr = Some(listener.local_addr()?);
            let (c, stop) = (config.clone(), Arc::clone(&side_shutdown));
            threads.push(spawn_named("netft-http", move || {
                side::accept_loop(listener, stop, |s| side::serve_http(s, &c));
            })?);
        }
        let server = RdtServer::new(config, socket, source, Arc::clone(&shared), lockstep);
        threads.push(spawn_named("netft-rdt", move || {
            let _ = server.run();
        })?);
        Ok(Self {
            rdt_addr,
            tcp_addr,
            http_addr,
            shared,
            side_shutdown,
            threads,
        })
    }

    /// The RDT UDP address.
    pub fn rdt_addr(&self) -> SocketAddr {
        self.rdt_addr
    }

    /// The READCALINFO TCP address, if served.
    pub fn tcp_addr(&self) -> Option<SocketAddr> {
        self.tcp_addr
    }

    /// The HTTP address, if served.
    pub fn http_addr(&self) -> Option<SocketAddr> {
        self.http_addr
    }

    /// Replaces the fault knobs from the next datagram on (the seeded random source continues),
    /// e.g. to start duplicates, reordering or saturation in the middle of a stream.
    pub fn set_faults(&self, faults: SensorFaults) {
        self.order(|r| r.faults = Some(faults));
    }

    /// Drops the next `datagrams` datagrams (one record each in real-time mode): a loss burst.
    /// The records still get their `rdt_sequence`, so the client sees the gap.
    pub fn lose_next(&self, datagrams: u64) {
        self.shared.lose_next.store(datagrams, Ordering::Relaxed);
    }

    /// Stops sending for `duration` from now, then resumes with the next `rdt_sequence`.
    pub fn stall_for(&self, duration: Duration) {
        self.order(|r| r.stall = Some(duration));
    }

    /// Restarts the counters in place, as after a box reboot: `rdt_sequence` jumps back to 0
    /// (the next record carries 1) and `ft_sequence` counts again from 0.
    pub fn restart_sequence(&self) {
        self.order(|r| r.restart_sequence = true);
    }

    fn order(&self, f: impl FnOnce(&mut RuntimeFaults)) {
        if let Ok(mut r) = self.shared.requests.lock() {
            f(&mut r);
        }
    }

    /// A copy of the counters now.
    pub fn stats(&self) -> NetFtEmulatorStats {
        self.shared.stats.lock().map(|s| *s).unwrap_or_default()
    }

    /// Stops every thread and returns the final counters.
    pub fn shutdown(mut self) -> NetFtEmulatorStats {
        self.stop_threads();
        self.stats()
    }

    fn stop_threads(&mut self) {
        self.shared.shutdown.store(true, Ordering::Relaxed);
        self.side_shutdown.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for NetFtEmulator {
    fn drop(&mut self) {
        self.stop_threads();
    }
}
