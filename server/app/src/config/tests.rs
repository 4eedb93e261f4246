//! The shipped configurations load; bad values are refused with key, value and what is allowed.

use super::*;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load_file(name: &str, vars: &[(&str, &str)]) -> Result<Config, ConfigError> {
    let path = root().join("config").join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let vars: Vec<(String, String)> = vars
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    Config::from_toml_with_env(&text, &path, vars).map(|(c, _)| c)
}

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml_with_env(text, Path::new("test.toml"), Vec::new()).map(|(c, _)| c)
}

#[test]
fn the_default_config_is_the_simulated_cell_on_port_8080() {
    let config = load_file("default.toml", &[]).unwrap();
    assert!(config.is_simulated());
    assert_eq!(config.http.listen, "127.0.0.1:8080".parse().unwrap());
    assert_eq!(config.thresholds.force_min_n, 10.0);
    assert_eq!(config.thresholds.force_max_n, 30.0);
    assert!(config.auth.demo_accounts);
}

#[test]
fn the_real_cell_example_builds_both_driver_configs() {
    let config = load_file("kuka-rsi.toml", &[]).unwrap();
    let RobotDriver::KukaRsi(rsi) = &config.robot.driver else {
        panic!("not RSI")
    };
    assert_eq!(rsi.cycle_ms, 4);
    assert_eq!(rsi.listen_address, "192.168.10.1:59152".parse().unwrap());
    assert_eq!(rsi.robot_address, Some("192.168.10.2".parse().unwrap()));
    let SensorDriver::NetFt(netft) = &config.sensor else {
        panic!("not Net F/T")
    };
    assert_eq!(netft.address, "192.168.1.1:49152".parse().unwrap());
    assert!(!config.auth.demo_accounts);
}

#[test]
fn environment_overrides_reach_every_section() {
    let config = load_file(
        "default.toml",
        &[
            ("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0"),
            ("FEATHERLIFT_STORE_PATH", "/tmp/elsewhere.db"),
            ("FEATHERLIFT_LEASE_TIMEOUT_MS", "1500"),
            ("FEATHERLIFT_AUTH_DEMO_ACCOUNTS", "false"),
            ("FEATHERLIFT_ROBOT_DRIVER", "kuka-rsi"),
            ("FEATHERLIFT_ROBOT_LISTEN", "127.0.0.1:59152"),
            ("FEATHERLIFT_ROBOT_ROBOT_ADDRESS", "127.0.0.1"),
            ("FEATHERLIFT_SENSOR_DRIVER", "netft"),
            ("FEATHERLIFT_SENSOR_ADDRESS", "127.0.0.1:49152"),
        ],
    )
    .unwrap();
    assert_eq!(config.http.listen.port(), 0);
    assert_eq!(config.store.path, PathBuf::from("/tmp/elsewhere.db"));
    assert_eq!(config.lease.timeout_ms, 1500);
    assert!(config.has_real_drivers());
}

