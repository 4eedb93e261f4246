//! The server's configuration: TOML file → environment overrides → validated types.
//!
//! ```text
//!   config/default.toml ──parse──▶ toml::Table ──env::apply (FEATHERLIFT_<SECTION>_<KEY>,
//!   FEATHERLIFT_<SECTION>__<TABLE>__<KEY>)──▶
//!   Section readers (typed getters, ranges, unknown keys refused) ──▶ Config
//! ```
//! A bad value stops start-up with a [`ConfigError`] that names the key, the value and what is
//! allowed. Relative paths are relative to the working directory (the repository root when
//! started by `scripts/run.sh` or `cargo run`).

pub mod env;
pub mod obstacles;
pub mod opcua;
mod reader;
mod sections;

use featherlift_cell::drivers::netft::NetFtConfig;
use featherlift_cell::drivers::rsi::RsiConfig;
use featherlift_core::Thresholds;
use reader::Section;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// Every section of the file (environment overrides outside these are ignored).
pub const SECTIONS: &[&str] = &[
    "http",
    "robot",
    "sensor",
    "sim",
    "cell",
    "thresholds",
    "store",
    "auth",
    "lease",
    "telemetry",
    "stations",
    "safety",
    "opcua",
];

/// Why the configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read the configuration file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("the configuration file {path} is not valid TOML: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A value is not allowed.
    #[error("config key {key} = {value} is not allowed: expected {allowed}")]
    Invalid {
        /// `section.key`.
        key: String,
        /// The value found, as TOML.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A key nobody reads (a typo?).
    #[error("config key {key} is unknown")]
    UnknownKey {
        /// `section.key`.
        key: String,
    },
    /// An environment override names a nested table its section does not have.
    #[error("{variable} names the config table [{table}], which is unknown; known are {known}")]
    UnknownTable {
        /// The environment variable.
        variable: String,
        /// `section.table`.
        table: String,
        /// The tables known there.
        known: String,
    },
    /// A section that does not exist.
    #[error("config section [{section}] is unknown; known are {}", SECTIONS.join(", "))]
    UnknownSection {
        /// Its name.
        section: String,
    },
    /// A driver's own configuration was refused.
    #[error("config [{section}] for driver {driver}: {message}")]
    Driver {
        /// `robot` or `sensor`.
        section: &'static str,
        /// The driver.
        driver: String,
        /// The driver's message.
        message: String,
    },
    /// Two settings that cannot go together.
    #[error("config: {0}")]
    Combination(String),
}

impl ConfigError {
    pub(crate) fn invalid(key: &str, value: &Value, allowed: &str) -> Self {
        ConfigError::Invalid {
            key: key.to_owned(),
            value: value.to_string(),
            allowed: allowed.to_owned(),
        }
    }
}

/// `[http]`.
#[derive(Debug, Clone, PartialEq)]
pub struct HttpConfig {
    /// Where the server listens (`127.0.0.1:0` picks a free port).
    pub listen: SocketAddr,
    /// The HMI's static files (index.html and pkg/).
    pub static_dir: PathBuf,
    /// Origins besides the server's own that may send state-changing requests and open the
    /// telemetry WebSocket (`scheme://host[:port]`).
    pub allowed_origins: Vec<String>,
    /// Host names the server answers to (empty: the listen address, localhost, 127.0.0.1, ::1).
    pub allowed_hosts: Vec<String>,
    /// Largest accepted request body, bytes.
    pub max_body_bytes: usize,
    /// HTTPS: the certificate chain and private key (`tls_cert_path`, `tls_key_path`); plain
    /// HTTP when neither is set.
    pub tls: Option<TlsFiles>,
    /// Reverse proxies (addresses or CIDR networks) whose `X-Forwarded-For` names the client;
    /// from any other peer the header is ignored.
    pub trusted_proxies: Vec<ipnet::IpNet>,
}

impl HttpConfig {
    /// True when `peer` is one of `trusted_proxies`.
    pub fn trusts_proxy(&self, peer: std::net::IpAddr) -> bool {
        self.trusted_proxies.iter().any(|net| net.contains(&peer))
    }
}

