//! The read-only OPC UA server (`[opcua]`), read by a real OPC UA client: Python asyncua in the
//! venv `scripts/tools.sh` installs (`ensure_asyncua`, called by `scripts/test.sh`), running
//! `read_all.py` beside this file.
//!
//! ```text
//!   server on the simulated cell, [opcua] enabled on 127.0.0.1:0 ─▶ read_all.py (anonymous):
//!   browse Objects/Featherlift, read every variable, write each back ─▶ JSON ─▶ compared with
//!   GET /api/state; then lease, assembly session and STOP ─▶ read again ─▶ compared again
//! ```
//! Without the venv the test fails saying how to install it: it never passes without a client.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../common/mod.rs"]
mod common;

mod refusals;
mod secured;

use common::operator::{Api, mode, wait_for};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;

/// The Python of the asyncua venv: `$TOOLS/opcua-venv/bin/python`, `$TOOLS` as in
/// `scripts/tools.sh`.
fn venv_python() -> PathBuf {
    common::tools_dir().join("opcua-venv/bin/python")
}

/// Runs `read_all.py` with `args` (the URL first); what it printed and how it exited.
async fn run_client(args: &[&str]) -> std::process::Output {
    let python = venv_python();
    assert!(
        python.exists(),
        "the OPC UA test's client is not installed ({} not found): run scripts/test.sh, or \
         `source scripts/tools.sh && ensure_asyncua`, which installs Python asyncua there",
        python.display()
    );
    let script = common::root().join("server/app/tests/opcua/read_all.py");
    let output = tokio::process::Command::new(&python)
        .arg(&script)
        .args(args)
        .kill_on_drop(true)
        .output();
    tokio::time::timeout(Duration::from_secs(60), output)
        .await
        .expect("read_all.py took over 60 s")
        .unwrap()
}

/// Runs `read_all.py` with `args` (the URL first); its JSON.
async fn read_all(args: &[&str]) -> Value {
    let output = run_client(args).await;
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "read_all.py failed: {stderr}");
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "read_all.py printed no JSON ({e}): {}",
            String::from_utf8_lossy(&output.stdout)
        )
    })
}

/// Name, data type, array length (None: scalar) of every variable.
const VARIABLES: [(&str, &str, Option<u64>); 12] = [
    ("Mode", "String", None),
    ("StopCause", "String", None),
    ("ExternalForceN", "Double", Some(3)),
    ("ExternalForceMagnitudeN", "Double", None),
    ("ExternalTorqueNm", "Double", Some(3)),
    ("ExternalTorqueMagnitudeNm", "Double", None),
    ("ToolPoseMm", "Double", Some(6)),
    ("JointsDeg", "Double", Some(6)),
    ("LeaseHolder", "String", None),
    ("CalibrationValid", "Boolean", None),
    ("AssemblySessionId", "Int64", None),
    ("SettingsChecksum", "String", None),
];

/// Every variable is there with its type, read-only (AccessLevel and UserAccessLevel
/// CurrentRead only) and described, and writing it is refused.
pub fn assert_shape(read: &Value) {
    let vars = read["variables"].as_object().unwrap();
    let names: Vec<&str> = VARIABLES.iter().map(|v| v.0).collect();
    let mut seen: Vec<&str> = vars.keys().map(String::as_str).collect();
    seen.sort_unstable();
    let mut want = names.clone();
    want.sort_unstable();
    assert_eq!(seen, want, "the variables of Objects/Featherlift");
    for (name, data_type, length) in VARIABLES {
        let v = &read["variables"][name];
        assert_eq!(v["data_type"], data_type, "{name}: {v}");
        match length {
            Some(n) => {
                assert_eq!(v["value_rank"], 1, "{name}: {v}");
                assert_eq!(v["array_dimensions"], json!([n]), "{name}: {v}");
                assert_eq!(
                    v["value"].as_array().unwrap().len() as u64,
                    n,
                    "{name}: {v}"
                );
            }
            None => assert_eq!(v["value_rank"], -1, "{name}: {v}"),
        }
        assert_eq!(v["access_level"], 1, "{name} is CurrentRead only: {v}");
        assert_eq!(v["user_access_level"], 1, "{name} is CurrentRead only: {v}");
        assert!(!v["description"].as_str().unwrap().is_empty(), "{name}");
        let ns = &read["namespace_index"];
        assert_eq!(v["node_id"], format!("ns={ns};s=Featherlift.{name}"));
        assert_eq!(v["minimum_sampling_interval_ms"], 100.0, "{name}: {v}");
        assert_eq!(
            read["writes"][name], "BadUserAccessDenied",
            "writing {name} is refused"
        );
    }
}

fn good<'a>(read: &'a Value, name: &str) -> &'a Value {
    let v = &read["variables"][name];
    assert_eq!(v["status"], "Good", "{name}: {v}");
    &v["value"]
}

fn assert_close(read: &Value, name: &str, want: &[f64], tolerance: f64) {
    let got: Vec<f64> = good(read, name)
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(got.len(), want.len(), "{name}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= tolerance,
            "{name}: {got:?} against {want:?}"
        );
    }
}

