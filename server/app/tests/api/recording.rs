//! Recording of a guided session and its replay: an operator opens an assembly session,
//! calibrates the fixture (the engineer accepts), verifies, guides under a push and finishes.
//! The session's `recording.mcap` is read by the `mcap` crate's own reader (every channel with
//! its JSON schema, as many cycles as robot states, the session's marks), its `recording.csv`
//! has a row per cycle of the session, only the opener, supervisors and engineers may download
//! them, and the recording replays through a fresh controller with no decision differing.

use crate::common::operator::{Api, GUIDING_CELL, calibrate_and_guide};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::time::Duration;

async fn download(api: &Api, path: &str) -> (u16, String, Vec<u8>) {
    let response = api
        .client
        .get(format!("{}{path}", api.url))
        .bearer_auth(&api.token)
        .timeout(Duration::from_secs(60))
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_owned();
    (
        status,
        content_type,
        response.bytes().await.unwrap().to_vec(),
    )
}

/// Messages per topic.
type Counts = BTreeMap<String, usize>;

/// Each channel's topic, schema encoding and message encoding.
type Encodings = Vec<(String, String, String)>;

/// Messages per topic, and each channel's schema and message encodings.
fn read_with_mcap(bytes: &[u8]) -> (Counts, Encodings) {
    let mut counts = BTreeMap::new();
    let mut encodings = BTreeMap::new();
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        *counts.entry(channel.topic.clone()).or_insert(0) += 1;
        let schema = channel.schema.as_ref().unwrap();
        let parsed: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(parsed["type"], "object", "{} schema", channel.topic);
        encodings.insert(
            channel.topic.clone(),
            (schema.encoding.clone(), channel.message_encoding.clone()),
        );
    }
    let encodings = encodings
        .into_iter()
        .map(|(topic, (schema, message))| (topic, schema, message))
        .collect();
    (counts, encodings)
}

async fn guided_session(op: &mut Api, eng: &Api) -> i64 {
    let start = json!({"structure_serial": "SAT-0042", "part_number": "PNL-1500", "part_serial": "SN-0007"});
    let (status, ack) = op.post("/api/assembly/start", Some(start)).await;
    assert_eq!(status, 200, "{ack}");
    let id = ack["id"].as_i64().unwrap();
    let heartbeat = calibrate_and_guide(op, eng, 1500).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let (status, body) = op.post("/api/guiding/stop", None).await;
    assert_eq!(status, 200, "{body}");
    tokio::time::sleep(Duration::from_millis(500)).await;
    heartbeat.stop().await;
    let finish = json!({"result": "completed", "remarks": ""});
    let (status, body) = op
        .post(&format!("/api/assembly/{id}/finish"), Some(finish))
        .await;
    assert_eq!(status, 200, "{body}");
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_guided_session_is_recorded_read_by_mcap_exported_as_csv_and_replays_to_its_decisions() {
    let (running, dir) = crate::common::start("recording", GUIDING_CELL).await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let sup = Api::login(&url, "supervisor", "supervisor-demo").await;
    let id = guided_session(&mut op, &eng).await;

    let path = format!("/api/assembly/{id}/recording.mcap");
    let (status, content_type, bytes) = download(&sup, &path).await;
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&bytes));
    assert_eq!(content_type, "application/octet-stream");
    let (counts, encodings) = read_with_mcap(&bytes);
    println!(
        "recording.mcap of session {id}: {} bytes, {counts:?}",
        bytes.len()
    );
    for (topic, schema, message) in &encodings {
        assert_eq!(
            (schema.as_str(), message.as_str()),
            ("jsonschema", "json"),
            "{topic}"
        );
    }
    let topics: Vec<&str> = counts.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        featherlift::recording::channels::TOPICS
            .iter()
            .copied()
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect::<Vec<_>>()
    );
    let (states, cycles) = (
        counts["/featherlift/robot_state"],
        counts["/featherlift/cycle"],
    );
    assert_eq!(states, cycles, "one cycle message per robot state");
    let samples_per_cycle = counts["/featherlift/ft_raw"] as f64 / cycles as f64;
    assert!(
        (26.0..=30.0).contains(&samples_per_cycle),
        "7 kHz samples at the 4 ms cycle: {samples_per_cycle:.2} per cycle"
    );
    assert!(counts["/featherlift/command"] >= 10, "{counts:?}");

    let report = featherlift::replay::replay(bytes.as_slice()).unwrap();
    assert!(report.complete);
    println!("{}", report.summary());
    assert_eq!(report.differences, 0, "{:?}", report.listed);
    assert!(report.stopped.is_none());
    assert_eq!(report.fits, 1, "the fixture's fit");
    assert_eq!(report.sessions, vec![id]);
    assert_eq!(report.cycles as usize, cycles);

    let (status, content_type, csv) =
        download(&op, &format!("/api/assembly/{id}/recording.csv")).await;
    assert_eq!(status, 200);
    assert!(content_type.starts_with("text/csv"), "{content_type}");
    let csv = String::from_utf8(csv).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some(featherlift::recording::export::CSV_HEADER)
    );
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() > 1000, "{} rows", rows.len());
    assert!(
        rows.iter().any(|r| r.contains(",hand_guiding,")),
        "a guiding row"
    );
    assert!(rows.iter().all(|r| r.split(',').count() == 22));

    let (status, body) = eng
        .post(
            "/api/users",
            Some(json!({"username": "bob", "password": "bob-password-1", "role": "operator"})),
        )
        .await;
    assert_eq!(status, 201, "{body}");
    let bob = Api::login(&url, "bob", "bob-password-1").await;
    let (status, _, body) = download(&bob, &path).await;
    assert_eq!(status, 403, "{}", String::from_utf8_lossy(&body));
    let (status, _, body) = download(&op, "/api/assembly/999/recording.mcap").await;
    assert_eq!(status, 404, "{}", String::from_utf8_lossy(&body));

    let recordings = running.state.config.store.recordings_dir();
    let run_file = running.state.recorder.as_ref().unwrap().path().to_owned();
    running.shutdown().await;
    let size = std::fs::metadata(&run_file).unwrap().len();
    let run = featherlift::replay::replay_file(&run_file).unwrap();
    assert!(run.complete, "shutdown completes the run file");
    assert_eq!(run.differences, 0, "{:?}", run.listed);
    let minutes = run.cycles as f64 * 0.004 / 60.0;
    println!(
        "run file {}: {size} bytes for {} cycles ({:.2} min of robot time): {:.1} MB per minute, {:.0} MB per hour",
        run_file.display(),
        run.cycles,
        minutes,
        size as f64 / 1e6 / minutes,
        size as f64 / 1e6 / minutes * 60.0
    );
    let mb_per_minute = size as f64 / 1e6 / minutes;
    assert!(
        (15.0..=25.0).contains(&mb_per_minute),
        "the README says 21–24 MB per minute: {mb_per_minute:.1}"
    );
    assert!(run_file.starts_with(&recordings) && recordings.starts_with(&*dir));
}
