//! One reader per `[section]`: typed values with their defaults and ranges, then the checks
//! that involve several keys of the section.

use super::reader::Section;
use super::*;
use featherlift_cell::sim::config::DEFAULT_INITIAL_JOINTS_RAD;

pub(super) fn http(mut s: Section) -> Result<HttpConfig, ConfigError> {
    let listen = s.socket_addr("listen", Some("127.0.0.1:8080"))?;
    let config = HttpConfig {
        listen: listen.unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 8080))),
        static_dir: s.path("static_dir", "static")?,
        allowed_origins: s.strings("allowed_origins")?,
        allowed_hosts: s.strings("allowed_hosts")?,
        max_body_bytes: s.int("max_body_bytes", 64 * 1024, 1024, 16 * 1024 * 1024)? as usize,
        tls: tls_files(&mut s)?,
        trusted_proxies: networks(&mut s, "http", "trusted_proxies")?,
    };
    s.finish()?;
    Ok(config)
}

/// `tls_cert_path` and `tls_key_path`: both (HTTPS) or neither (HTTP).
fn tls_files(s: &mut Section) -> Result<Option<TlsFiles>, ConfigError> {
    let cert = s.string("tls_cert_path", "")?;
    let key = s.string("tls_key_path", "")?;
    let missing = |name: &str, other: &str| ConfigError::Invalid {
        key: format!("http.{name}"),
        value: "(missing)".into(),
        allowed: format!("a PEM file beside http.{other}: set both for HTTPS, or neither"),
    };
    match (cert.is_empty(), key.is_empty()) {
        (true, true) => Ok(None),
        (false, true) => Err(missing("tls_key_path", "tls_cert_path")),
        (true, false) => Err(missing("tls_cert_path", "tls_key_path")),
        (false, false) => Ok(Some(TlsFiles {
            cert_path: cert.into(),
            key_path: key.into(),
        })),
    }
}

pub(super) fn robot(mut s: Section) -> Result<RobotConfig, ConfigError> {
    let driver = s.choice("driver", "sim", &["sim", "kuka-rsi"])?;
    let model = s.path("model", "config/robots/kr300_r2500_ultra.toml")?;
    let driver = if driver == "sim" {
        s.finish()?;
        RobotDriver::Sim
    } else {
        let listen = s
            .socket_addr("listen", None)?
            .ok_or_else(|| ConfigError::Invalid {
                key: "robot.listen".into(),
                value: "(missing)".into(),
                allowed:
                    "the IP:port the KUKA controller sends <Rob> to, e.g. \"192.168.10.1:59152\""
                        .into(),
            })?;
        let robot_address = s.string("robot_address", "")?;
        if robot_address.is_empty() {
            return Err(ConfigError::Invalid {
                key: "robot.robot_address".into(),
                value: "(missing)".into(),
                allowed: "the KUKA controller's IP, e.g. \"192.168.10.2\" (datagrams from any other \
                          address are dropped and counted; the driver never locks onto a first sender)"
                    .into(),
            });
        }
        let cycle_ms = s.int("cycle_ms", 4, 4, 12)?;
        if cycle_ms != 4 && cycle_ms != 12 {
            return Err(ConfigError::invalid(
                "robot.cycle_ms",
                &Value::Integer(cycle_ms),
                "4 (#IPO_FAST) or 12 (#IPO)",
            ));
        }
        let mut rest = s.rest();
        rest.insert("listen_address".into(), Value::String(listen.to_string()));
        rest.insert("cycle_ms".into(), Value::Integer(cycle_ms));
        rest.insert("robot_address".into(), Value::String(robot_address));
        let rsi: RsiConfig = rest
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Driver {
                section: "robot",
                driver: "kuka-rsi".into(),
                message: e.message().to_owned(),
            })?;
        RobotDriver::KukaRsi(Box::new(rsi))
    };
    Ok(RobotConfig { model, driver })
}

pub(super) fn sensor(mut s: Section) -> Result<SensorDriver, ConfigError> {
    let driver = s.choice("driver", "sim", &["sim", "netft"])?;
    if driver == "sim" {
        s.finish()?;
        return Ok(SensorDriver::Sim);
    }
    let rest = s.rest();
    if !rest.contains_key("address") {
        return Err(ConfigError::Invalid {
            key: "sensor.address".into(),
            value: "(missing)".into(),
            allowed: "the sensor's RDT IP:port, e.g. \"192.168.1.1:49152\"".into(),
        });
    }
    let netft: NetFtConfig = rest
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Driver {
            section: "sensor",
            driver: "netft".into(),
            message: e.message().to_owned(),
        })?;
    Ok(SensorDriver::NetFt(Box::new(netft)))
}