#[test]
fn real_drivers_refuse_demo_accounts() {
    let err = load_file(
        "default.toml",
        &[
            ("FEATHERLIFT_SENSOR_DRIVER", "netft"),
            ("FEATHERLIFT_SENSOR_ADDRESS", "127.0.0.1:49152"),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("demo_accounts"), "{err}");
}

#[test]
fn bad_values_name_key_value_and_what_is_allowed() {
    let cases = [
        (
            "[http]\nlisten = \"localhost\"",
            ["http.listen", "localhost", "IP:port"],
        ),
        (
            "[robot]\ndriver = \"fanuc\"",
            ["robot.driver", "fanuc", "\"kuka-rsi\""],
        ),
        (
            "[lease]\ntimeout_ms = 5",
            ["lease.timeout_ms", "5", "250..=60000"],
        ),
        (
            "[telemetry]\nsample_rate_hz = nan",
            ["telemetry.sample_rate_hz", "NaN", "finite"],
        ),
        (
            "[http]\nlisten_port = 1",
            ["http.listen_port", "unknown", ""],
        ),
        (
            "[thresholds]\nforce_min_n = 40.0",
            ["thresholds", "force_min_n", "force_max_n"],
        ),
        (
            "[robot]\ndriver = \"kuka-rsi\"\nlisten = \"1.2.3.4:5\"\nrobot_address = \"1.2.3.6\"\ncycle_ms = 8",
            ["robot.cycle_ms", "8", "12"],
        ),
        (
            "[robot]\ndriver = \"kuka-rsi\"\nlisten = \"1.2.3.4:5\"",
            ["robot.robot_address", "missing", "controller's ip"],
        ),
    ];
    for (text, needles) in cases {
        let err = parse(text).unwrap_err().to_string().to_lowercase();
        for needle in needles {
            assert!(
                err.contains(&needle.to_lowercase()),
                "{text:?}: {err:?} lacks {needle:?}"
            );
        }
    }
    assert!(matches!(
        parse("[htp]\nx = 1"),
        Err(ConfigError::UnknownSection { .. })
    ));
}

#[test]
fn the_sim_start_joints_and_structure_face_are_read_and_checked() {
    let config = load_file("default.toml", &[]).unwrap();
    assert_eq!(
        config.sim.structure_face, None,
        "the face below the payload"
    );
    // The default is the cell's DEFAULT_INITIAL_JOINTS_RAD (radians to 8 digits).
    let default_deg = [0.0, -80.0, 100.0, 0.0, 70.0, 0.0];
    for (got, want) in config.sim.start_joints_deg.iter().zip(default_deg) {
        assert!(
            (got - want).abs() < 1e-5,
            "{:?}",
            config.sim.start_joints_deg
        );
    }
    let config = load_file(
        "default.toml",
        &[
            (
                "FEATHERLIFT_SIM_START_JOINTS_DEG",
                "[10, -80, 100, 0, 70, 5]",
            ),
            (
                "FEATHERLIFT_SIM_STRUCTURE_FACE_MM",
                "[1475.0, 585.0, 206.0]",
            ),
            ("FEATHERLIFT_SIM_STRUCTURE_FACE_ABC_DEG", "[180, 0, -30]"),
        ],
    )
    .unwrap();
    assert_eq!(
        config.sim.start_joints_deg,
        [10.0, -80.0, 100.0, 0.0, 70.0, 5.0]
    );
    assert_eq!(
        config.sim.structure_face,
        Some(PoseMmDeg {
            position_mm: [1475.0, 585.0, 206.0],
            abc_deg: [180.0, 0.0, -30.0],
        })
    );
    for (vars, key) in [
        (
            vec![("FEATHERLIFT_SIM_START_JOINTS_DEG", "[0, 0, 0]")],
            "sim.start_joints_deg",
        ),
        (
            vec![("FEATHERLIFT_SIM_START_JOINTS_DEG", "[0, 0, 0, 0, 400, 0]")],
            "sim.start_joints_deg",
        ),
        (
            vec![("FEATHERLIFT_SIM_STRUCTURE_FACE_MM", "[0, 0, 9000]")],
            "sim.structure_face_mm",
        ),
        (
            vec![("FEATHERLIFT_SIM_STRUCTURE_FACE_MM", "[1475, 585, 206]")],
            "sim.structure_face_mm / sim.structure_face_abc_deg",
        ),
    ] {
        match load_file("default.toml", &vars) {
            Err(ConfigError::Invalid {
                key: k, allowed, ..
            }) => {
                assert!(k.starts_with(key), "{k} for {vars:?}");
                assert!(!allowed.is_empty());
            }
            other => panic!("{vars:?} accepted: {other:?}"),
        }
    }
}

fn parse_with(text: &str, vars: &[(&str, &str)]) -> Result<Config, ConfigError> {
    let vars = vars.iter().map(|(a, b)| (a.to_string(), b.to_string()));
    Config::from_toml_with_env(text, Path::new("test.toml"), vars).map(|(c, _)| c)
}

#[test]
fn nested_tables_are_overridden_with_double_underscores() {
    let config = load_file(
        "kuka-rsi.toml",
        &[
            ("FEATHERLIFT_ROBOT__TAGS__STOP", "Halt"),
            (
                "FEATHERLIFT_ROBOT__AXIS_MAPPING__SIGN",
                "[1, -1, 1, 1, 1, 1]",
            ),
            ("FEATHERLIFT_SENSOR__COUNTS__SOURCE", "http"),
            ("FEATHERLIFT_HTTP__STATIC_DIR", "elsewhere"),
            ("FEATHERLIFT_HTTP_ALLOWED_HOSTS", "[\"cell-1.plant.local\"]"),
        ],
    )
    .unwrap();
    let RobotDriver::KukaRsi(rsi) = &config.robot.driver else {
        panic!("not RSI")
    };
    assert_eq!(rsi.tags.stop.as_deref(), Some("Halt"));
    assert_eq!(rsi.tags.sen_type, "ImFree", "the file's other tags stay");
    assert_eq!(rsi.axis_mapping.sign, [1.0, -1.0, 1.0, 1.0, 1.0, 1.0]);
    let SensorDriver::NetFt(netft) = &config.sensor else {
        panic!("not Net F/T")
    };
    assert_eq!(
        netft.counts,
        featherlift_cell::drivers::netft::CountsSource::Http { port: 80 }
    );
    assert_eq!(config.http.static_dir, PathBuf::from("elsewhere"));
    assert_eq!(config.http.allowed_hosts, ["cell-1.plant.local"]);

    // A known nested table the file does not set is made, and the log names the dotted key.
    let (config, applied) = Config::from_toml_with_env(
        "[robot]\ndriver = \"kuka-rsi\"\nlisten = \"127.0.0.1:59152\"\nrobot_address = \"127.0.0.1\"",
        Path::new("test.toml"),
        vec![("FEATHERLIFT_ROBOT__TAGS__STOP".into(), "Halt".into())],
    )
    .unwrap();
    let RobotDriver::KukaRsi(rsi) = &config.robot.driver else {
        panic!("not RSI")
    };
    assert_eq!(rsi.tags.stop.as_deref(), Some("Halt"));
    assert_eq!(applied, ["robot.tags.stop"]);
}

#[test]
fn an_unknown_nested_table_is_refused_naming_the_variable() {
    let err = load_file(
        "kuka-rsi.toml",
        &[("FEATHERLIFT_ROBOT__TAGZ__STOP", "Halt")],
    )
    .unwrap_err();
    assert!(
        matches!(&err, ConfigError::UnknownTable { table, .. } if table == "robot.tagz"),
        "{err:?}"
    );
    let message = err.to_string();
    for needle in [
        "FEATHERLIFT_ROBOT__TAGZ__STOP",
        "[robot.tagz]",
        "tags",
        "axis_mapping",
    ] {
        assert!(message.contains(needle), "{message:?} lacks {needle:?}");
    }
    // A section without nested tables has none to name.
    let message = load_file("default.toml", &[("FEATHERLIFT_HTTP__TLS__CERT", "x.pem")])
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("FEATHERLIFT_HTTP__TLS__CERT") && message.contains("[http.tls]"),
        "{message}"
    );
    // A nested level under a key that is not a table is refused naming the variable too.
    let message = load_file("default.toml", &[("FEATHERLIFT_HTTP__LISTEN__PORT", "1")])
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("http.listen (from FEATHERLIFT_HTTP__LISTEN__PORT)")
            && message.contains("a table"),
        "{message}"
    );
}

