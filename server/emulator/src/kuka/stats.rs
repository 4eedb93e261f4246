//! What the emulated controller saw, for tests and benches: counts of what it sent and injected,
//! replies on time and late, the reply latency it measured, and why the session ended.

use featherlift_cell::drivers::LatencyHistogram;

/// Why the emulated RSI session ended.
#[derive(Debug, Clone, PartialEq)]
pub enum BreakOff {
    /// `Timeout` late replies: "Object ETHERNET1 returns error RSITimeout" (KSS29002).
    RsiTimeout {
        /// The late count that reached the limit.
        late_replies: u64,
    },
    /// AXISCORRMON: the requested total correction of an axis exceeded its maximum.
    AxisCorrMon {
        /// Axis 1..6.
        axis: usize,
        /// The requested total correction, degrees.
        requested_deg: f64,
    },
    /// POSCORRMON: the requested Cartesian correction exceeded its maximum.
    PosCorrMon {
        /// Translation, mm.
        translation_mm: f64,
        /// Largest rotation angle, degrees.
        rotation_deg: f64,
    },
    /// The PC sent `Stop` = 1 (STOP object, ExitMoveCorr).
    Stopped,
    /// `max_cycles` reached.
    Finished,
    /// The handle shut the emulator down.
    Shutdown,
    /// A socket error.
    Socket {
        /// The OS error.
        reason: String,
    },
}

/// An overrun of the controller's cycle counted in [`KukaStats::overruns`], ns.
pub const OVERRUN_NS: u64 = 1_000_000;

/// Counters of the emulated controller.
#[derive(Debug, Clone, Default)]
pub struct KukaStats {
    /// Cycles run.
    pub cycles: u64,
    /// `<Rob>` datagrams put on the wire (a duplicate counts once, a held-back one when released).
    pub sent: u64,
    /// Cycles whose `<Rob>` was dropped (loss knob).
    pub lost: u64,
    /// Cycles whose `<Rob>` was sent twice.
    pub duplicated: u64,
    /// Cycles whose `<Rob>` was held back and sent after the next one.
    pub reordered: u64,
    /// Cycles whose `<Rob>` carried an old IPOC.
    pub stale_sent: u64,
    /// Replies with the current IPOC before the next cycle.
    pub replies_on_time: u64,
    /// Cycles without an on-time reply.
    pub late: u64,
    /// Longest run of consecutive late cycles.
    pub max_late_consecutive: u64,
    /// Replies with another IPOC, or a second reply.
    pub stale_replies: u64,
    /// Of those, second replies to the current cycle (a datagram answered twice).
    pub repeated_replies: u64,
    /// Of those, replies echoing an IPOC that was only ever sent as a stale one.
    pub replies_to_stale_ipoc: u64,
    /// Replies that did not decode.
    pub malformed_replies: u64,
    /// Cycles in which AXISCORR/POSCORR clamped the correction.
    pub clamped_cycles: u64,
    /// The last correction received.
    pub last_correction: [f64; 6],
    /// The correction applied this cycle (after clamping; the integrated total in relative mode).
    pub applied_correction: [f64; 6],
    /// The measured axes this cycle, degrees.
    pub measured_axes_deg: [f64; 6],
    /// Send → on-time reply, ns.
    pub latency: LatencyHistogram,
    /// Cycles whose `<Rob>` the controller's own thread sent, or which it ended, at least
    /// [`OVERRUN_NS`] later than scheduled (the delay knob moves both): the host did not run it
    /// in time.
    /// Nothing the PC sends or omits delays the cycle, so this is evidence of a host stall that
    /// is independent of the software under test.
    pub overruns: u64,
    /// The longest such overrun, ns, since start or since [`crate::kuka::KukaEmulator::
    /// take_longest_overrun`].
    pub longest_overrun_ns: u64,
    /// Set when the session has ended.
    pub outcome: Option<BreakOff>,
}
