//! Plain data of the Net F/T link: configuration, one RDT record, the calibration scale, the
//! status word and the counters the session keeps.

use crate::driver::WrenchSample;
use featherlift_core::Wrench;
use serde::Deserialize;
use std::net::SocketAddr;

/// Where the counts-per-unit come from. Never a hard-coded constant: an Omega191 (±18 kN) cannot
/// use the 1e6 counts/N that some drivers assume.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "source", rename_all = "lowercase", deny_unknown_fields)]
pub enum CountsSource {
    /// TCP READCALINFO on the sensor's port 49151 (the default).
    Readcalinfo {
        /// TCP port, 49151 on the real box.
        #[serde(default = "default_tcp_port")]
        port: u16,
    },
    /// HTTP `GET /netftapi2.xml` (`cfgcpf`, `cfgcpt`, `scfgfu`, `scfgtu`).
    Http {
        /// HTTP port, 80 on the real box.
        #[serde(default = "default_http_port")]
        port: u16,
    },
    /// Given here, from the sensor's calibration sheet, in counts per N and per N·m.
    Config {
        /// Counts per newton.
        counts_per_newton: f64,
        /// Counts per newton-metre.
        counts_per_newton_metre: f64,
    },
}

fn default_tcp_port() -> u16 {
    49151
}

fn default_http_port() -> u16 {
    80
}

impl Default for CountsSource {
    fn default() -> Self {
        Self::Readcalinfo {
            port: default_tcp_port(),
        }
    }
}

/// When the software bias (tare) is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BiasMode {
    /// No software bias: readings are the sensor's (default; the cell calibrates offsets itself).
    #[default]
    None,
    /// Average the first `bias_samples` records after streaming starts and subtract them.
    OnStart,
}

/// The Net F/T driver's configuration (`[sensor]` with `driver = "netft"` in the server's TOML).
///
/// ```toml
/// address = "192.168.1.1:49152"   # the sensor's RDT endpoint
/// rate_hz = 7000                  # expected RDT output rate (comrdtrate)
/// [counts]
/// source = "readcalinfo"          # or "http", or "config" with counts_per_newton/_newton_metre
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetFtConfig {
    /// The sensor's RDT address (UDP, 49152 on the real box).
    pub address: SocketAddr,
    /// Local address to receive the stream on; port 0 picks one.
    #[serde(default = "default_local_address")]
    pub local_address: SocketAddr,
    /// Counts-per-unit source.
    #[serde(default)]
    pub counts: CountsSource,
    /// Expected RDT rate, Hz (1..=7000 on Net F/T); used to size buffers and report the rate.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: u32,
    /// Request buffered (multi-record) streaming, command 0x0003, instead of 0x0002.
    #[serde(default)]
    pub buffered: bool,
    /// Software bias.
    #[serde(default)]
    pub bias: BiasMode,
    /// Records averaged for the bias.
    #[serde(default = "default_bias_samples")]
    pub bias_samples: u32,
    /// Start-request attempts before giving up (the request is unacknowledged UDP).
    #[serde(default = "default_start_attempts")]
    pub start_attempts: u32,
    /// Wait for the first record after each attempt, ms.
    #[serde(default = "default_start_wait_ms")]
    pub start_wait_ms: u64,
    /// How much of the stream the socket's kernel receive buffer must hold while the cell
    /// thread is not draining it, ms (0 keeps the OS default, which holds only ~36 ms at
    /// 7 kHz on Linux). The size granted is capped by `net.core.rmem_max` unless the process
    /// has CAP_NET_ADMIN; it is reported in [`NetFtCounters::receive_buffer_bytes`].
    #[serde(default = "default_receive_buffer_ms")]
    pub receive_buffer_ms: u32,
}

fn default_local_address() -> SocketAddr {
    SocketAddr::from(([0, 0, 0, 0], 0))
}
fn default_rate_hz() -> u32 {
    7000
}
fn default_bias_samples() -> u32 {
    100
}
fn default_start_attempts() -> u32 {
    10
}
fn default_start_wait_ms() -> u64 {
    100
}
fn default_receive_buffer_ms() -> u32 {
    250
}

impl NetFtConfig {
    /// Defaults for a sensor at `address`, counts from READCALINFO on TCP 49151 of the same host.
    pub fn new(address: SocketAddr) -> Self {
        Self {
            address,
            local_address: default_local_address(),
            counts: CountsSource::default(),
            rate_hz: default_rate_hz(),
            buffered: false,
            bias: BiasMode::default(),
            bias_samples: default_bias_samples(),
            start_attempts: default_start_attempts(),
            start_wait_ms: default_start_wait_ms(),
            receive_buffer_ms: default_receive_buffer_ms(),
        }
    }
}

/// One 36-byte RDT record, raw counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RdtRecord {
    /// Position in this stream: 1 for the first record after a request; wraps.
    pub rdt_sequence: u32,
    /// The sensor's internal sample number since power-up; wraps.
    pub ft_sequence: u32,
    /// The system status code (0 = healthy).
    pub status: u32,
    /// Fx, Fy, Fz, Tx, Ty, Tz in counts.
    pub counts: [i32; 6],
}