pub(super) fn optional_path(s: &mut Section, key: &str) -> Result<Option<PathBuf>, ConfigError> {
    let text = s.string(key, "")?;
    Ok((!text.is_empty()).then(|| PathBuf::from(text)))
}

/// `sim.structure_face_mm` with `sim.structure_face_abc_deg`: both or neither.
fn structure_face(s: &mut Section) -> Result<Option<PoseMmDeg>, ConfigError> {
    let position_mm = s.optional_numbers("structure_face_mm", -5000.0, 5000.0)?;
    let abc_deg = s.optional_numbers("structure_face_abc_deg", -360.0, 360.0)?;
    match (position_mm, abc_deg) {
        (None, None) => Ok(None),
        (Some(position_mm), Some(abc_deg)) => Ok(Some(PoseMmDeg {
            position_mm,
            abc_deg,
        })),
        (Some(p), None) | (None, Some(p)) => Err(ConfigError::invalid(
            "sim.structure_face_mm / sim.structure_face_abc_deg",
            &toml::Value::Array(p.iter().map(|v| toml::Value::Float(*v)).collect()),
            "both keys set (the face pose in the base frame) or neither (the face below the payload, sim.standoff_mm)",
        )),
    }
}

pub(super) fn sim(mut s: Section) -> Result<SimSection, ConfigError> {
    let config = SimSection {
        seed: s.int("seed", 1, 0, i64::MAX)? as u64,
        fixture: optional_path(&mut s, "fixture")?,
        payload: optional_path(&mut s, "payload")?,
        standoff_mm: s.float("standoff_mm", 150.0, 0.0, 2000.0)?,
        realtime: s.boolean("realtime", true)?,
        over_the_wire: s.boolean("over_the_wire", false)?,
        lockstep: s.boolean("lockstep", false)?,
        start_joints_deg: s
            .optional_numbers("start_joints_deg", -360.0, 360.0)?
            .unwrap_or(DEFAULT_INITIAL_JOINTS_RAD.map(f64::to_degrees)),
        structure_face: structure_face(&mut s)?,
    };
    s.finish()?;
    Ok(config)
}

