//! The RSI session: the [`RobotLink`] the cell thread drives on real hardware.
//!
//! `wait_state` receives datagrams until one is a fresh `<Rob>` from the robot: datagrams from
//! other addresses are dropped (counted), a repeated or older IPOC is dropped (counted, never
//! delivered as fresh), a datagram that does not decode is counted and reported as
//! [`LinkError::Malformed`]. A fresh one is measured (inter-arrival against the cycle, IPOC step,
//! the robot's `Delay`), converted to SI and delivered. `send_command` answers it at once to its
//! source address and port with the same IPOC, and records the reply latency (wall clock).
//! States are stamped on the cell clock, and the wait for one ends when the cell clock passes
//! its timeout: the real clock on a cell, a virtual one in lockstep with emulated devices.
//!
//! After warm-up nothing here allocates: the receive and reply buffers and the latency histogram
//! are allocated in [`RsiDriver::bind`].

use super::codec::{SenLayout, decode_rob, encode_sen};
use super::correction::{Corrector, SharedKinematics};
use super::transport::{Received, RsiTransport};
use super::types::{CorrectionSpace, RobFrame, RsiConfig, RsiCounters, RsiStats, SenReply};
use crate::driver::{CellClock, LinkError, RobotCommand, RobotLink, RobotState};
use crate::drivers::histogram::LatencyHistogram;
use crate::drivers::published::{LatencyBuckets, StatsReader, StatsWriter, stats_channel};
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The longest a wait for a state lasts in wall time, whatever the cell clock says.
pub const WALL_GUARD: Duration = Duration::from_secs(1);

/// The shortest wall-clock slice of a wait (the cell clock is looked at after each).
const MIN_SLICE: Duration = Duration::from_millis(1);

