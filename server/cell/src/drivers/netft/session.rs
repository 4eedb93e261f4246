//! The Net F/T session: the [`WrenchSensor`] the cell thread polls on real hardware.
//!
//! [`NetFtSensor::connect`] reads the counts-per-unit (READCALINFO, netftapi2.xml, or config),
//! binds a UDP socket connected to the sensor (the OS then drops datagrams from anyone else)
//! with a kernel receive buffer sized for `receive_buffer_ms` of stream (so a stall of the cell
//! thread shorter than that loses nothing),
//! sends the start request until the first record arrives (it is unacknowledged UDP), and takes
//! the software bias if configured. `poll` then drains the socket without blocking: each record's
//! `rdt_sequence` is compared with the last accepted one using wrapping arithmetic — a gap is
//! counted as lost, a repeated or older record is counted and dropped (never delivered as fresh) —
//! and the rest is scaled to N and N·m, biased, stamped with the kernel's receive time on the
//! cell clock ([`super::stamp`]; records of a buffered datagram back-dated by their period) and
//! handed over.
//! Dropping the sensor sends the stop request.

use super::codec::{RECORD_BYTES, RdtCommand, decode_datagram, encode_request};
pub use super::setup::NetFtError;
use super::setup::{counts_per_unit, size_receive_buffer, socket_error, validate};
use super::stamp::StampedReceiver;
use super::types::{BiasMode, CountsPerUnit, NetFtConfig, NetFtCounters, RdtRecord, StatusWord};
use crate::driver::{CellClock, SensorError, WrenchSample, WrenchSensor};
use crate::drivers::published::{StatsReader, StatsWriter, stats_channel};
use featherlift_core::Wrench;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Largest buffered datagram accepted, in records.
const MAX_RECORDS_PER_DATAGRAM: usize = 256;
/// Datagrams drained per poll at most (bounds the time one poll can take).
const MAX_DATAGRAMS_PER_POLL: usize = 4096;
/// A record further behind the last one than this starts a new stream rather than being late.
const REORDER_WINDOW: i32 = 1024;

/// The ATI Net F/T RDT driver.
pub struct NetFtSensor {
    config: NetFtConfig,
    socket: UdpSocket,
    clock: Arc<dyn CellClock>,
    scale: CountsPerUnit,
    counters: NetFtCounters,
    stats: StatsWriter<NetFtCounters>,
    stats_reader: StatsReader<NetFtCounters>,
    bias: Option<Wrench>,
    buffer: Box<[u8]>,
    /// Kernel receive timestamps of the datagrams ([`super::stamp`]).
    stamps: StampedReceiver,
    /// Length of a datagram received during start-up and not yet handed over.
    pending_len: Option<usize>,
    period_ns: u64,
    stopped: bool,
}

impl std::fmt::Debug for NetFtSensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NetFtSensor")
            .field("config", &self.config)
            .field("scale", &self.scale)
            .field("counters", &self.counters)
            .field("bias", &self.bias)
            .finish_non_exhaustive()
    }
}

impl NetFtSensor {
    /// Reads the calibration, starts the stream (with retries) and takes the bias if configured.
    pub fn connect(config: NetFtConfig, clock: Arc<dyn CellClock>) -> Result<Self, NetFtError> {
        validate(&config)?;
        let scale = counts_per_unit(&config)?;
        let socket = UdpSocket::bind(config.local_address).map_err(socket_error("bind"))?;
        socket
            .connect(config.address)
            .map_err(socket_error("connect"))?;
        let counters = NetFtCounters {
            receive_buffer_bytes: size_receive_buffer(&socket, &config),
            ..NetFtCounters::default()
        };
        let (stats, stats_reader) = stats_channel(&counters);
        let stamps = StampedReceiver::new(&socket);
        if !stamps.enabled() {
            tracing::warn!(
                "the kernel refused SO_TIMESTAMPNS on the Net F/T socket: samples are stamped \
                 when the cell reads them (counted as unstamped datagrams)"
            );
        }
        let mut sensor = Self {
            period_ns: 1_000_000_000 / u64::from(config.rate_hz),
            config,
            socket,
            clock,
            scale,
            counters,
            stats,
            stats_reader,
            bias: None,
            buffer: vec![0u8; RECORD_BYTES * MAX_RECORDS_PER_DATAGRAM].into_boxed_slice(),
            stamps,
            pending_len: None,
            stopped: false,
        };
        sensor.start()?;
        if sensor.config.bias == BiasMode::OnStart {
            sensor.take_bias()?;
        }
        sensor
            .socket
            .set_nonblocking(true)
            .map_err(socket_error("set non-blocking"))?;
        Ok(sensor)
    }