pub(super) fn cell(mut s: Section) -> Result<CellSection, ConfigError> {
    let config = CellSection {
        name: s.string("name", "cell-1")?,
        flange_from_sensor_mm: s.vec3(
            "flange_from_sensor_mm",
            [0.0, 0.0, 55.9],
            -1000.0,
            1000.0,
        )?,
        flange_from_sensor_abc_deg: s.vec3(
            "flange_from_sensor_abc_deg",
            [0.0; 3],
            -360.0,
            360.0,
        )?,
        sensor_from_tool_mm: s.vec3("sensor_from_tool_mm", [0.0; 3], -3000.0, 3000.0)?,
        sensor_from_tool_abc_deg: s.vec3("sensor_from_tool_abc_deg", [0.0; 3], -360.0, 360.0)?,
        gravity_direction_in_base: s.vec3(
            "gravity_direction_in_base",
            [0.0, 0.0, -1.0],
            -1.0,
            1.0,
        )?,
        workspace_min_mm: s.vec3(
            "workspace_min_mm",
            [-3000.0, -3000.0, -500.0],
            -10_000.0,
            10_000.0,
        )?,
        workspace_max_mm: s.vec3(
            "workspace_max_mm",
            [3000.0, 3000.0, 3500.0],
            -10_000.0,
            10_000.0,
        )?,
        joint_margin_deg: s.float("joint_margin_deg", 2.0, 0.0, 20.0)?,
        singularity_slow_condition: s.float("singularity_slow_condition", 17.0, 1.0, 1e6)?,
        singularity_hold_condition: s.float("singularity_hold_condition", 30.0, 1.0, 1e6)?,
        realtime_priority: s.int("realtime_priority", 0, 0, 99)? as u8,
        lock_memory: s.boolean("lock_memory", false)?,
        recording_capacity: s.int("recording_capacity", 16_384, 256, 1 << 22)? as usize,
        automatic_speed_scale: s.float("automatic_speed_scale", 0.25, 0.01, 1.0)?,
        servo_lag_ms: s.float("servo_lag_ms", 12.0, 1.0, 200.0)?,
        calibration_collision_monitor: s.boolean("calibration_collision_monitor", true)?,
        guiding_lag_min_ms: s.float("guiding_lag_min_ms", 4.0, 0.0, 120.0)?,
        guiding_lag_max_ms: s.float("guiding_lag_max_ms", 60.0, 1.0, 120.0)?,
        guiding_inertia_error_percent: s.float("guiding_inertia_error_percent", 10.0, 0.0, 50.0)?,
        guiding_residual_percent: s.float("guiding_residual_percent", 15.0, 1.0, 50.0)?,
        sensor_latency_ms: s.float("sensor_latency_ms", 0.0, 0.0, 20.0)?,
        robot_stop_gap_ms: s.float("robot_stop_gap_ms", 20.0, 8.0, 250.0)?,
        sensor_stop_age_ms: s.float("sensor_stop_age_ms", 20.0, 2.0, 250.0)?,
        obstacles_file: optional_path(&mut s, "obstacles")?,
        clearance_margin_mm: s.float("clearance_margin_mm", 50.0, 0.0, 500.0)?,
        approach_margin_mm: s.float("approach_margin_mm", -10.0, -50.0, 500.0)?,
        approach_tilt_max_deg: s.float("approach_tilt_max_deg", 5.0, 0.0, 30.0)?,
        approach_slow_time_s: s.float("approach_slow_time_s", 2.0, 0.0, 10.0)?,
        approach_contact_gap_mm: s.float("approach_contact_gap_mm", 25.0, 0.0, 500.0)?,
        approach_contact_speed_mm_per_s: s.float(
            "approach_contact_speed_mm_per_s",
            0.5,
            0.1,
            20.0,
        )?,
        approach_contact_torque_max_nm: s.float(
            "approach_contact_torque_max_nm",
            20.0,
            0.0,
            100.0,
        )?,
        link_radii_mm: s.vec3("link_radii_mm", [200.0, 180.0, 120.0], 0.0, 1000.0)?,
        park_joints_deg: s.optional_numbers("park_joints_deg", -360.0, 360.0)?,
    };
    s.finish()?;
    if config.approach_margin_mm > config.clearance_margin_mm {
        return Err(ConfigError::Combination(format!(
            "cell.approach_margin_mm ({}) must not exceed cell.clearance_margin_mm ({})",
            config.approach_margin_mm, config.clearance_margin_mm
        )));
    }
    let g = config.gravity_direction_in_base;
    if (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() < 0.5 {
        return Err(ConfigError::Invalid {
            key: "cell.gravity_direction_in_base".into(),
            value: format!("{g:?}"),
            allowed: "a direction of length about 1 (it is normalised), e.g. [0, 0, -1]".into(),
        });
    }
    for i in 0..3 {
        if config.workspace_min_mm[i] >= config.workspace_max_mm[i] {
            return Err(ConfigError::Combination(format!(
                "cell.workspace_min_mm {:?} must be below cell.workspace_max_mm {:?} on every axis",
                config.workspace_min_mm, config.workspace_max_mm
            )));
        }
    }
    if config.guiding_lag_min_ms >= config.guiding_lag_max_ms {
        return Err(ConfigError::Combination(format!(
            "cell.guiding_lag_min_ms ({}) must be below cell.guiding_lag_max_ms ({})",
            config.guiding_lag_min_ms, config.guiding_lag_max_ms
        )));
    }
    if config.singularity_slow_condition >= config.singularity_hold_condition {
        return Err(ConfigError::Combination(format!(
            "cell.singularity_slow_condition ({}) must be below cell.singularity_hold_condition ({})",
            config.singularity_slow_condition, config.singularity_hold_condition
        )));
    }
    Ok(config)
}

pub(super) fn thresholds(value: Option<Value>) -> Result<Thresholds, ConfigError> {
    let thresholds: Thresholds = match value {
        None => Thresholds::default(),
        Some(value) => value
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Invalid {
                key: "thresholds".into(),
                value: "(table)".into(),
                allowed: e.message().to_owned(),
            })?,
    };
    thresholds.validate().map_err(|e| ConfigError::Invalid {
        key: "thresholds".into(),
        value: "(table)".into(),
        allowed: e.to_string(),
    })?;
    Ok(thresholds)
}

pub(super) fn store(mut s: Section) -> Result<StoreConfig, ConfigError> {
    let config = StoreConfig {
        path: s.path("path", "featherlift.db")?,
        queue_capacity: s.int("queue_capacity", 256, 8, 65_536)? as usize,
        audit_key: optional_path(&mut s, "audit_key_path")?,
        recording: s.boolean("recording", true)?,
        recordings_dir: optional_path(&mut s, "recordings_dir")?,
    };
    s.finish()?;
    Ok(config)
}

pub(super) fn auth(mut s: Section) -> Result<AuthConfig, ConfigError> {
    let config = AuthConfig {
        session_idle_timeout_s: s.int("session_idle_timeout_s", 900, 10, 86_400)? as u64,
        session_lifetime_s: s.int("session_lifetime_s", 12 * 3600, 60, 7 * 86_400)? as u64,
        login_max_failures: s.int("login_max_failures", 5, 1, 100)? as u32,
        login_lockout_s: s.int("login_lockout_s", 60, 1, 86_400)? as u64,
        demo_accounts: s.boolean("demo_accounts", false)?,
        login_concurrent_hashes: s.int("login_concurrent_hashes", 2, 1, 16)? as usize,
    };
    s.finish()?;
    Ok(config)
}