#[test]
fn a_nested_override_of_the_wrong_type_names_variable_key_and_allowed() {
    let text = "[sensor]\ndriver = \"netft\"\naddress = \"127.0.0.1:49152\"\n\
                [sensor.counts]\nsource = \"config\"\n\
                counts_per_newton = 1000000.0\ncounts_per_newton_metre = 1000000.0\n\
                [auth]\ndemo_accounts = false";
    let err = parse_with(
        text,
        &[("FEATHERLIFT_SENSOR__COUNTS__COUNTS_PER_NEWTON", "lots")],
    )
    .unwrap_err();
    let ConfigError::Invalid {
        key,
        value,
        allowed,
    } = &err
    else {
        panic!("{err:?}")
    };
    assert_eq!(
        key,
        "sensor.counts.counts_per_newton (from FEATHERLIFT_SENSOR__COUNTS__COUNTS_PER_NEWTON)"
    );
    assert_eq!(value, "\"lots\"");
    assert_eq!(allowed, "a number");
    let config = parse_with(
        text,
        &[("FEATHERLIFT_SENSOR__COUNTS__COUNTS_PER_NEWTON", "2500000")],
    )
    .unwrap();
    let SensorDriver::NetFt(netft) = &config.sensor else {
        panic!("not Net F/T")
    };
    assert_eq!(
        netft.counts,
        featherlift_cell::drivers::netft::CountsSource::Config {
            counts_per_newton: 2_500_000.0,
            counts_per_newton_metre: 1_000_000.0,
        }
    );
}