/// The PEM files HTTPS is served with.
#[derive(Debug, Clone, PartialEq)]
pub struct TlsFiles {
    /// The certificate chain, leaf first (PEM `CERTIFICATE` blocks).
    pub cert_path: PathBuf,
    /// The private key (PEM PKCS#8, PKCS#1 or SEC1).
    pub key_path: PathBuf,
}

/// Which robot link drives the cell.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotDriver {
    /// The simulated cell's arm.
    Sim,
    /// A KUKA controller over RSI.
    KukaRsi(Box<RsiConfig>),
}

/// Which force/torque sensor drives the cell.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorDriver {
    /// The simulated cell's sensor.
    Sim,
    /// An ATI Net F/T over RDT.
    NetFt(Box<NetFtConfig>),
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// The robot description (geometry, limits), e.g. `config/robots/kr300_r2500_ultra.toml`.
    pub model: PathBuf,
    /// The link.
    pub driver: RobotDriver,
}

/// `[sim]`: the simulated cell (used when a driver is `"sim"`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimSection {
    /// Seed of the simulation's noise.
    pub seed: u64,
    /// Fixture mounted at start (a load file), if any.
    pub fixture: Option<PathBuf>,
    /// Payload mounted at start (a load file), if any.
    pub payload: Option<PathBuf>,
    /// The structure's face this far below the payload at the start pose, mm.
    pub standoff_mm: f64,
    /// Pace the simulation against the wall clock (false: as fast as possible, tests only).
    pub realtime: bool,
    /// Run the simulated cell behind the protocol emulators on loopback (KUKA RSI at 4 ms, ATI
    /// Net F/T at 7 kHz) and drive it with the real drivers: the same bytes as the real cell.
    pub over_the_wire: bool,
    /// Over the wire: the emulated devices step in lockstep with the cell on one virtual clock,
    /// paced in real time, so the host's scheduling cannot make a reply late or a sample stale
    /// (false: on the wall clock, as real devices).
    pub lockstep: bool,
    /// The arm's joints at start, degrees (model convention; checked against the robot
    /// model's limits when the cell starts).
    pub start_joints_deg: [f64; 6],
    /// The structure's mounting face in the base frame (origin on the face, +z its outward
    /// normal); None: facing the payload `standoff_mm` below it at the start pose.
    pub structure_face: Option<PoseMmDeg>,
}

/// A pose in the robot base frame as configured: mm and KUKA ABC degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseMmDeg {
    /// Position, mm.
    pub position_mm: [f64; 3],
    /// Orientation, KUKA A, B, C (Z-Y'-X''), degrees.
    pub abc_deg: [f64; 3],
}