    fn start(&mut self) -> Result<(), NetFtError> {
        let command = if self.config.buffered {
            RdtCommand::StartBuffered
        } else {
            RdtCommand::StartRealTime
        };
        let wait = Duration::from_millis(self.config.start_wait_ms.max(1));
        self.socket
            .set_read_timeout(Some(wait))
            .map_err(socket_error("set timeout"))?;
        for _ in 0..self.config.start_attempts {
            self.socket
                .send(&encode_request(command, 0))
                .map_err(socket_error("send start"))?;
            self.counters.start_requests += 1;
            let deadline = Instant::now() + wait;
            while Instant::now() < deadline {
                match self.socket.recv(&mut self.buffer) {
                    Ok(len) if len > 0 && len.is_multiple_of(RECORD_BYTES) => {
                        self.pending_len = Some(len);
                        return Ok(());
                    }
                    Ok(_) => self.counters.malformed_datagrams += 1,
                    Err(e)
                        if matches!(
                            e.kind(),
                            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                        ) =>
                    {
                        break;
                    }
                    // ICMP "port unreachable" while the sensor is not there yet: retry.
                    Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => break,
                    Err(e) => {
                        return Err(NetFtError::Socket {
                            what: "receive",
                            source: e,
                        });
                    }
                }
            }
        }
        Err(NetFtError::NoData {
            address: self.config.address,
            attempts: self.config.start_attempts,
            wait_ms: wait.as_millis() as u64,
        })
    }

    fn take_bias(&mut self) -> Result<(), NetFtError> {
        let wanted = self.config.bias_samples as usize;
        let mut sum = [0.0f64; 6];
        let mut n = 0usize;
        let deadline =
            Instant::now() + Duration::from_millis(self.config.start_wait_ms.max(1) * 10);
        while n < wanted && Instant::now() < deadline {
            let len = match self.pending_len.take() {
                Some(len) => len,
                None => match self.socket.recv(&mut self.buffer) {
                    Ok(len) => len,
                    Err(e)
                        if matches!(
                            e.kind(),
                            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                        ) =>
                    {
                        continue;
                    }
                    Err(e) => {
                        return Err(NetFtError::Socket {
                            what: "receive bias samples",
                            source: e,
                        });
                    }
                },
            };
            self.process(len, 0, None, &mut |s: &WrenchSample| {
                if n < wanted && s.status == 0 {
                    for (acc, v) in sum.iter_mut().zip(s.wrench_in_sensor.to_array()) {
                        *acc += v;
                    }
                    n += 1;
                }
            });
        }
        if n < wanted {
            return Err(NetFtError::NoData {
                address: self.config.address,
                attempts: self.config.start_attempts,
                wait_ms: self.config.start_wait_ms,
            });
        }
        self.bias = Some(Wrench::from_array(sum.map(|s| s / n as f64)));
        Ok(())
    }

    /// The counts per N and N·m in use.
    pub fn counts_per_unit(&self) -> CountsPerUnit {
        self.scale
    }

    /// Everything counted so far.
    pub fn counters(&self) -> NetFtCounters {
        self.counters
    }

    /// A reader of the counters, published after every poll, for readers on other threads (the
    /// server's `/metrics`).
    pub fn stats_reader(&self) -> StatsReader<NetFtCounters> {
        self.stats_reader.clone()
    }

    /// The software bias subtracted from every reading, if any.
    pub fn bias(&self) -> Option<Wrench> {
        self.bias
    }

    /// Sets (or clears) the software bias, in the sensor frame.
    pub fn set_bias(&mut self, bias: Option<Wrench>) {
        self.bias = bias.filter(Wrench::is_finite);
    }

    /// The configuration in force.
    pub fn config(&self) -> &NetFtConfig {
        &self.config
    }

    /// The local address the stream arrives on.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Sends the start request again (after a stall, or to take the stream back from another
    /// client); the box restarts `rdt_sequence` at 1, counted in `stream_restarts`.
    pub fn restart(&mut self) -> io::Result<()> {
        let command = if self.config.buffered {
            RdtCommand::StartBuffered
        } else {
            RdtCommand::StartRealTime
        };
        self.stopped = false;
        self.counters.start_requests += 1;
        self.socket.send(&encode_request(command, 0)).map(|_| ())
    }

    /// Sends the stop request; later polls still drain what is in flight.
    pub fn stop(&mut self) -> io::Result<()> {
        self.stopped = true;
        self.socket
            .send(&encode_request(RdtCommand::Stop, 0))
            .map(|_| ())
    }

