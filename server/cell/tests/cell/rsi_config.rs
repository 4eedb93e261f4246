//! The driver config structs as the server's TOML embeds them: the README example parses, the
//! defaults are the documented ones, typos are refused, and an internally tagged
//! `driver = "kuka-rsi"` / `"netft"` enum (the server's way to pick a driver) works with them.

use featherlift_cell::driver::CellClock;
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{BiasMode, CountsSource, NetFtConfig};
use featherlift_cell::drivers::rsi::{
    CorrectionMode, CorrectionSpace, RsiConfig, RsiDriver, RsiError, ZeroReference,
};
use serde::Deserialize;
use std::sync::Arc;

#[derive(Debug, Deserialize)]
#[serde(tag = "driver")]
enum Robot {
    #[serde(rename = "kuka-rsi")]
    KukaRsi(RsiConfig),
}

#[derive(Debug, Deserialize)]
#[serde(tag = "driver")]
enum Sensor {
    #[serde(rename = "netft")]
    NetFt(NetFtConfig),
}

#[derive(Debug, Deserialize)]
struct Server {
    robot: Robot,
    sensor: Sensor,
}

const EXAMPLE: &str = r#"
[robot]
driver = "kuka-rsi"
listen_address = "192.168.10.10:59152"
cycle_ms = 4
correction_mode = "absolute"
correction_space = "joint"
robot_address = "192.168.10.2"
[robot.tags]
sen_type = "ImFree"
joint_correction = "AK"
stop = "Stop"

[sensor]
driver = "netft"
address = "192.168.1.1:49152"
rate_hz = 7000
[sensor.counts]
source = "readcalinfo"
"#;

#[test]
fn the_readme_example_parses_with_documented_defaults() {
    let server: Server = toml::from_str(EXAMPLE).unwrap();
    let Robot::KukaRsi(robot) = server.robot;
    let Sensor::NetFt(sensor) = server.sensor;
    assert_eq!(robot.listen_address, "192.168.10.10:59152".parse().unwrap());
    assert_eq!(
        (
            robot.cycle_ms,
            robot.correction_mode,
            robot.correction_space
        ),
        (4, CorrectionMode::Absolute, CorrectionSpace::Joint)
    );
    assert_eq!(robot.robot_address, Some("192.168.10.2".parse().unwrap()));
    assert_eq!(
        (
            robot.zero_reference,
            robot.reply_decimals,
            robot.inter_arrival_tolerance_us
        ),
        (ZeroReference::Setpoint, 6, 500)
    );
    assert_eq!(robot.tags.stop.as_deref(), Some("Stop"));
    assert_eq!(robot.correction_tag(), "AK");
    assert_eq!(sensor.counts, CountsSource::Readcalinfo { port: 49151 });
    assert_eq!(
        (
            sensor.rate_hz,
            sensor.bias,
            sensor.buffered,
            sensor.start_attempts
        ),
        (7000, BiasMode::None, false, 10)
    );
}

#[test]
fn counts_from_config_and_http_and_typos() {
    let s: NetFtConfig = toml::from_str(
        "address = \"127.0.0.1:49152\"\nbias = \"on_start\"\n[counts]\nsource = \"config\"\ncounts_per_newton = 16.0\ncounts_per_newton_metre = 1000.0\n",
    )
    .unwrap();
    assert_eq!(
        s.counts,
        CountsSource::Config {
            counts_per_newton: 16.0,
            counts_per_newton_metre: 1000.0
        }
    );
    assert_eq!(s.bias, BiasMode::OnStart);
    let s: NetFtConfig =
        toml::from_str("address = \"127.0.0.1:49152\"\ncounts = { source = \"http\" }\n").unwrap();
    assert_eq!(s.counts, CountsSource::Http { port: 80 });
    assert!(
        toml::from_str::<RsiConfig>("listen_address = \"0.0.0.0:1\"\ncycle_ms = 4\ncycle = 4\n")
            .is_err()
    );
    assert!(
        toml::from_str::<RsiConfig>(
            "listen_address = \"0.0.0.0:1\"\ncycle_ms = 4\ncorrection_mode = \"incremental\"\n"
        )
        .is_err()
    );
}

#[test]
fn bind_refuses_unsupported_values_with_a_precise_reason() {
    let clock: Arc<dyn CellClock> = Arc::new(MonotonicClock::new());
    let bad_cycle = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 8);
    let err = RsiDriver::bind(bad_cycle, clock.clone(), None).unwrap_err();
    assert!(
        matches!(
            err,
            RsiError::InvalidConfig {
                field: "cycle_ms",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "invalid RSI config: cycle_ms = 8: 4 (#IPO_FAST) or 12 (#IPO)"
    );
    let mut bad_tag = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    bad_tag.tags.joint_correction = "A K".into();
    assert!(matches!(
        RsiDriver::bind(bad_tag, clock.clone(), None),
        Err(RsiError::InvalidConfig {
            field: "tags.joint_correction",
            ..
        })
    ));
    let mut cartesian = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    cartesian.correction_space = CorrectionSpace::Cartesian;
    assert!(matches!(
        RsiDriver::bind(cartesian, clock.clone(), None),
        Err(RsiError::InvalidConfig {
            field: "correction_space",
            ..
        })
    ));
    let taken = RsiDriver::bind(
        RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4),
        clock.clone(),
        None,
    )
    .unwrap();
    let again = RsiConfig::new(taken.local_addr().unwrap(), 4);
    assert!(matches!(
        RsiDriver::bind(again, clock, None),
        Err(RsiError::Bind { .. })
    ));
}
