//! The RDT stream of the emulated box, on its own thread.
//!
//! Requests (8 bytes, header 0x1234) arrive on the UDP socket; a start command (re)starts a stream
//! to the requester with `rdt_sequence` 1, 2, … (a second client takes the stream over, as on the
//! real box), honouring `sample_count` (0 = until stopped); 0x0000 stops, 0x0042 biases (the load
//! now becomes zero). Records are deadline-scheduled at the configured rate — one per datagram, or
//! `buffered_records` per datagram for command 0x0003 — with a free-running `ft_sequence` at
//! 7000 Hz, the status word (saturation when a reading leaves the calibrated range), and the
//! fault knobs applied per datagram. The handle may swap the knobs, order a loss burst, a stall
//! or a counter restart while the stream runs; each takes effect at the next datagram.

use super::config::{NetFtEmulatorConfig, SensorFaults, WrenchSource};
use crate::faults::{FaultDraws, PacketFate, fault_rng};
use crate::lockstep::Lockstep;
use featherlift_cell::drivers::netft::RdtRecord;
use featherlift_cell::drivers::netft::StatusWord;
use featherlift_cell::drivers::netft::codec::{
    RECORD_BYTES, RdtCommand, decode_request, encode_record, newton_metres_per_torque_unit,
    newtons_per_force_unit,
};
use featherlift_core::Wrench;
use rand_chacha::ChaCha8Rng;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod lockstep_stream;

/// Counters of the emulated box.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NetFtEmulatorStats {
    /// Valid requests received.
    pub requests: u64,
    /// Requests that did not decode.
    pub bad_requests: u64,
    /// Streams started.
    pub streams_started: u64,
    /// Records produced (each got an rdt_sequence).
    pub records: u64,
    /// Records put on the wire (a duplicated one counts once).
    pub records_sent: u64,
    /// Records dropped by the loss knob.
    pub records_lost: u64,
    /// Records sent twice.
    pub records_duplicated: u64,
    /// Records held back and sent after the next datagram.
    pub records_reordered: u64,
    /// Records with the saturation bit.
    pub records_saturated: u64,
    /// Stalls injected.
    pub stalls: u64,
    /// Bias commands applied.
    pub biases: u64,
    /// The stream is running.
    pub streaming: bool,
}

/// State shared with the handle.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub(crate) stats: Mutex<NetFtEmulatorStats>,
    pub(crate) shutdown: AtomicBool,
    /// Requests of the handle, applied at the next datagram.
    pub(crate) requests: Mutex<RuntimeFaults>,
    /// Datagrams still to drop in a burst.
    pub(crate) lose_next: AtomicU64,
}

/// Faults the handle orders while the stream runs.
#[derive(Debug, Default)]
pub(crate) struct RuntimeFaults {
    /// New fault knobs.
    pub(crate) faults: Option<SensorFaults>,
    /// Stop sending for this long, from now.
    pub(crate) stall: Option<Duration>,
    /// Restart the counters in place: `rdt_sequence` back to 0 (the next record is 1) and
    /// `ft_sequence` from 0, as after a box reboot.
    pub(crate) restart_sequence: bool,
}

struct Stream {
    client: SocketAddr,
    per_datagram: usize,
    remaining: Option<u64>,
    rdt_sequence: u32,
    produced: u64,
    next_due: Instant,
    stall_until: Option<Instant>,
    stalled_once: bool,
}

pub(crate) struct RdtServer {
    config: NetFtEmulatorConfig,
    socket: UdpSocket,
    source: Box<dyn WrenchSource>,
    shared: Arc<Shared>,
    rng: ChaCha8Rng,
    origin: Instant,
    ft_origin: Instant,
    bias: Wrench,
    stream: Option<Stream>,
    held: Option<Vec<u8>>,
    datagram: Vec<u8>,
    n_per_unit: f64,
    nm_per_unit: f64,
    /// Streams the source's readings as the controller steps ([`crate::lockstep`]) instead of
    /// on the wall clock's deadlines.
    lockstep: Option<Arc<Lockstep>>,
    /// The last reading sent in lockstep (what a bias or a new stream's first record takes).
    last_reading: Option<Wrench>,
    /// A load to send before the source's next reading (a new stream's first record).
    first_load: Option<Wrench>,
    /// In lockstep: the stream is stalled until this cell time, ns.
    stall_until_ns: Option<u64>,
}

impl RdtServer {
    pub(crate) fn new(
        config: NetFtEmulatorConfig,
        socket: UdpSocket,
        source: Box<dyn WrenchSource>,
        shared: Arc<Shared>,
        lockstep: Option<Arc<Lockstep>>,
    ) -> Self {
        Self {
            lockstep,
            last_reading: None,
            first_load: None,
            stall_until_ns: None,
            rng: fault_rng(config.faults.packets.seed),
            n_per_unit: newtons_per_force_unit(config.force_unit).unwrap_or(1.0),
            nm_per_unit: newton_metres_per_torque_unit(config.torque_unit).unwrap_or(1.0),
            config,
            socket,
            source,
            shared,
            origin: Instant::now(),
            ft_origin: Instant::now(),
            bias: Wrench::ZERO,
            stream: None,
            held: None,
            datagram: Vec::with_capacity(RECORD_BYTES * 256),
        }
    }