#[test]
fn opcua_is_off_by_default_and_beyond_loopback_needs_a_user_and_a_certificate() {
    let config = load_file("default.toml", &[]).unwrap();
    assert!(!config.opcua.enabled);
    assert_eq!(config.opcua.listen, "127.0.0.1:4840".parse().unwrap());
    assert_eq!(config.opcua.access, opcua::OpcuaAccess::AnonymousLoopback);
    let on = load_file("default.toml", &[("FEATHERLIFT_OPCUA_ENABLED", "true")]).unwrap();
    assert!(on.opcua.enabled);
    let everywhere = [
        ("FEATHERLIFT_OPCUA_ENABLED", "true"),
        ("FEATHERLIFT_OPCUA_LISTEN", "0.0.0.0:4840"),
    ];
    let err = load_file("default.toml", &everywhere)
        .unwrap_err()
        .to_string();
    for key in [
        "opcua.listen",
        "0.0.0.0:4840",
        "opcua.user",
        "opcua.password_path",
        "opcua.cert_path",
        "opcua.key_path",
    ] {
        assert!(err.contains(key), "{err} lacks {key}");
    }
    let half = [
        ("FEATHERLIFT_OPCUA_USER", "scada"),
        (
            "FEATHERLIFT_OPCUA_CERT_PATH",
            "/etc/featherlift/opcua/cert.der",
        ),
    ];
    let err = load_file("default.toml", &half).unwrap_err().to_string();
    assert!(
        err.contains("missing: opcua.password_path, opcua.key_path"),
        "{err}"
    );
    let secured = [
        ("FEATHERLIFT_OPCUA_ENABLED", "true"),
        ("FEATHERLIFT_OPCUA_LISTEN", "0.0.0.0:4840"),
        ("FEATHERLIFT_OPCUA_USER", "scada"),
        (
            "FEATHERLIFT_OPCUA_PASSWORD_PATH",
            "/etc/featherlift/opcua/password",
        ),
        (
            "FEATHERLIFT_OPCUA_CERT_PATH",
            "/etc/featherlift/opcua/cert.der",
        ),
        (
            "FEATHERLIFT_OPCUA_KEY_PATH",
            "/etc/featherlift/opcua/key.pem",
        ),
    ];
    let config = load_file("default.toml", &secured).unwrap();
    let opcua::OpcuaAccess::Secured(s) = &config.opcua.access else {
        panic!("not secured: {:?}", config.opcua.access)
    };
    assert_eq!(s.user, "scada");
    assert_eq!(s.key_path, Path::new("/etc/featherlift/opcua/key.pem"));
    for (text, needles) in [
        (
            "[opcua]\nenabled = \"yes\"",
            ["opcua.enabled", "yes", "true or false"],
        ),
        (
            "[opcua]\nlisten = \"opc.tcp://x\"",
            ["opcua.listen", "opc.tcp://x", "IP:port"],
        ),
        (
            "[opcua]\npassword = \"inline\"",
            ["opcua.password", "unknown", ""],
        ),
    ] {
        let err = parse(text).unwrap_err().to_string();
        for needle in needles {
            assert!(err.contains(needle), "{text:?}: {err:?} lacks {needle:?}");
        }
    }
}
