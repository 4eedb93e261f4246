//! The `featherlift` binary: a bad configuration value stops start-up naming key, value and
//! what is allowed; SIGTERM commands standstill (a protective stop, audited) before it exits.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

fn server(dir: &std::path::Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_featherlift"));
    cmd.current_dir(crate::common::root())
        .env("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0")
        .env("FEATHERLIFT_STORE_PATH", dir.join("bin.db"))
        .env("FEATHERLIFT_ADMIN_PASSWORD", "binary-test-password")
        .env("NO_COLOR", "1");
    cmd
}

#[test]
fn a_bad_value_stops_start_up_with_key_value_and_allowed() {
    let dir = crate::common::temp_dir("bin-bad");
    let output = server(&dir)
        .env("FEATHERLIFT_LEASE_TIMEOUT_MS", "soon")
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("lease.timeout_ms")
            && stderr.contains("soon")
            && stderr.contains("integer"),
        "{stderr}"
    );
    let output = server(&dir)
        .args(["--config", "config/kuka-rsi.toml"])
        .env("FEATHERLIFT_AUTH_DEMO_ACCOUNTS", "true")
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("demo_accounts"));
}

#[test]
fn sigterm_commands_standstill_before_exit() {
    let dir = crate::common::temp_dir("bin-term");
    let mut child = server(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let running = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|l| l.contains("Featherlift is running"));
    assert!(running, "the server logs the address to open");
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    let db = dir.join("bin.db");
    featherlift::store::check_file(&db, &featherlift::store::audit_key::default_path(&db)).unwrap();
    let conn = rusqlite::Connection::open(&db).unwrap();
    let events: Vec<String> = conn
        .prepare("SELECT event FROM audit ORDER BY seq")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    // The standstill is latched (and audited) before the server says it shut down, and nothing
    // is audited after that.
    assert_eq!(
        events
            .iter()
            .rev()
            .take(2)
            .map(String::as_str)
            .collect::<Vec<_>>(),
        ["shutdown", "protective_stop_latched"],
        "{events:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_documents_the_config_and_the_scenario_subcommand() {
    let dir = crate::common::temp_dir("bin-help");
    let help = |args: &[&str]| {
        let out = server(&dir).args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let text = help(&["--help"]);
    for item in ["--config <PATH>", "scenario", "FEATHERLIFT_<SECTION>_<KEY>"] {
        assert!(text.contains(item), "{item} missing from --help:\n{text}");
    }
    let text = help(&["scenario", "--help"]);
    for item in [
        "--results <DIR>",
        "--url",
        "--config <PATH>",
        "--over-the-wire",
    ] {
        assert!(
            text.contains(item),
            "{item} missing from scenario --help:\n{text}"
        );
    }
    let out = server(&dir).arg("--no-such-flag").output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--no-such-flag"));
    let out = server(&dir)
        .args(["scenario", "tea-break"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cabin-panel or onboard-unit"));
}