fn numbers(value: &Value) -> Vec<f64> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The values match what `GET /api/state` reports (the arm at rest: joints and pose to within
/// a thousandth).
fn assert_matches_state(read: &Value, state: &Value) {
    assert_eq!(good(read, "Mode"), &state["mode"]["kind"]);
    let cause = state["mode"]["cause"]["code"].as_str().unwrap_or("");
    assert_eq!(good(read, "StopCause"), cause);
    assert_close(read, "JointsDeg", &numbers(&state["joints_deg"]), 1e-3);
    let pose = &state["tool_pose_in_base"];
    let mut pose_mm_deg = numbers(&pose["position_mm"]);
    pose_mm_deg.extend(numbers(&pose["abc_deg"]));
    assert_close(read, "ToolPoseMm", &pose_mm_deg, 1e-3);
    let holder = state["lease_holder"].as_str().unwrap_or("");
    assert_eq!(good(read, "LeaseHolder"), holder);
    assert_eq!(
        good(read, "CalibrationValid"),
        &state["supervisor"]["calibration_valid"]
    );
    let assembly = state["open_assembly_id"].as_i64().unwrap_or(0);
    assert_eq!(good(read, "AssemblySessionId"), assembly);
    assert_eq!(good(read, "SettingsChecksum"), &state["settings_checksum"]);
}

/// Without a calibration the external wrench is not known: NaN (null here) with status
/// BadWaitingForInitialData, never a number that looks measured.
fn assert_wrench_unknown(read: &Value) {
    for name in [
        "ExternalForceN",
        "ExternalForceMagnitudeN",
        "ExternalTorqueNm",
        "ExternalTorqueMagnitudeNm",
    ] {
        let v = &read["variables"][name];
        assert_eq!(v["status"], "BadWaitingForInitialData", "{name}: {v}");
        let values = v["value"]
            .as_array()
            .cloned()
            .unwrap_or(vec![v["value"].clone()]);
        assert!(values.iter().all(Value::is_null), "{name}: {v}");
    }
}

/// A fresh start: every variable with its type, one anonymous endpoint without security, the
/// values of the state, idle, nothing held, open or calibrated.
fn assert_fresh(fresh: &Value, state: &Value) {
    assert_shape(fresh);
    assert_eq!(
        fresh["endpoints"],
        json!([{"security_policy": "None", "security_mode": "None", "user_tokens": ["Anonymous"]}]),
        "on loopback: one endpoint, no security, anonymous"
    );
    assert_matches_state(fresh, state);
    assert_eq!(good(fresh, "Mode"), "idle");
    assert_eq!(good(fresh, "StopCause"), "");
    assert_eq!(good(fresh, "CalibrationValid"), false);
    assert_eq!(good(fresh, "LeaseHolder"), "");
    assert_eq!(good(fresh, "AssemblySessionId"), 0);
    assert_eq!(good(fresh, "SettingsChecksum").as_str().unwrap().len(), 64);
    assert_wrench_unknown(fresh);
}

/// The operator takes the lease, opens an assembly session and presses STOP.
async fn lease_assembly_and_stop(op: &mut Api) {
    op.acquire_lease().await;
    let (status, opened) = op
        .post(
            "/api/assembly/start",
            Some(json!({"structure_serial": "SAT-1", "part_number": "CP-100", "part_serial": "7"})),
        )
        .await;
    assert_eq!(status, 200, "assembly: {opened}");
    let (status, stopped) = op.post("/api/stop", None).await;
    assert_eq!(status, 200, "stop: {stopped}");
    wait_for(op, "the stop", Duration::from_secs(10), |s| {
        mode(s) == "protective_stop"
    })
    .await;
    // The variables are refreshed at 10 Hz: a reading a few periods later shows the stop.
    tokio::time::sleep(Duration::from_millis(300)).await;
}

/// After [`lease_assembly_and_stop`]: the stop, its cause, the holder and the session's id.
fn assert_after_stop(later: &Value, state: &Value) {
    assert_matches_state(later, state);
    assert_eq!(good(later, "Mode"), "protective_stop");
    assert_eq!(good(later, "StopCause"), "requested");
    assert_eq!(good(later, "LeaseHolder"), "operator");
    let id = good(later, "AssemblySessionId").as_i64().unwrap();
    assert!(id >= 1, "the open session's id: {id}");
    assert_eq!(Some(id), state["open_assembly_id"].as_i64());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_reads_every_variable_as_the_api_reports_it_and_cannot_write() {
    let (running, dir) = common::start(
        "opcua",
        &[
            ("FEATHERLIFT_OPCUA_ENABLED", "true"),
            ("FEATHERLIFT_OPCUA_LISTEN", "127.0.0.1:0"),
            ("FEATHERLIFT_LEASE_TIMEOUT_MS", "60000"),
        ],
    )
    .await;
    let opcua = running.opcua_addr.expect("the OPC UA server's address");
    assert!(opcua.ip().is_loopback() && opcua.port() != 0, "{opcua}");
    let url = format!("opc.tcp://{opcua}/");
    // The self-signed application instance key, made beside the database, is this user's only.
    let key = dir.join("featherlift.db.opcua-pki/private/private.pem");
    let key_mode =
        std::os::unix::fs::PermissionsExt::mode(&std::fs::metadata(&key).unwrap().permissions());
    assert_eq!(key_mode & 0o777, 0o600, "{}", key.display());
    let mut op = Api::login(&running.url(), "operator", "operator-demo").await;
    wait_for(&op, "idle", Duration::from_secs(30), |s| mode(s) == "idle").await;

    let fresh = read_all(&[&url]).await;
    assert_fresh(&fresh, &op.state().await);
    eprintln!("OPC UA, fresh start: {fresh}");

    lease_assembly_and_stop(&mut op).await;
    let later = read_all(&[&url]).await;
    assert_after_stop(&later, &op.state().await);
    eprintln!("OPC UA, lease, assembly and stop: {later}");

    running.shutdown().await;
    let closed = tokio::net::TcpStream::connect(opcua).await;
    assert!(closed.is_err(), "the OPC UA port is closed at shutdown");
}