    /// Sequence bookkeeping of one record; `false` when it must not be delivered.
    fn accept(&mut self, record: &RdtRecord) -> bool {
        self.counters.records += 1;
        if let Some(last) = self.counters.last_rdt_sequence {
            let diff = record.rdt_sequence.wrapping_sub(last) as i32;
            // A new stream (our restart, another client's request, a rebooted box) counts from
            // 1 again; a network reorders by a few records at most.
            if diff < -REORDER_WINDOW || (record.rdt_sequence == 1 && diff < 0) {
                self.counters.stream_restarts += 1;
                self.counters.last_rdt_sequence = None;
                return self.accept_fresh(record);
            }
            if diff == 0 {
                self.counters.duplicates += 1;
                return false;
            }
            if diff < 0 {
                self.counters.reordered += 1;
                return false;
            }
            self.counters.lost += (diff - 1) as u64;
        }
        self.accept_fresh(record)
    }

    /// Status bookkeeping of a record that will be delivered.
    fn accept_fresh(&mut self, record: &RdtRecord) -> bool {
        self.counters.last_rdt_sequence = Some(record.rdt_sequence);
        let status = StatusWord(record.status);
        if !status.is_healthy() {
            self.counters.nonzero_status += 1;
            self.counters
                .first_fault_status
                .get_or_insert(record.status);
        }
        if status.is_saturated() {
            self.counters.saturated += 1;
        }
        true
    }

    /// Decodes the datagram in the buffer and hands its fresh records to `sink`.
    fn process(
        &mut self,
        len: usize,
        now_ns: u64,
        bias: Option<Wrench>,
        sink: &mut dyn FnMut(&WrenchSample),
    ) -> usize {
        self.counters.datagrams += 1;
        let buffer = std::mem::take(&mut self.buffer);
        let Ok(records) = decode_datagram(&buffer[..len]) else {
            self.counters.malformed_datagrams += 1;
            self.buffer = buffer;
            return 0;
        };
        let count = len / RECORD_BYTES;
        let mut delivered = 0;
        for (i, record) in records.enumerate() {
            if !self.accept(&record) {
                continue;
            }
            let mut wrench = self.scale.wrench(&record.counts);
            if let Some(b) = bias {
                wrench = wrench - b;
            }
            let age_ns = (count - 1 - i) as u64 * self.period_ns;
            // Back-date the records of a buffered datagram by their period, but never before
            // the previous sample: timestamps do not decrease.
            let timestamp_ns = now_ns
                .saturating_sub(age_ns)
                .max(self.counters.last_sample_ns.unwrap_or(0));
            self.counters.last_sample_ns = Some(timestamp_ns);
            sink(&WrenchSample {
                sequence: record.rdt_sequence,
                timestamp_ns,
                wrench_in_sensor: wrench,
                status: record.status,
            });
            delivered += 1;
        }
        self.buffer = buffer;
        self.counters.delivered += delivered as u64;
        delivered
    }
}

impl WrenchSensor for NetFtSensor {
    fn poll(&mut self, sink: &mut dyn FnMut(&WrenchSample)) -> Result<usize, SensorError> {
        let handed = self.receive(sink);
        self.stats.publish(self.counters);
        handed
    }
}

impl NetFtSensor {
    fn receive(&mut self, sink: &mut dyn FnMut(&WrenchSample)) -> Result<usize, SensorError> {
        let mut handed = 0;
        let bias = self.bias;
        if let Some(len) = self.pending_len.take() {
            let now_ns = self.clock.now_ns();
            handed += self.process(len, now_ns, bias, sink);
        }
        let read_ns = self.clock.now_ns();
        let offset = StampedReceiver::offset_ns(read_ns);
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            match self.stamps.recv(&self.socket, &mut self.buffer, offset) {
                Ok((len, stamp)) => {
                    let arrived_ns = match stamp {
                        Some(ns) => ns.min(self.clock.now_ns()),
                        None => {
                            self.counters.unstamped_datagrams += 1;
                            self.clock.now_ns()
                        }
                    };
                    handed += self.process(len, arrived_ns, bias, sink);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.counters.socket_errors += 1;
                    return Err(SensorError::Closed {
                        reason: format!("Net F/T receive failed: {e}"),
                    });
                }
            }
        }
        Ok(handed)
    }
}

impl Drop for NetFtSensor {
    fn drop(&mut self) {
        if !self.stopped {
            let _ = self.stop();
        }
    }
}