/// `[cell]`: mounting, tool frame and supervision limits of the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSection {
    /// A name for logs and records.
    pub name: String,
    /// Sensor frame in the flange frame: translation mm, ABC deg (real cell; the simulation
    /// has its own mounting).
    pub flange_from_sensor_mm: [f64; 3],
    /// See `flange_from_sensor_mm`.
    pub flange_from_sensor_abc_deg: [f64; 3],
    /// Tool frame in the sensor frame (paper eq. 7): translation mm.
    pub sensor_from_tool_mm: [f64; 3],
    /// Tool frame in the sensor frame: ABC deg.
    pub sensor_from_tool_abc_deg: [f64; 3],
    /// Gravity's direction in the robot base frame (normalised; floor mount `[0, 0, -1]`).
    pub gravity_direction_in_base: [f64; 3],
    /// Workspace box the TCP stays inside, lowest corner, mm (base frame).
    pub workspace_min_mm: [f64; 3],
    /// Workspace box, highest corner, mm.
    pub workspace_max_mm: [f64; 3],
    /// Joint limits narrowed by this on each side, deg.
    pub joint_margin_deg: f64,
    /// Above this Jacobian condition number the speed is scaled down.
    pub singularity_slow_condition: f64,
    /// At or above this only motion that lowers it is allowed.
    pub singularity_hold_condition: f64,
    /// SCHED_FIFO priority of the cell thread (0: normal scheduling).
    pub realtime_priority: u8,
    /// Lock the process memory.
    pub lock_memory: bool,
    /// Recording ring capacity, cycles.
    pub recording_capacity: usize,
    /// Automatic motion (calibration poses) runs at this fraction of the speed limits.
    pub automatic_speed_scale: f64,
    /// The robot's position servo as a first-order lag, ms: how a cycle the robot held after a
    /// late reply jolts the load (the cell takes that jolt out of the external wrench).
    pub servo_lag_ms: f64,
    /// Watch the reading against the declared loads' gravity while calibrating (a collision
    /// during a calibration stage latches within 3 cycles).
    pub calibration_collision_monitor: bool,
    /// The guiding holds over plants whose lag from a commanded acceleration to the sensor
    /// seeing it (servo lag, transport delay, sensor latency) is at least this, ms.
    pub guiding_lag_min_ms: f64,
    /// ... and at most this, ms. A narrower range (measured at commissioning) lets a heavy
    /// load accelerate faster.
    pub guiding_lag_max_ms: f64,
    /// Relative error of the carried load's inertia the guiding holds over, %.
    pub guiding_inertia_error_percent: f64,
    /// What the inertial feed-forward may miss while guiding, % of Fmax and Mmax.
    pub guiding_residual_percent: f64,
    /// How much later after they were taken the sensor's samples arrive than the robot's state,
    /// ms: the samples received in a state's cycle count as taken this much earlier.
    pub sensor_latency_ms: f64,
    /// A gap between robot states longer than this is a protective stop, ms (20: the product's
    /// rule; raised only by tests of long scenarios on a shared machine).
    pub robot_stop_gap_ms: f64,
    /// A force/torque sample older than this is a protective stop, ms (as above).
    pub sensor_stop_age_ms: f64,
    /// The obstacle file (None: no obstacles besides the simulated structure); read and checked
    /// when the cell starts ([`obstacles::load`]).
    pub obstacles_file: Option<PathBuf>,
    /// Every carried box and arm link keeps this clearance from every obstacle, mm.
    pub clearance_margin_mm: f64,
    /// The carried boxes' margin to a mounting face in the approach mode, mm (negative: that
    /// much contact compliance allowed).
    pub approach_margin_mm: f64,
    /// The approach mode holds while the insertion axis is within this of the face's normal, deg.
    pub approach_tilt_max_deg: f64,
    /// While guided, the part moves no faster than its gap to a mounting face beyond
    /// `approach_contact_gap_mm` divided by this, s (0: no slow-down).
    pub approach_slow_time_s: f64,
    /// Below this gap contact can begin (the locating pins' length plus a margin), mm.
    pub approach_contact_gap_mm: f64,
    /// The cap never falls below this: the speed at which the part goes onto the pins and meets
    /// the face, mm/s.
    pub approach_contact_speed_mm_per_s: f64,
    /// Within the contact gap the torque limit on the external wrench is this instead of Mmax
    /// (when larger), N·m: a pin's lead-in met before the other's acts on the pins' lever.
    pub approach_contact_torque_max_nm: f64,
    /// Radii of the arm's link capsules (shoulder-elbow, elbow-wrist, wrist-flange), mm.
    pub link_radii_mm: [f64; 3],
    /// Where the fixture and payload calibration stages end (mounting or removing the next load
    /// is safe there), A1..A6 deg in the model convention; checked at start against the joint
    /// limits with margin, the singularity threshold and the obstacles. None: a stage ends at its
    /// last measured pose.
    pub park_joints_deg: Option<[f64; 6]>,
}

/// `[store]`.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreConfig {
    /// The SQLite database file.
    pub path: PathBuf,
    /// Capacity of the writer's queue; a full queue is an integrity failure, never a drop.
    pub queue_capacity: usize,
    /// The audit trail's key file (`audit_key_path`); `None`: `<path>.audit-key` beside the
    /// database.
    pub audit_key: Option<PathBuf>,
    /// Record the cell's session (`recording`): every cycle's inputs and decisions into an MCAP
    /// file per run.
    pub recording: bool,
    /// Where the recordings go (`recordings_dir`); `None`: `<path>.recordings/` beside the
    /// database.
    pub recordings_dir: Option<PathBuf>,
}

