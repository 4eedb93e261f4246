//! Plain data of the RSI link: the driver's configuration, one decoded `<Rob>` frame, one `<Sen>`
//! reply, and the counters the session keeps.
//!
//! Values here are in KUKA units (mm, degrees) exactly as they are on the wire; the session
//! converts them to SI (radians, metres) with [`AxisMapping`] and `featherlift_core::frames`.

use featherlift_core::frames::KukaFrame;
use featherlift_core::kinematics::kuka_flange;
use nalgebra::Isometry3;
use serde::Deserialize;
use std::net::{IpAddr, SocketAddr};

/// How the robot integrates the corrections (`RSI_ON(#ABSOLUTE)` or `RSI_ON(#RELATIVE)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CorrectionMode {
    /// Every reply carries the total offset from the pose latched on the first packet (default;
    /// with HOLDON=1 a late reply holds the offset).
    #[default]
    Absolute,
    /// Every reply carries an increment; the driver sends zero increments when idle.
    Relative,
}

/// What the corrections act on: axes (`AK`, AXISCORR) or the Cartesian pose (`RKorr`, POSCORR).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CorrectionSpace {
    /// Axis corrections A1..A6 in degrees (default).
    #[default]
    Joint,
    /// Cartesian corrections X, Y, Z (mm) and A, B, C (degrees) in the base frame.
    Cartesian,
}

/// Which reported position becomes the zero of absolute corrections on the first packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZeroReference {
    /// The setpoint `ASPos`/`RSol` (ROS-I, FZI); falls back to the measured value if not sent.
    #[default]
    Setpoint,
    /// The measured `AIPos`/`RIst` (KUKA's SDK).
    Measured,
}

/// The element names of the `<Sen>` reply, as written in the controller's ETHERNET config.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RsiTags {
    /// The `Type` attribute of `<Sen>` (the config's `SENTYPE`), e.g. `ImFree`.
    pub sen_type: String,
    /// The element carrying axis corrections (`AK.A1..A6` in the config), e.g. `AK`.
    pub joint_correction: String,
    /// The element carrying Cartesian corrections (`RKorr.X..C` in the config), e.g. `RKorr`.
    pub cartesian_correction: String,
    /// The BOOL element wired to the context's STOP object, e.g. `Stop`; `None` if not configured.
    pub stop: Option<String>,
}

impl Default for RsiTags {
    fn default() -> Self {
        Self {
            sen_type: "ImFree".to_owned(),
            joint_correction: "AK".to_owned(),
            cartesian_correction: "RKorr".to_owned(),
            stop: Some("Stop".to_owned()),
        }
    }
}

/// The mapping between KUKA axis angles A1..A6 (degrees) and the model's joints (radians):
/// `kuka_deg[i] = sign[i] · model_rad[i].to_degrees() + zero_offset_deg[i]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisMapping {
    /// +1 or −1 per axis.
    pub sign: [f64; 6],
    /// KUKA angle at model zero, degrees.
    pub zero_offset_deg: [f64; 6],
}

impl Default for AxisMapping {
    fn default() -> Self {
        Self {
            sign: [1.0; 6],
            zero_offset_deg: [0.0; 6],
        }
    }
}

impl AxisMapping {
    /// Model joints (rad) of KUKA axes (deg).
    pub fn model_rad_from_kuka_deg(&self, kuka_deg: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| {
            ((kuka_deg[i] - self.zero_offset_deg[i]) * self.sign[i]).to_radians()
        })
    }

    /// KUKA axes (deg) of model joints (rad).
    pub fn kuka_deg_from_model_rad(&self, model_rad: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| self.sign[i] * model_rad[i].to_degrees() + self.zero_offset_deg[i])
    }

    /// The mapping a robot description gives (`kuka_sign`, `kuka_offset_rad` per joint).
    pub fn from_model(model: &featherlift_core::kinematics::RobotModel) -> Self {
        Self {
            sign: std::array::from_fn(|i| model.joints[i].kuka_sign),
            zero_offset_deg: std::array::from_fn(|i| model.joints[i].kuka_offset_rad.to_degrees()),
        }
    }

    /// True when every sign is ±1 and every offset finite.
    pub fn is_valid(&self) -> bool {
        self.sign.iter().all(|s| *s == 1.0 || *s == -1.0)
            && self.zero_offset_deg.iter().all(|o| o.is_finite())
    }
}