    fn update(&self, f: impl FnOnce(&mut NetFtEmulatorStats)) {
        if let Ok(mut s) = self.shared.stats.lock() {
            f(&mut s);
        }
    }

    pub(crate) fn run(mut self) -> io::Result<()> {
        self.socket.set_nonblocking(true)?;
        if let Some(lockstep) = self.lockstep.clone() {
            return self.run_in_lockstep(&lockstep);
        }
        let period = Duration::from_secs_f64(1.0 / f64::from(self.config.rate_hz.clamp(1, 7912)));
        while !self.shared.shutdown.load(Ordering::Relaxed) {
            let wait = match &self.stream {
                Some(s) => s.next_due.saturating_duration_since(Instant::now()),
                None => Duration::from_millis(20),
            };
            self.receive_requests(wait.max(Duration::from_micros(20)))?;
            self.apply_requests();
            self.stream_due(period)?;
        }
        Ok(())
    }

    /// Waits up to `wait` for requests and handles all that arrived.
    fn receive_requests(&mut self, wait: Duration) -> io::Result<()> {
        if !crate::wait::readable(&self.socket, wait)? {
            return Ok(());
        }
        let mut buf = [0u8; 64];
        loop {
            let (len, from) = match self.socket.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => return Ok(()),
                Err(e) => return Err(e),
            };
            match decode_request(&buf[..len]) {
                Ok((command, count)) => self.handle(command, count, from),
                Err(_) => self.update(|s| s.bad_requests += 1),
            }
        }
    }

    fn handle(&mut self, command: RdtCommand, count: u32, from: SocketAddr) {
        self.update(|s| s.requests += 1);
        let per_datagram = match command {
            RdtCommand::Stop => {
                self.stream = None;
                self.update(|s| s.streaming = false);
                return;
            }
            RdtCommand::SetBias => {
                self.bias = self.raw_load();
                self.update(|s| s.biases += 1);
                return;
            }
            RdtCommand::ResetThresholdLatch => return,
            RdtCommand::StartBuffered => self.config.buffered_records.max(1) as usize,
            RdtCommand::StartRealTime | RdtCommand::StartMultiUnit => 1,
        };
        self.stream = Some(Stream {
            client: from,
            per_datagram,
            remaining: (count > 0).then_some(u64::from(count)),
            rdt_sequence: 0,
            produced: 0,
            next_due: Instant::now(),
            stall_until: None,
            stalled_once: false,
        });
        self.update(|s| {
            s.streams_started += 1;
            s.streaming = true;
        });
    }

    /// Takes what the handle ordered since the last datagram.
    fn apply_requests(&mut self) {
        let Some(ordered) = self
            .shared
            .requests
            .lock()
            .ok()
            .map(|mut r| std::mem::take(&mut *r))
        else {
            return;
        };
        if let Some(faults) = ordered.faults {
            self.config.faults = faults;
        }
        let Some(stream) = self.stream.as_mut() else {
            return;
        };
        if let Some(stall) = ordered.stall {
            stream.stall_until = Some(Instant::now() + stall);
        }
        if ordered.restart_sequence {
            stream.rdt_sequence = 0;
            self.ft_origin = Instant::now();
        }
        if ordered.stall.is_some() {
            self.update(|s| s.stalls += 1);
        }
    }

    fn raw_load(&mut self) -> Wrench {
        if let Some(reading) = self.last_reading {
            return reading;
        }
        let t = self.origin.elapsed().as_secs_f64();
        self.source.wrench_in_sensor(t)
    }

    /// The load of the next record: the current one, or in lockstep the next reading (none:
    /// every reading was sent).
    fn next_load(&mut self) -> Option<Wrench> {
        if self.lockstep.is_none() {
            return Some(self.raw_load());
        }
        if let Some(load) = self.first_load.take() {
            return Some(load);
        }
        let reading = self.source.next_reading()?;
        self.last_reading = Some(reading);
        Some(reading)
    }

    /// One record of `load`.
    fn record(&mut self, rdt_sequence: u32, load: Wrench) -> (RdtRecord, bool) {
        let mut load = load - self.bias;
        let [fn_, tn] = self.config.noise;
        if fn_ > 0.0 || tn > 0.0 {
            let noise: [f64; 6] =
                std::array::from_fn(|i| self.rng.symmetric() * if i < 3 { fn_ } else { tn });
            load = load + Wrench::from_array(noise);
        }
        let values = load.to_array();
        let range = |i: usize| {
            if i < 3 {
                self.config.force_range_n
            } else {
                self.config.torque_range_nm
            }
        };
        let saturated = self.config.faults.saturate || (0..6).any(|i| values[i].abs() > range(i));
        let counts = std::array::from_fn(|i| {
            let (per_unit, cpu) = if i < 3 {
                (self.n_per_unit, f64::from(self.config.counts_per_force))
            } else {
                (self.nm_per_unit, f64::from(self.config.counts_per_torque))
            };
            let clipped = values[i].clamp(-range(i), range(i));
            (clipped / per_unit * cpu)
                .round()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        });
        let ft_sequence = (self.ft_origin.elapsed().as_secs_f64() * 7000.0) as u64 as u32;
        let status = if saturated {
            StatusWord::ERROR_SUMMARY | StatusWord::SATURATION
        } else {
            0
        };
        (
            RdtRecord {
                rdt_sequence,
                ft_sequence,
                status,
                counts,
            },
            saturated,
        )
    }

    /// Sends every datagram that is due.
    fn stream_due(&mut self, period: Duration) -> io::Result<()> {
        let now = Instant::now();
        let Some(stream) = self.stream.as_mut() else {
            return Ok(());
        };
        if now.saturating_duration_since(stream.next_due) > Duration::from_millis(100) {
            stream.next_due = now;
        }
        if let Some(until) = stream.stall_until {
            if now < until {
                stream.next_due = until;
                return Ok(());
            }
            stream.stall_until = None;
            stream.next_due = now;
        }
        while let Some(s) = self
            .stream
            .as_ref()
            .filter(|s| s.next_due <= Instant::now())
        {
            let n = s.per_datagram;
            let client = s.client;
            self.build_datagram(n);
            self.transmit(client)?;
            let Some(s) = self.stream.as_mut() else { break };
            s.next_due += period * n as u32;
            if s.remaining == Some(0) {
                self.stream = None;
                self.update(|st| st.streaming = false);
                break;
            }
            let stall = self.config.faults.stall_after_records;
            if !s.stalled_once && stall.is_some_and(|k| s.produced >= k) {
                s.stalled_once = true;
                s.stall_until =
                    Some(Instant::now() + Duration::from_millis(self.config.faults.stall_ms));
                self.update(|st| st.stalls += 1);
                break;
            }
        }
        Ok(())
    }

    pub(super) fn build_datagram(&mut self, n: usize) {
        self.datagram.clear();
        let mut saturated_count = 0;
        for _ in 0..n {
            if self.stream.as_ref().is_none_or(|s| s.remaining == Some(0)) {
                break;
            }
            let Some(load) = self.next_load() else {
                break;
            };
            let Some(s) = self.stream.as_mut() else {
                return;
            };
            s.rdt_sequence = s.rdt_sequence.wrapping_add(1);
            s.produced += 1;
            if let Some(r) = s.remaining.as_mut() {
                *r -= 1;
            }
            let seq = s.rdt_sequence;
            let (record, saturated) = self.record(seq, load);
            let mut bytes = [0u8; RECORD_BYTES];
            encode_record(&record, &mut bytes);
            self.datagram.extend_from_slice(&bytes);
            saturated_count += u64::from(saturated);
        }
        let records = (self.datagram.len() / RECORD_BYTES) as u64;
        self.update(|s| {
            s.records += records;
            s.records_saturated += saturated_count;
        });
    }

    /// Sends the built datagram through the fault knobs.
    fn transmit(&mut self, client: SocketAddr) -> io::Result<()> {
        let records = (self.datagram.len() / RECORD_BYTES) as u64;
        if records == 0 {
            return Ok(());
        }
        let burst = self
            .shared
            .lose_next
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1))
            .is_ok();
        let fate = if burst {
            PacketFate::Lose
        } else {
            self.config.faults.packets.draw(&mut self.rng)
        };
        let mut held_back = false;
        match fate {
            PacketFate::Lose => {}
            PacketFate::Reorder if self.held.is_none() => {
                self.held = Some(self.datagram.clone());
                held_back = true;
            }
            PacketFate::Duplicate => {
                self.socket.send_to(&self.datagram, client)?;
                self.socket.send_to(&self.datagram, client)?;
            }
            PacketFate::Send | PacketFate::Reorder => {
                self.socket.send_to(&self.datagram, client)?;
            }
        }
        if !held_back && let Some(old) = self.held.take() {
            self.socket.send_to(&old, client)?;
        }
        self.update(|s| {
            s.records_sent += if fate == PacketFate::Lose || held_back {
                0
            } else {
                records
            };
            s.records_lost += if fate == PacketFate::Lose { records } else { 0 };
            s.records_duplicated += if fate == PacketFate::Duplicate {
                records
            } else {
                0
            };
            s.records_reordered += if held_back { records } else { 0 };
        });
        Ok(())
    }
}