impl StoreConfig {
    /// The audit trail's key file in use.
    pub fn audit_key_path(&self) -> PathBuf {
        self.audit_key
            .clone()
            .unwrap_or_else(|| crate::store::audit_key::default_path(&self.path))
    }

    /// The recordings' folder in use.
    pub fn recordings_dir(&self) -> PathBuf {
        self.recordings_dir
            .clone()
            .unwrap_or_else(|| crate::store::beside(&self.path, ".recordings"))
    }
}

/// `[auth]`.
#[derive(Debug, Clone, PartialEq)]
pub struct AuthConfig {
    /// A session ends after this long without a request, s.
    pub session_idle_timeout_s: u64,
    /// A session ends this long after login at the latest, s.
    pub session_lifetime_s: u64,
    /// Failed logins per user name (and per client address) before the lockout.
    pub login_max_failures: u32,
    /// Lockout after too many failures, s.
    pub login_lockout_s: u64,
    /// Seed demonstration operator and supervisor accounts (simulated cell only); when off,
    /// stored demo accounts cannot sign in.
    pub demo_accounts: bool,
    /// Password hashes run at once (each takes about 19 MiB); more logins at once get 429.
    pub login_concurrent_hashes: usize,
}

/// `[lease]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaseConfig {
    /// Without any heartbeat for this long the lease is lost, ms.
    pub timeout_ms: u64,
}

/// `[stations]`: where motion may be commanded from.
#[derive(Debug, Clone, PartialEq)]
pub struct StationsConfig {
    /// The cell-side stations: only a session from one of them may take the control lease and
    /// press the enabling; any other may watch and send STOP. Default: loopback (the cell
    /// computer's own screen).
    pub allowed: Vec<Station>,
}

/// One cell-side station: an address or network, and optionally the SHA-256 fingerprint of
/// the client certificate its browser must present over HTTPS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Station {
    /// The address or network.
    pub network: ipnet::IpNet,
    /// The SHA-256 of the client certificate (DER) the station presents, if one is required.
    pub certificate_sha256: Option<[u8; 32]>,
}

/// A certificate fingerprint as a person reads it in a message: `sha256:` and its first 4
/// bytes in hex.
pub fn short_fingerprint(sha256: &[u8; 32]) -> String {
    format!("sha256:{}…", hex::encode(&sha256[..4]))
}

impl std::fmt::Display for Station {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.network)?;
        if let Some(c) = &self.certificate_sha256 {
            write!(f, " with certificate {}", short_fingerprint(c))?;
        }
        Ok(())
    }
}

impl StationsConfig {
    /// True when a client at `address` presenting the certificate with fingerprint
    /// `certificate_sha256` (over HTTPS) is one of the stations (an IPv4-mapped IPv6 address
    /// counts as its IPv4 address).
    pub fn allows(&self, address: std::net::IpAddr, certificate_sha256: Option<&[u8; 32]>) -> bool {
        let address = address.to_canonical();
        self.allowed.iter().any(|station| {
            station.network.contains(&address)
                && station
                    .certificate_sha256
                    .as_ref()
                    .is_none_or(|pinned| Some(pinned) == certificate_sha256)
        })
    }

    /// True when a station is bound to a client certificate (HTTPS then asks for one).
    pub fn wants_client_certificates(&self) -> bool {
        self.allowed.iter().any(|s| s.certificate_sha256.is_some())
    }
}

/// `[safety]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// The hard bounds of the settings (`config/safety-bounds.toml`), read at start.
    pub bounds: PathBuf,
}

/// `[telemetry]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryConfig {
    /// Most WebSocket clients at once.
    pub max_clients: usize,
    /// Rate at which the server samples the cell snapshot for all clients, Hz.
    pub sample_rate_hz: f64,
}