/// Why the RSI driver could not start.
#[derive(Debug, thiserror::Error)]
pub enum RsiError {
    /// A configuration value is outside what the driver supports.
    #[error("invalid RSI config: {field} = {value}: {allowed}")]
    InvalidConfig {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The UDP socket could not be bound.
    #[error("cannot bind RSI UDP server on {address}: {source}")]
    Bind {
        /// The configured address.
        address: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The state being answered: where it came from and when.
#[derive(Debug, Clone, Copy)]
struct Pending {
    ipoc: u64,
    from: SocketAddr,
    /// When it arrived, on the wall clock: the reply latency is the host's, whatever clock the
    /// cell runs on.
    received_at: Instant,
}

/// The KUKA RSI driver: a UDP server answering every `<Rob>` with a `<Sen>`.
pub struct RsiDriver {
    config: RsiConfig,
    transport: RsiTransport,
    clock: Arc<dyn CellClock>,
    corrector: Corrector,
    counters: RsiCounters,
    latency: LatencyHistogram,
    latency_buckets: LatencyBuckets,
    stats: StatsWriter<RsiStats>,
    stats_reader: StatsReader<RsiStats>,
    robot_ip: Option<IpAddr>,
    pending: Option<Pending>,
    last_ipoc: Option<u64>,
    last_arrival_ns: Option<u64>,
    reply: Box<[u8]>,
}

impl std::fmt::Debug for RsiDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RsiDriver")
            .field("config", &self.config)
            .field("transport", &self.transport)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

fn is_xml_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
}

fn validate(config: &RsiConfig, has_kinematics: bool) -> Result<(), RsiError> {
    let invalid = |field, value: String, allowed| {
        Err(RsiError::InvalidConfig {
            field,
            value,
            allowed,
        })
    };
    if config.cycle_ms != 4 && config.cycle_ms != 12 {
        return invalid(
            "cycle_ms",
            config.cycle_ms.to_string(),
            "4 (#IPO_FAST) or 12 (#IPO)",
        );
    }
    let tags = &config.tags;
    for (field, name) in [
        ("tags.sen_type", Some(&tags.sen_type)),
        ("tags.joint_correction", Some(&tags.joint_correction)),
        (
            "tags.cartesian_correction",
            Some(&tags.cartesian_correction),
        ),
        ("tags.stop", tags.stop.as_ref()),
    ] {
        if let Some(name) = name.filter(|n| !is_xml_name(n)) {
            return invalid(
                field,
                name.clone(),
                "an XML name: a letter or _, then letters, digits, _ - .",
            );
        }
    }
    if !config.axis_mapping.is_valid() {
        return invalid(
            "axis_mapping",
            format!("{:?}", config.axis_mapping),
            "signs ±1, finite offsets",
        );
    }
    if config.reply_decimals > 12 {
        return invalid(
            "reply_decimals",
            config.reply_decimals.to_string(),
            "0..=12",
        );
    }
    if config.correction_space == CorrectionSpace::Cartesian && !has_kinematics {
        return invalid(
            "correction_space",
            "cartesian".to_owned(),
            "joint, or cartesian with a kinematic model",
        );
    }
    Ok(())
}

impl RsiDriver {
    /// Validates `config` and binds its `listen_address`. `kinematics` is required for Cartesian
    /// corrections (the flange pose of each joint target) and unused in joint mode.
    pub fn bind(
        config: RsiConfig,
        clock: Arc<dyn CellClock>,
        kinematics: Option<SharedKinematics>,
    ) -> Result<Self, RsiError> {
        validate(&config, kinematics.is_some())?;
        let transport =
            RsiTransport::bind(config.listen_address).map_err(|source| RsiError::Bind {
                address: config.listen_address,
                source,
            })?;
        let corrector = Corrector::new(
            config.correction_mode,
            config.correction_space,
            config.zero_reference,
            config.axis_mapping,
            kinematics,
            config.wire_frames(),
        );
        let (stats, stats_reader) = stats_channel(&RsiStats::default());
        Ok(Self {
            robot_ip: config.robot_address,
            config,
            transport,
            clock,
            corrector,
            counters: RsiCounters::default(),
            latency: LatencyHistogram::new(),
            latency_buckets: LatencyBuckets::default(),
            stats,
            stats_reader,
            pending: None,
            last_ipoc: None,
            last_arrival_ns: None,
            reply: vec![0u8; 2048].into_boxed_slice(),
        })
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.transport.local_addr()
    }

    /// The configuration in force.
    pub fn config(&self) -> &RsiConfig {
        &self.config
    }

    /// Everything counted so far.
    pub fn counters(&self) -> RsiCounters {
        self.counters
    }

    /// The reply-latency distribution (receive → reply sent), ns.
    pub fn reply_latency(&self) -> &LatencyHistogram {
        &self.latency
    }

    /// A reader of the counters and coarse reply latency, published after every reply and every
    /// failed wait, for readers on other threads (the server's `/metrics`).
    pub fn stats_reader(&self) -> StatsReader<RsiStats> {
        self.stats_reader.clone()
    }

    fn publish(&mut self) {
        self.stats.publish(RsiStats {
            counters: self.counters,
            reply_latency: self.latency_buckets,
        });
    }

    /// The robot's IP (configured, or locked onto from the first datagram).
    pub fn robot_ip(&self) -> Option<IpAddr> {
        self.robot_ip
    }

    fn accept_sender(&mut self, from: SocketAddr) -> bool {
        match self.robot_ip {
            Some(ip) => ip == from.ip(),
            None => {
                self.robot_ip = Some(from.ip());
                true
            }
        }
    }

    /// Classifies the IPOC: `false` for a duplicate or stale one (counted).
    fn fresh_ipoc(&mut self, ipoc: u64) -> bool {
        let Some(last) = self.last_ipoc else {
            return true;
        };
        if ipoc == last {
            self.counters.duplicate_ipoc += 1;
            return false;
        }
        if ipoc < last {
            self.counters.stale_ipoc += 1;
            return false;
        }
        let step = ipoc - last;
        match self.counters.ipoc_step {
            None => self.counters.ipoc_step = Some(step),
            Some(s) if s != step => self.counters.ipoc_step_irregular += 1,
            Some(_) => {}
        }
        true
    }

    fn measure_arrival(&mut self, now_ns: u64, frame: &RobFrame) {
        if let Some(previous) = self.last_arrival_ns {
            let dt = now_ns.saturating_sub(previous);
            let cycle_ns = self.config.cycle_ms * 1_000_000;
            let tolerance_ns = self.config.inter_arrival_tolerance_us * 1_000;
            if dt.abs_diff(cycle_ns) > tolerance_ns {
                self.counters.inter_arrival_off_cycle += 1;
            }
            self.counters.inter_arrival_max_ns = self.counters.inter_arrival_max_ns.max(dt);
        }
        self.last_arrival_ns = Some(now_ns);
        if let Some(d) = frame.delay {
            self.counters.robot_delay_last = Some(d);
            self.counters.robot_delay_max = self.counters.robot_delay_max.max(d);
            if d > 0 {
                self.counters.robot_delay_nonzero_cycles += 1;
            }
        }
    }

    /// Handles one datagram; `Ok(None)` means "dropped, keep waiting".
    fn handle(&mut self, len: usize, from: SocketAddr) -> Result<Option<RobotState>, LinkError> {
        let now_ns = self.clock.now_ns();
        self.counters.datagrams_received += 1;
        if !self.accept_sender(from) {
            self.counters.foreign_dropped += 1;
            return Ok(None);
        }
        let frame = match decode_rob(self.transport.datagram(len)) {
            Ok(frame) => frame,
            Err(e) => {
                self.counters.malformed += 1;
                return Err(LinkError::Malformed {
                    reason: e.to_string(),
                });
            }
        };
        let Some(measured_deg) = frame.measured_axes_deg else {
            self.counters.malformed += 1;
            return Err(LinkError::Malformed {
                reason: "<Rob> has no <AIPos> (add DEF_AIPos to the ETHERNET config's SEND)"
                    .to_owned(),
            });
        };
        if !self.fresh_ipoc(frame.ipoc) {
            return Ok(None);
        }
        if let Err(e) = self.corrector.latch(&frame) {
            self.counters.malformed += 1;
            return Err(LinkError::Malformed {
                reason: e.to_string(),
            });
        }
        self.last_ipoc = Some(frame.ipoc);
        self.measure_arrival(now_ns, &frame);
        if self.pending.is_some() {
            self.counters.unanswered_states += 1;
        }
        self.pending = Some(Pending {
            ipoc: frame.ipoc,
            from,
            received_at: Instant::now(),
        });
        self.counters.states_delivered += 1;
        let mapping = &self.config.axis_mapping;
        Ok(Some(RobotState {
            sequence: frame.ipoc,
            timestamp_ns: now_ns,
            joints_rad: mapping.model_rad_from_kuka_deg(&measured_deg),
            setpoint_joints_rad: frame
                .setpoint_axes_deg
                .map(|a| mapping.model_rad_from_kuka_deg(&a)),
            base_from_flange: frame
                .measured_pose
                .map(|p| self.config.wire_frames().flange_z_out(&p.to_isometry())),
            late_reply_count: frame.delay,
        }))
    }
}

impl RobotLink for RsiDriver {
    fn wait_state(&mut self, timeout: Duration) -> Result<RobotState, LinkError> {
        let state = self.receive_state(timeout);
        if state.is_err() {
            self.publish();
        }
        state
    }

    fn send_command(&mut self, command: &RobotCommand) -> Result<(), LinkError> {
        let sent = self.answer(command);
        self.publish();
        sent
    }

    fn cycle(&self) -> Duration {
        Duration::from_millis(self.config.cycle_ms)
    }

    fn clock_now_ns(&self) -> Option<u64> {
        Some(self.clock.now_ns())
    }
}

impl RsiDriver {
    /// Waits for the next fresh state until the cell clock has passed `timeout` (a virtual
    /// clock moves in whole robot cycles: a wait of exactly the stop gap must still end past
    /// it), or at most [`WALL_GUARD`] of wall time when the clock is a virtual one that the
    /// robot's side moves (a robot that stopped sending then shows as a gap, not as a wait
    /// without end).
    fn receive_state(&mut self, timeout: Duration) -> Result<RobotState, LinkError> {
        let timeout_ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        let (start_ns, wall_start) = (self.clock.now_ns(), Instant::now());
        let wall_guard = timeout.max(WALL_GUARD);
        loop {
            let waited_ns = self.clock.now_ns().saturating_sub(start_ns);
            let wall_waited = wall_start.elapsed();
            if waited_ns > timeout_ns {
                return Err(LinkError::Timeout {
                    waited_ms: waited_ns / 1_000_000,
                });
            }
            if wall_waited >= wall_guard {
                let wall_ns = u64::try_from(wall_waited.as_nanos()).unwrap_or(u64::MAX);
                return Err(LinkError::Timeout {
                    waited_ms: wall_ns / 1_000_000,
                });
            }
            let remaining = Duration::from_nanos(timeout_ns - waited_ns).max(MIN_SLICE);
            let received = self
                .transport
                .receive(remaining.min(wall_guard - wall_waited))
                .map_err(|e| LinkError::Closed {
                    reason: format!("RSI socket receive failed: {e}"),
                })?;
            if let Received::Datagram { len, from } = received
                && let Some(state) = self.handle(len, from)?
            {
                return Ok(state);
            }
        }
    }

    fn answer(&mut self, command: &RobotCommand) -> Result<(), LinkError> {
        let pending = self.pending.take().ok_or(LinkError::NothingToAnswer)?;
        let mut invalid = None;
        let (correction, stop) = match command {
            RobotCommand::Hold => (self.corrector.hold(), false),
            RobotCommand::Stop => (self.corrector.hold(), true),
            RobotCommand::JointTarget(target) => match self.corrector.toward(target) {
                Ok(c) => (c, false),
                Err(e) => {
                    invalid = Some(e);
                    (self.corrector.hold(), false)
                }
            },
        };
        let reply = SenReply {
            ipoc: pending.ipoc,
            correction,
            stop,
        };
        let layout = SenLayout {
            tags: &self.config.tags,
            space: self.config.correction_space,
            decimals: self.config.reply_decimals,
        };
        let len =
            encode_sen(&reply, &layout, &mut self.reply).map_err(|e| LinkError::Malformed {
                reason: format!("cannot encode reply: {e}"),
            })?;
        if let Err(e) = self.transport.send(&self.reply[..len], pending.from) {
            self.counters.send_errors += 1;
            return Err(LinkError::Closed {
                reason: format!("RSI reply to {} failed: {e}", pending.from),
            });
        }
        self.corrector.sent(correction);
        let latency_ns =
            u64::try_from(pending.received_at.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.latency.record(latency_ns);
        self.latency_buckets.record(latency_ns);
        self.counters.replies_sent += 1;
        self.counters.reply_latency_last_ns = latency_ns;
        self.counters.reply_latency_max_ns = self.counters.reply_latency_max_ns.max(latency_ns);
        if stop {
            self.counters.stops_sent += 1;
        }
        match invalid {
            Some(e) => Err(LinkError::Malformed {
                reason: format!("command refused, held instead: {e}"),
            }),
            None => Ok(()),
        }
    }
}
