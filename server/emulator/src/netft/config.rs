//! Configuration of the emulated Net F/T box, what it measures, and its fault knobs.

use crate::faults::PacketFaults;
use featherlift_core::Wrench;
use serde::Deserialize;
use std::net::SocketAddr;

/// What the emulated transducer feels, in the sensor frame (N, N·m), at time `t_s` since start.
pub trait WrenchSource: Send {
    /// The load now.
    fn wrench_in_sensor(&mut self, t_s: f64) -> Wrench;

    /// In lockstep ([`crate::lockstep`]): the oldest reading the source produced and the box has
    /// not sent yet; `None` when every one was sent. A source without its own clock produces
    /// none (the box then sends nothing in lockstep beyond a stream's first record).
    fn next_reading(&mut self) -> Option<Wrench> {
        None
    }
}

/// A constant load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantWrench(pub Wrench);

impl WrenchSource for ConstantWrench {
    fn wrench_in_sensor(&mut self, _t_s: f64) -> Wrench {
        self.0
    }
}

impl<F: FnMut(f64) -> Wrench + Send> WrenchSource for F {
    fn wrench_in_sensor(&mut self, t_s: f64) -> Wrench {
        self(t_s)
    }
}

/// Faults of the emulated sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorFaults {
    /// Loss (the rdt_sequence still advances), duplicates and reordering of records.
    #[serde(flatten)]
    pub packets: PacketFaults,
    /// After this many records of a stream, the sensor stops sending…
    pub stall_after_records: Option<u64>,
    /// …for this long, ms (then resumes with the next rdt_sequence).
    pub stall_ms: u64,
    /// Report saturation (status bits 31 and 17) on every record.
    pub saturate: bool,
}

/// The emulated box.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetFtEmulatorConfig {
    /// RDT UDP address (49152 on the real box; port 0 picks one).
    #[serde(default = "default_bind")]
    pub rdt_bind: SocketAddr,
    /// READCALINFO TCP address (49151 on the real box); `None` = off.
    #[serde(default = "default_some_bind")]
    pub tcp_bind: Option<SocketAddr>,
    /// HTTP address serving `/netftapi2.xml` (80 on the real box); `None` = off.
    #[serde(default = "default_some_bind")]
    pub http_bind: Option<SocketAddr>,
    /// RDT output rate, Hz (1..=7000).
    #[serde(default = "default_rate")]
    pub rate_hz: u32,
    /// Records per datagram in buffered mode (command 0x0003).
    #[serde(default = "default_buffer")]
    pub buffered_records: u32,
    /// Counts per force unit (READCALINFO `countsPerForce`, netftapi2 `cfgcpf`).
    #[serde(default = "default_cpf")]
    pub counts_per_force: u32,
    /// Counts per torque unit.
    #[serde(default = "default_cpt")]
    pub counts_per_torque: u32,
    /// Force unit code (2 = N).
    #[serde(default = "default_force_unit")]
    pub force_unit: u8,
    /// Torque unit code (3 = N·m).
    #[serde(default = "default_torque_unit")]
    pub torque_unit: u8,
    /// Calibrated force range per axis, N (saturation beyond; Omega191 SI-7200-1400: 7200).
    #[serde(default = "default_force_range")]
    pub force_range_n: f64,
    /// Calibrated torque range per axis, N·m (Omega191 SI-7200-1400: 1400).
    #[serde(default = "default_torque_range")]
    pub torque_range_nm: f64,
    /// Gaussian-free measurement noise amplitude (uniform ±), N and N·m.
    #[serde(default)]
    pub noise: [f64; 2],
    /// Fault knobs.
    #[serde(default)]
    pub faults: SensorFaults,
}

fn default_bind() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}
fn default_some_bind() -> Option<SocketAddr> {
    Some(default_bind())
}
fn default_rate() -> u32 {
    7000
}
fn default_buffer() -> u32 {
    10
}
fn default_cpf() -> u32 {
    16
}
fn default_cpt() -> u32 {
    1_000
}
fn default_force_unit() -> u8 {
    2
}
fn default_torque_unit() -> u8 {
    3
}
fn default_force_range() -> f64 {
    7_200.0
}
fn default_torque_range() -> f64 {
    1_400.0
}

impl Default for NetFtEmulatorConfig {
    /// Loopback on free ports, 7000 Hz, N and N·m with 16 counts/N and 1000 counts/N·m.
    fn default() -> Self {
        Self {
            rdt_bind: default_bind(),
            tcp_bind: default_some_bind(),
            http_bind: default_some_bind(),
            rate_hz: default_rate(),
            buffered_records: default_buffer(),
            counts_per_force: default_cpf(),
            counts_per_torque: default_cpt(),
            force_unit: default_force_unit(),
            torque_unit: default_torque_unit(),
            force_range_n: default_force_range(),
            torque_range_nm: default_torque_range(),
            noise: [0.0; 2],
            faults: SensorFaults::default(),
        }
    }
}