/// The RSI driver's configuration (`[robot]` with `driver = "kuka-rsi"` in the server's TOML).
///
/// ```toml
/// listen_address = "0.0.0.0:59152"   # the ETHERNET config's IP_NUMBER/PORT point here
/// cycle_ms = 4                       # 4 (#IPO_FAST) or 12 (#IPO)
/// correction_mode = "absolute"       # or "relative"
/// correction_space = "joint"         # or "cartesian"
/// robot_address = "192.168.10.2"     # datagrams from any other IP are dropped and counted
/// [tags]
/// sen_type = "ImFree"
/// joint_correction = "AK"
/// stop = "Stop"
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RsiConfig {
    /// Local address the UDP server binds (the controller sends `<Rob>` here).
    pub listen_address: SocketAddr,
    /// The robot's cycle, ms: 4 (`#IPO_FAST`) or 12 (`#IPO`).
    pub cycle_ms: u64,
    /// Absolute (default) or relative corrections.
    #[serde(default)]
    pub correction_mode: CorrectionMode,
    /// Joint (default) or Cartesian corrections.
    #[serde(default)]
    pub correction_space: CorrectionSpace,
    /// Which first-packet position is the zero of absolute corrections.
    #[serde(default)]
    pub zero_reference: ZeroReference,
    /// Reply element names.
    #[serde(default)]
    pub tags: RsiTags,
    /// The controller's IP. Datagrams from other addresses are dropped and counted. `None` locks
    /// onto the address of the first datagram.
    #[serde(default)]
    pub robot_address: Option<IpAddr>,
    /// KUKA A1..A6 ⇄ model joints.
    #[serde(default)]
    pub axis_mapping: AxisMapping,
    /// Decimals written in replies (KUKA's SDK and FZI write 6).
    #[serde(default = "default_reply_decimals")]
    pub reply_decimals: usize,
    /// Tolerance on the inter-arrival time before it is counted as off-cycle, µs (KUKA's ROS 2
    /// driver warns outside cycle ± 500 µs).
    #[serde(default = "default_inter_arrival_tolerance_us")]
    pub inter_arrival_tolerance_us: u64,
    /// The controller's `$TOOL` while RSI runs (mm, deg; default `$NULLFRAME`): `RIst`/`RSol`
    /// are this frame's pose.
    #[serde(default)]
    pub kuka_tool: KukaFrame,
    /// The controller's `$BASE` while RSI runs, in the robot root (mm, deg; default
    /// `$NULLFRAME`): `RIst`/`RSol` are given in this frame.
    #[serde(default)]
    pub kuka_base: KukaFrame,
}

fn default_reply_decimals() -> usize {
    6
}

fn default_inter_arrival_tolerance_us() -> u64 {
    500
}

impl RsiConfig {
    /// A joint-space, absolute-mode configuration listening on `listen_address`.
    pub fn new(listen_address: SocketAddr, cycle_ms: u64) -> Self {
        Self {
            listen_address,
            cycle_ms,
            correction_mode: CorrectionMode::default(),
            correction_space: CorrectionSpace::default(),
            zero_reference: ZeroReference::default(),
            tags: RsiTags::default(),
            robot_address: None,
            axis_mapping: AxisMapping::default(),
            reply_decimals: default_reply_decimals(),
            inter_arrival_tolerance_us: default_inter_arrival_tolerance_us(),
            kuka_tool: KukaFrame::default(),
            kuka_base: KukaFrame::default(),
        }
    }

    /// The frames `RIst`/`RSol` are reported in.
    pub fn wire_frames(&self) -> WireFrames {
        WireFrames {
            root_from_base: self.kuka_base.to_isometry(),
            kuka_flange_from_tool: self.kuka_tool.to_isometry(),
        }
    }

    /// The correction element name for the configured space.
    pub fn correction_tag(&self) -> &str {
        match self.correction_space {
            CorrectionSpace::Joint => &self.tags.joint_correction,
            CorrectionSpace::Cartesian => &self.tags.cartesian_correction,
        }
    }
}

/// How the controller reports a Cartesian pose: the `$TOOL` pose (from KUKA's X-out `$FLANGE`)
/// in `$BASE` (in the robot root).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireFrames {
    /// `$BASE` in the robot root.
    pub root_from_base: Isometry3<f64>,
    /// `$TOOL` in KUKA's `$FLANGE` (X out of the flange face).
    pub kuka_flange_from_tool: Isometry3<f64>,
}