/// The whole, validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// `[http]`.
    pub http: HttpConfig,
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[sensor]`.
    pub sensor: SensorDriver,
    /// `[sim]`.
    pub sim: SimSection,
    /// `[cell]`.
    pub cell: CellSection,
    /// `[thresholds]`: the initial force-following settings (the store's latest win).
    pub thresholds: Thresholds,
    /// `[store]`.
    pub store: StoreConfig,
    /// `[auth]`.
    pub auth: AuthConfig,
    /// `[lease]`.
    pub lease: LeaseConfig,
    /// `[telemetry]`.
    pub telemetry: TelemetryConfig,
    /// `[stations]`.
    pub stations: StationsConfig,
    /// `[safety]`.
    pub safety: SafetyConfig,
    /// The document this configuration was read from, environment overrides applied (a
    /// recording keeps it, so that a replay builds the same cell).
    pub document: Table,
    /// `[opcua]`.
    pub opcua: opcua::OpcuaConfig,
}

impl Config {
    /// Reads `path`, applies the process environment's overrides, validates.
    pub fn load(path: &Path) -> Result<(Config, Vec<String>), ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_with_env(&text, path, std::env::vars())
    }

    /// Parses `text` (named `path` in messages), applies `vars` as overrides, validates.
    pub fn from_toml_with_env(
        text: &str,
        path: &Path,
        vars: impl IntoIterator<Item = (String, String)>,
    ) -> Result<(Config, Vec<String>), ConfigError> {
        let mut doc: Table = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let overridden = env::apply(&mut doc, vars)?;
        let document = doc.clone();
        let mut config = Self::from_table(doc)?;
        config.document = document;
        Ok((config, overridden))
    }

    /// True when either driver is real hardware.
    pub fn has_real_drivers(&self) -> bool {
        !matches!(self.robot.driver, RobotDriver::Sim) || !matches!(self.sensor, SensorDriver::Sim)
    }

    /// True when the whole cell is simulated.
    pub fn is_simulated(&self) -> bool {
        !self.has_real_drivers()
    }

    fn from_table(mut doc: Table) -> Result<Config, ConfigError> {
        if let Some(section) = doc.keys().find(|k| !SECTIONS.contains(&k.as_str())) {
            return Err(ConfigError::UnknownSection {
                section: section.clone(),
            });
        }
        let config = Config {
            http: sections::http(Section::take(&mut doc, "http")?)?,
            robot: sections::robot(Section::take(&mut doc, "robot")?)?,
            sensor: sections::sensor(Section::take(&mut doc, "sensor")?)?,
            sim: sections::sim(Section::take(&mut doc, "sim")?)?,
            cell: sections::cell(Section::take(&mut doc, "cell")?)?,
            thresholds: sections::thresholds(doc.remove("thresholds"))?,
            store: sections::store(Section::take(&mut doc, "store")?)?,
            auth: sections::auth(Section::take(&mut doc, "auth")?)?,
            lease: sections::lease(Section::take(&mut doc, "lease")?)?,
            telemetry: sections::telemetry(Section::take(&mut doc, "telemetry")?)?,
            stations: sections::stations(Section::take(&mut doc, "stations")?)?,
            safety: sections::safety(Section::take(&mut doc, "safety")?)?,
            document: Table::new(),
            opcua: opcua::opcua(Section::take(&mut doc, "opcua")?)?,
        };
        if config.auth.demo_accounts && config.has_real_drivers() {
            return Err(ConfigError::Combination(
                "auth.demo_accounts = true is refused with real drivers (robot.driver or sensor.driver \
                 is not \"sim\"): real cells have personal accounts only"
                    .into(),
            ));
        }
        if config.stations.wants_client_certificates() && config.http.tls.is_none() {
            return Err(ConfigError::Combination(
                "stations.allowed binds a station to a client certificate, which only HTTPS can \
                 ask for: set http.tls_cert_path and http.tls_key_path"
                    .into(),
            ));
        }
        if config.has_real_drivers()
            && config.http.tls.is_none()
            && !config.http.listen.ip().is_loopback()
        {
            return Err(ConfigError::Combination(format!(
                "http.listen = \"{}\" serves a real cell beyond this computer over plain HTTP: set \
                 http.tls_cert_path and http.tls_key_path (HTTPS), or listen on a loopback address",
                config.http.listen
            )));
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests;
