//! Configuration of the emulated KUKA controller: what its ETHERNET object and correction
//! objects (AXISCORR/AXISCORRMON, POSCORR/POSCORRMON) would hold, plus the fault knobs.

use crate::faults::PacketFaults;
use featherlift_cell::drivers::rsi::{CorrectionMode, CorrectionSpace, RsiTags};
use serde::Deserialize;
use std::net::SocketAddr;

/// How late replies add up to the ETHERNET object's `Timeout`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LateCounting {
    /// Consecutive late replies; an on-time reply resets the count (default, KUKA's reading).
    #[default]
    Consecutive,
    /// Every late reply since RSI_ON counts.
    Cumulative,
}

/// Network faults of the `<Rob>` stream.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RsiFaults {
    /// Loss, duplicates and reordering of `<Rob>` datagrams.
    #[serde(flatten)]
    pub packets: PacketFaults,
    /// Percent of cycles whose datagram carries the previous cycle's IPOC minus one step.
    pub stale_ipoc_percent: f64,
    /// Fixed delay of every `<Rob>` after the cycle start, µs.
    pub delay_us: u64,
    /// Uniform jitter added to the delay, ± µs.
    pub jitter_us: u64,
}

/// The emulated controller.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KukaEmulatorConfig {
    /// Where `<Rob>` goes (the ETHERNET config's IP_NUMBER/PORT: the driver's listen address).
    pub target: SocketAddr,
    /// Local address; port 0 = ephemeral, as the real controller.
    #[serde(default = "default_bind")]
    pub bind: SocketAddr,
    /// 4 (`#IPO_FAST`) or 12 (`#IPO`) ms.
    #[serde(default = "default_cycle_ms")]
    pub cycle_ms: u64,
    /// First IPOC.
    #[serde(default = "default_ipoc_start")]
    pub ipoc_start: u64,
    /// IPOC increment per cycle (the cycle in ms on a KR C4; 1 in the public simulators).
    #[serde(default)]
    pub ipoc_step: Option<u64>,
    /// The ETHERNET object's `Timeout`, in late replies.
    #[serde(default = "default_timeout")]
    pub timeout_cycles: u32,
    /// Consecutive (default) or cumulative late counting.
    #[serde(default)]
    pub late_counting: LateCounting,
    /// `#ABSOLUTE` or `#RELATIVE`.
    #[serde(default)]
    pub correction_mode: CorrectionMode,
    /// AXISCORR (joint) or POSCORR (Cartesian).
    #[serde(default)]
    pub correction_space: CorrectionSpace,
    /// RECEIVE tag names.
    #[serde(default)]
    pub tags: RsiTags,
    /// AXISCORR `LowerLimA1..A6`, degrees (≤ 0), clamp silently.
    #[serde(default = "default_lower")]
    pub axis_lower_deg: [f64; 6],
    /// AXISCORR `UpperLimA1..A6`, degrees (≥ 0), clamp silently.
    #[serde(default = "default_upper")]
    pub axis_upper_deg: [f64; 6],
    /// AXISCORRMON `MaxA1..A6`, degrees: a requested total beyond it breaks RSI off.
    #[serde(default = "default_monitor")]
    pub axis_monitor_deg: [f64; 6],
    /// POSCORR translation limit per axis, ± mm (clamp).
    #[serde(default = "default_pos_limit")]
    pub pos_limit_mm: f64,
    /// POSCORR rotation limit per angle, ± degrees (clamp).
    #[serde(default = "default_rot_limit")]
    pub rot_limit_deg: f64,
    /// POSCORRMON `MaxTrans`, mm, and `MaxRotAngle`, degrees (break-off).
    #[serde(default = "default_pos_monitor")]
    pub pos_monitor: [f64; 2],
    /// The ETHERNET `Precision`: decimals sent.
    #[serde(default = "default_precision")]
    pub precision: usize,
    /// Write `TYPE=` and pretty whitespace like the public simulators.
    #[serde(default)]
    pub simulator_style: bool,
    /// Send the RSI ≤ 2.3 empty first `<Rob>` frame.
    #[serde(default)]
    pub empty_first_frame: bool,
    /// Stop after this many cycles (`None` = until stopped).
    #[serde(default)]
    pub max_cycles: Option<u64>,
    /// Fault knobs.
    #[serde(default)]
    pub faults: RsiFaults,
}

fn default_bind() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}
fn default_cycle_ms() -> u64 {
    4
}
fn default_ipoc_start() -> u64 {
    4_208_637_172
}
fn default_timeout() -> u32 {
    100
}
fn default_lower() -> [f64; 6] {
    [-30.0; 6]
}
fn default_upper() -> [f64; 6] {
    [30.0; 6]
}
fn default_monitor() -> [f64; 6] {
    [35.0; 6]
}
fn default_pos_limit() -> f64 {
    500.0
}
fn default_rot_limit() -> f64 {
    45.0
}
fn default_pos_monitor() -> [f64; 2] {
    [600.0, 60.0]
}
fn default_precision() -> usize {
    4
}

impl KukaEmulatorConfig {
    /// As [`KukaEmulatorConfig::new`], with the AXISCORR window (±120°, AXISCORRMON 125°) wide
    /// enough for the calibration poses' tilts: the product's corrections are absolute from the
    /// RSI start position. The simulated cell over the wire and its tests use it.
    pub fn wide_axis_window(target: SocketAddr) -> Self {
        Self {
            axis_lower_deg: [-120.0; 6],
            axis_upper_deg: [120.0; 6],
            axis_monitor_deg: [125.0; 6],
            ..Self::new(target)
        }
    }

    /// Defaults sending to `target`: 4 ms, IPOC step 4, Timeout 100, absolute joint corrections,
    /// AXISCORR ±30°, AXISCORRMON 35°.
    pub fn new(target: SocketAddr) -> Self {
        Self {
            target,
            bind: default_bind(),
            cycle_ms: default_cycle_ms(),
            ipoc_start: default_ipoc_start(),
            ipoc_step: None,
            timeout_cycles: default_timeout(),
            late_counting: LateCounting::default(),
            correction_mode: CorrectionMode::default(),
            correction_space: CorrectionSpace::default(),
            tags: RsiTags::default(),
            axis_lower_deg: default_lower(),
            axis_upper_deg: default_upper(),
            axis_monitor_deg: default_monitor(),
            pos_limit_mm: default_pos_limit(),
            rot_limit_deg: default_rot_limit(),
            pos_monitor: default_pos_monitor(),
            precision: default_precision(),
            simulator_style: false,
            empty_first_frame: false,
            max_cycles: None,
            faults: RsiFaults::default(),
        }
    }

    /// The IPOC step in force.
    pub fn step(&self) -> u64 {
        self.ipoc_step.unwrap_or(self.cycle_ms)
    }
}