impl WireFrames {
    /// What `RIst` reads for the model's flange pose (Z out) `root_from_flange_z_out`.
    pub fn reported(&self, root_from_flange_z_out: &Isometry3<f64>) -> Isometry3<f64> {
        self.root_from_base.inverse()
            * kuka_flange::base_from_kuka_flange(root_from_flange_z_out)
            * self.kuka_flange_from_tool
    }

    /// The model's flange pose (Z out, robot root) of a reported `RIst`/`RSol` pose.
    pub fn flange_z_out(&self, reported: &Isometry3<f64>) -> Isometry3<f64> {
        kuka_flange::base_from_flange_z_out(
            &(self.root_from_base * reported * self.kuka_flange_from_tool.inverse()),
        )
    }
}

/// One decoded `<Rob>` datagram, KUKA units. Fields the robot did not send are `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobFrame {
    /// The interpolation cycle stamp, echoed verbatim in the reply.
    pub ipoc: u64,
    /// `RIst`: measured `$TOOL` pose in `$BASE` (KUKA's X-out `$FLANGE` for `$NULLFRAME`), mm/deg.
    pub measured_pose: Option<KukaFrame>,
    /// `RSol`: setpoint (programmed) pose, in the same frames as `RIst`, mm/deg.
    pub setpoint_pose: Option<KukaFrame>,
    /// `AIPos`: measured axes A1..A6, degrees.
    pub measured_axes_deg: Option<[f64; 6]>,
    /// `ASPos`: setpoint axes A1..A6, degrees.
    pub setpoint_axes_deg: Option<[f64; 6]>,
    /// `Delay D`: the robot's late-reply counter.
    pub delay: Option<u64>,
}

/// One `<Sen>` reply, KUKA units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SenReply {
    /// The IPOC of the `<Rob>` being answered.
    pub ipoc: u64,
    /// A1..A6 in degrees (joint) or X, Y, Z mm and A, B, C degrees (Cartesian).
    pub correction: [f64; 6],
    /// The `Stop` element's value (written only if a stop tag is configured).
    pub stop: bool,
}

/// What the RSI session publishes for readers on other threads: its counters and the reply
/// latency in coarse buckets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RsiStats {
    /// Everything counted so far.
    pub counters: RsiCounters,
    /// Reply latency (receive → reply sent).
    pub reply_latency: crate::drivers::published::LatencyBuckets,
}

/// What the RSI session counted since it started. Plain numbers, cheap to copy and publish.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RsiCounters {
    /// Datagrams read from the socket, from any sender.
    pub datagrams_received: u64,
    /// Datagrams from an address other than the robot's, dropped.
    pub foreign_dropped: u64,
    /// Datagrams that did not decode as a usable `<Rob>`.
    pub malformed: u64,
    /// `<Rob>` with the same IPOC as the previous one (not delivered again).
    pub duplicate_ipoc: u64,
    /// `<Rob>` with an IPOC lower than the previous one (not delivered).
    pub stale_ipoc: u64,
    /// IPOC steps that differed from the first step seen (a lost or extra cycle).
    pub ipoc_step_irregular: u64,
    /// The first IPOC step seen (4 on a KR C4 at 4 ms, 1 in the public simulators).
    pub ipoc_step: Option<u64>,
    /// States handed to the cell.
    pub states_delivered: u64,
    /// Replies sent.
    pub replies_sent: u64,
    /// States that were followed by a new `<Rob>` before they were answered.
    pub unanswered_states: u64,
    /// Replies whose send failed.
    pub send_errors: u64,
    /// Inter-arrival times outside cycle ± tolerance.
    pub inter_arrival_off_cycle: u64,
    /// Longest inter-arrival time, ns.
    pub inter_arrival_max_ns: u64,
    /// Last reply latency (receive → send), ns.
    pub reply_latency_last_ns: u64,
    /// Longest reply latency, ns.
    pub reply_latency_max_ns: u64,
    /// The robot's last reported `Delay D`.
    pub robot_delay_last: Option<u64>,
    /// The largest `Delay D` reported.
    pub robot_delay_max: u64,
    /// Cycles in which the robot reported a non-zero `Delay D`.
    pub robot_delay_nonzero_cycles: u64,
    /// Stop replies sent.
    pub stops_sent: u64,
}
