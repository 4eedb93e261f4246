//! Fault matrix, server row "killed with -9 while guiding, then restarted":
//! the real `featherlift` binary on the simulated cell, as a child process. The test guides the
//! arm with the virtual hand, records acknowledged writes (command audit rows, an assembly record
//! and its steps), kills the server with SIGKILL mid-guiding and restarts it on the same
//! database.
//!
//! Expected final state: the file passes `PRAGMA integrity_check` and the audit-chain
//! verification; the server comes up stopped (idle, no enabling, no lease holder); every
//! acknowledged record is there; the tool does not move, and guiding is refused until an
//! operator re-acquires the lease and re-arms.

use crate::common;
use common::operator::{Api, GUIDING_CELL, assert_tool_still, calibrate_and_guide, mode};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// The child server; killed if the test fails before it ends it.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the binary on `db`; returns the child and its URL (from the "running" log line).
fn spawn_server(db: &std::path::Path) -> (Server, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_featherlift"));
    cmd.current_dir(common::root())
        .env("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0")
        .env("FEATHERLIFT_STORE_PATH", db)
        .env("FEATHERLIFT_ADMIN_PASSWORD", "restart-test-password")
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    for (key, value) in GUIDING_CELL {
        cmd.env(key, value);
    }
    let mut child = cmd.spawn().unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let url = loop {
        let line = lines.next().expect("the server logs its address").unwrap();
        if line.contains("Featherlift is running")
            && let Some(i) = line.find("http://127.0.0.1:")
        {
            let rest = &line[i..];
            let end = rest[7..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == ':'))
                .map_or(rest.len(), |e| e + 7);
            break rest[..end].to_owned();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    (Server(child), url)
}

/// The audit row with sequence `seq` in the engineer's view.
fn audit_row(rows: &[Value], seq: i64) -> Option<&Value> {
    rows.iter().find(|r| r["seq"] == seq)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_with_sigkill_while_guiding_comes_back_stopped() {
    let dir = common::temp_dir("fault-kill9");
    let db = dir.join("kill9.db");
    let (mut child, url) = spawn_server(&db);
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let heartbeat = calibrate_and_guide(&mut op, &eng, 30_000).await;

    // Acknowledged while guiding: an assembly record, two steps and a sub-mode change.
    let start = json!({"structure_serial": "SAT-0042", "part_number": "PNL-1500", "part_serial": "SN-0009"});
    let (status, ack) = op.post("/api/assembly/start", Some(start)).await;
    assert_eq!(status, 200, "{ack}");
    let assembly_id = ack["id"].as_i64().unwrap();
    let mut acked: Vec<(i64, &str)> = Vec::new();
    for text in ["pins in sight", "approaching the face"] {
        let (status, body) = op
            .post(
                &format!("/api/assembly/{assembly_id}/steps"),
                Some(json!({ "text": text })),
            )
            .await;
        assert_eq!(status, 200, "{body}");
        acked.push((body["audit_seq"].as_i64().unwrap(), "assembly_step"));
    }
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}, "speed_scale": 1.0})),
        )
        .await;
    assert_eq!(status, 200, "{body}");
    acked.push((body["audit_seq"].as_i64().unwrap(), "guiding_start"));
    let before = op.state().await;
    assert_eq!(
        mode(&before),
        "hand_guiding",
        "killed while guiding: {before}"
    );
    assert_ne!(
        before["commanded_twist_in_base"]["linear_mm_per_s"],
        json!([0.0, 0.0, 0.0])
    );

    child.0.kill().unwrap(); // SIGKILL: no shutdown path runs
    child.0.wait().unwrap();
    heartbeat.stop().await;
    featherlift::store::check_file(&db, &featherlift::store::audit_key::default_path(&db))
        .expect("integrity check and audit chain after kill -9");

    let (child, url) = spawn_server(&db);
    let mut back = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let state = back.state().await;
    assert_eq!(mode(&state), "idle", "comes up stopped: {state}");
    assert_eq!(state["supervisor"]["enabling"], false, "{state}");
    assert!(state["lease_holder"].is_null(), "{state}");

    let rows = eng.get("/api/audit").await;
    let rows = rows.as_array().unwrap();
    for (seq, event) in &acked {
        let row =
            audit_row(rows, *seq).unwrap_or_else(|| panic!("acknowledged audit row {seq} lost"));
        assert_eq!(row["event"], *event, "{row}");
    }
    let record = back.get(&format!("/api/assembly/{assembly_id}")).await;
    let texts: Vec<&str> = record["events"]
        .as_array()
        .unwrap_or_else(|| panic!("assembly record {assembly_id} lost: {record}"))
        .iter()
        .filter_map(|e| e["text"].as_str())
        .collect();
    for text in ["pins in sight", "approaching the face"] {
        assert!(texts.contains(&text), "step {text:?} lost: {record}");
    }

    // Nothing moves, and guiding stays refused, until an operator re-acquires and re-arms.
    assert_tool_still(&back, 500, "after the restart").await;
    let (status, body) = back
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (409, Some("lease_required")),
        "{body}"
    );
    back.acquire_lease().await;
    let (status, body) = back
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(
        status, 409,
        "no guiding without enabling and calibration: {body}"
    );
    assert_tool_still(&back, 300, "lease re-acquired, not re-armed").await;

    let _ = Command::new("kill")
        .args(["-TERM", &child.0.id().to_string()])
        .status();
    let mut child = child;
    assert!(child.0.wait().unwrap().success());
    featherlift::store::check_file(&db, &featherlift::store::audit_key::default_path(&db)).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