/// Counts per N and per N·m, as read from the sensor or the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountsPerUnit {
    /// Counts per newton.
    pub counts_per_newton: f64,
    /// Counts per newton-metre.
    pub counts_per_newton_metre: f64,
}

impl CountsPerUnit {
    /// True when both scales are finite and positive.
    pub fn is_valid(&self) -> bool {
        self.counts_per_newton.is_finite()
            && self.counts_per_newton > 0.0
            && self.counts_per_newton_metre.is_finite()
            && self.counts_per_newton_metre > 0.0
    }

    /// The wrench of a record's counts, N and N·m.
    pub fn wrench(&self, counts: &[i32; 6]) -> Wrench {
        let f = self.counts_per_newton;
        let t = self.counts_per_newton_metre;
        Wrench::from_array([
            f64::from(counts[0]) / f,
            f64::from(counts[1]) / f,
            f64::from(counts[2]) / f,
            f64::from(counts[3]) / t,
            f64::from(counts[4]) / t,
            f64::from(counts[5]) / t,
        ])
    }
}

/// The Net F/T system status code, decoded (bit map as transcribed by netft-cpp; verify against
/// the ATI manual's "System Status Code" table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusWord(pub u32);

impl StatusWord {
    /// Bit 31: error summary.
    pub const ERROR_SUMMARY: u32 = WrenchSample::STATUS_ERROR_SUMMARY;
    /// Bit 17: transducer saturation or A/D error.
    pub const SATURATION: u32 = WrenchSample::STATUS_SATURATION;
    /// Bit 16: monitor condition (threshold) latched.
    pub const MONITOR_LATCHED: u32 = 1 << 16;
    /// The only non-zero code treated as a warning: summary + monitor latched.
    pub const MONITOR_WARNING: u32 = Self::ERROR_SUMMARY | Self::MONITOR_LATCHED;

    /// Names of the bits, indexed by bit number (empty where unassigned).
    const NAMES: [&'static str; 32] = [
        "",
        "HTTP failure",
        "temperature",
        "reference/power monitor",
        "serial data unavailable",
        "analog supply low",
        "analog supply high",
        "artificial ground",
        "gauge excitation low",
        "gauge excitation high",
        "analog watchdog",
        "flash SPI",
        "EEPROM I2C",
        "stack check",
        "watchdog",
        "",
        "monitor condition latched",
        "transducer saturation or A/D error",
        "DeviceNet",
        "EtherNet/IP",
        "RDT communication",
        "CAN",
        "network failure",
        "config incompatible with calibration",
        "settings validation",
        "halted on config error",
        "program memory",
        "serial link",
        "analog board",
        "digital board",
        "CPU/RAM",
        "error summary",
    ];

    /// 0: healthy.
    pub fn is_healthy(self) -> bool {
        self.0 == 0
    }
    /// Saturated or A/D error: the reading is not the load.
    pub fn is_saturated(self) -> bool {
        self.0 & Self::SATURATION != 0
    }
    /// A monitor condition latched (threshold), nothing else.
    pub fn is_warning_only(self) -> bool {
        self.0 == Self::MONITOR_WARNING
    }
    /// The names of the bits that are set, high bit first.
    pub fn set_bits(self) -> impl Iterator<Item = &'static str> {
        (0..32u32)
            .rev()
            .filter(move |b| self.0 & (1 << b) != 0)
            .map(|b| match Self::NAMES[b as usize] {
                "" => "reserved",
                name => name,
            })
    }
}

/// What the Net F/T session counted since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NetFtCounters {
    /// Datagrams received from the sensor.
    pub datagrams: u64,
    /// Datagrams whose length is not a non-zero multiple of 36 (dropped).
    pub malformed_datagrams: u64,
    /// Records decoded.
    pub records: u64,
    /// Records handed to the cell.
    pub delivered: u64,
    /// Records missing from the sequence (sum of gaps).
    pub lost: u64,
    /// Records with the same rdt_sequence as the last one (dropped).
    pub duplicates: u64,
    /// Records older than the last one (dropped).
    pub reordered: u64,
    /// Records with a non-zero status.
    pub nonzero_status: u64,
    /// Records flagged saturated.
    pub saturated: u64,
    /// The first non-zero status seen (latched), if any.
    pub first_fault_status: Option<u32>,
    /// The last rdt_sequence accepted.
    pub last_rdt_sequence: Option<u32>,
    /// When the last record was accepted, cell clock ns.
    pub last_sample_ns: Option<u64>,
    /// Start requests sent.
    pub start_requests: u64,
    /// Times the sequence started again from 1 (a new stream, not a reordering).
    pub stream_restarts: u64,
    /// Receive errors other than "nothing yet".
    pub socket_errors: u64,
    /// Datagrams without a kernel receive timestamp (SO_TIMESTAMPNS refused or missing):
    /// their records are stamped with the time of the read instead.
    pub unstamped_datagrams: u64,
    /// The socket's receive buffer as the kernel granted it (SO_RCVBUF read back; Linux
    /// reports twice the request, the half it keeps for bookkeeping included). None if it
    /// could not be read.
    pub receive_buffer_bytes: Option<u64>,
}