pub(super) fn lease(mut s: Section) -> Result<LeaseConfig, ConfigError> {
    let config = LeaseConfig {
        timeout_ms: s.int("timeout_ms", 2000, 250, 60_000)? as u64,
    };
    s.finish()?;
    Ok(config)
}

pub(super) fn telemetry(mut s: Section) -> Result<TelemetryConfig, ConfigError> {
    let config = TelemetryConfig {
        max_clients: s.int("max_clients", 256, 1, 10_000)? as usize,
        sample_rate_hz: s.float("sample_rate_hz", 60.0, 1.0, 250.0)?,
    };
    s.finish()?;
    Ok(config)
}

/// The stations of the cell's own computer: loopback.
const LOOPBACK_STATIONS: [&str; 2] = ["127.0.0.0/8", "::1/128"];

pub(super) fn stations(mut s: Section) -> Result<StationsConfig, ConfigError> {
    let set = s.has("allowed");
    let allowed = s
        .strings("allowed")?
        .iter()
        .enumerate()
        .map(|(i, text)| station(&format!("stations.allowed[{i}]"), text))
        .collect::<Result<Vec<_>, _>>()?;
    s.finish()?;
    if !set {
        return Ok(StationsConfig {
            allowed: LOOPBACK_STATIONS
                .iter()
                .filter_map(|n| n.parse().ok())
                .map(|network| Station {
                    network,
                    certificate_sha256: None,
                })
                .collect(),
        });
    }
    if allowed.is_empty() {
        return Err(ConfigError::Invalid {
            key: "stations.allowed".into(),
            value: "[]".into(),
            allowed: "at least one station; \"127.0.0.1\" is the cell computer's own screen".into(),
        });
    }
    Ok(StationsConfig { allowed })
}

/// `"<address or network>"` or `"<address or network> sha256:<fingerprint>"` (the client
/// certificate's SHA-256, 64 hex digits, colons allowed, as `openssl x509 -fingerprint
/// -sha256` prints it).
fn station(key: &str, text: &str) -> Result<Station, ConfigError> {
    let mut words = text.split_whitespace();
    let network = network(key, words.next().unwrap_or(""))?;
    let certificate_sha256 = match (words.next(), words.next()) {
        (None, _) => None,
        (Some(word), None) => Some(fingerprint(key, word)?),
        (Some(_), Some(_)) => {
            return Err(ConfigError::Invalid {
                key: key.to_owned(),
                value: format!("{text:?}"),
                allowed: STATION_FORMAT.into(),
            });
        }
    };
    Ok(Station {
        network,
        certificate_sha256,
    })
}

const STATION_FORMAT: &str = "an address or network, optionally followed by the client \
     certificate's fingerprint: \"192.168.20.31\" or \"192.168.20.31 sha256:AB:12:…\" (64 hex digits)";

fn fingerprint(key: &str, word: &str) -> Result<[u8; 32], ConfigError> {
    let bad = || ConfigError::Invalid {
        key: key.to_owned(),
        value: format!("{word:?}"),
        allowed: STATION_FORMAT.into(),
    };
    let digits: String = word
        .strip_prefix("sha256:")
        .ok_or_else(bad)?
        .chars()
        .filter(|c| *c != ':')
        .collect();
    let mut out = [0u8; 32];
    hex::decode_to_slice(digits, &mut out).map_err(|_| bad())?;
    Ok(out)
}

/// A list of addresses (one host each) or networks in CIDR notation.
fn networks(s: &mut Section, section: &str, key: &str) -> Result<Vec<ipnet::IpNet>, ConfigError> {
    s.strings(key)?
        .iter()
        .enumerate()
        .map(|(i, text)| network(&format!("{section}.{key}[{i}]"), text))
        .collect()
}

fn network(key: &str, text: &str) -> Result<ipnet::IpNet, ConfigError> {
    let text = text.trim();
    text.parse::<ipnet::IpNet>()
        .or_else(|_| text.parse::<std::net::IpAddr>().map(ipnet::IpNet::from))
        .map_err(|_| ConfigError::Invalid {
            key: key.to_owned(),
            value: format!("{text:?}"),
            allowed: "an IP address or network, e.g. \"192.168.20.31\" or \"192.168.20.0/24\""
                .into(),
        })
}

pub(super) fn safety(mut s: Section) -> Result<SafetyConfig, ConfigError> {
    let bounds = s.path("bounds", "config/safety-bounds.toml")?;
    s.finish()?;
    Ok(SafetyConfig { bounds })
}
