//! The server rows of the fault matrix, on the simulated cell over real
//! sockets on 127.0.0.1. Each test guides the arm with the virtual hand still pushing, injects
//! one fault and checks the final state: latched or safe, and no unintended motion, judged on
//! the simulation's ground truth (the joint target the arm is commanded to follow, against the
//! simulated clock) and on `GET /api/state`.
//!
//! | fault                                   | expected final state                                   |
//! |-----------------------------------------|--------------------------------------------------------|
//! | lease holder disconnects (HTTP + WS)    | standstill within the 200 ms enabling rule; lease lost |
//! |                                         | after its timeout; protective stop latched; nothing    |
//! |                                         | moves on return until re-acquire, reset and re-arm     |
//! | lease released (DELETE) mid-guiding     | protective stop latched, audited with the release; the |
//! |                                         | next holder finds the stop latched, nothing resumes    |
//! | browser heartbeat stops, lease held     | standstill within 200 ms while the lease is still held |
//! |                                         | (WebSocket open, showing it); then as above            |
//! | browser stalls > 200 ms, then beats on  | standstill; every plain heartbeat 409 enabling_lapsed  |
//! | with the button held, no new press      | (audited once), nothing moves; a press re-enables      |
//! | database turns read-only while guiding  | 503 store_unavailable for commands needing an audit    |
//! |                                         | row; protective stop; /api/health store_ok false;      |
//! |                                         | reset and re-arm refused (fail closed); writable again |
//! |                                         | → healthy, audited, still latched until reset + re-arm |
//! | database read-only, no command needs it | the idle probe notices, the sequence in progress (here |
//! |                                         | calibration) is latched                                |
//!
//! | killed with -9 while guiding, restarted | comes up stopped (idle, no enabling, no lease); every  |
//! |                                         | acknowledged record there; integrity and audit chain   |
//! |                                         | pass; nothing moves until re-acquire and re-arm        |
//!
//! The last row runs the `featherlift` binary as a child process (`faults/kill9.rs`); it sits in
//! this test binary so that it runs in parallel with the others.

#[path = "../faults/kill9.rs"]
mod kill9;
#[path = "../faults/lapse.rs"]
mod lapse;

use crate::common::operator::{
    Api, Heartbeat, PUSH_N, calibrate_and_guide, mode, start_guiding_cell as start, telemetry,
    wait_for,
};
use featherlift::Running;
use featherlift_cell::sim::{SimControl, SimTruth};
use futures_util::StreamExt;
use serde_json::{Value, json};
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

/// The cell's enabling rule: no heartbeat for this long, and the arm stands still.
const ENABLING_TIMEOUT_NS: u64 = 200_000_000;
/// Five robot cycles of slack for the cycle that notices the lapse.
const SLACK_NS: u64 = 20_000_000;

fn sim(running: &Running) -> SimControl {
    running.state.cell.sim.clone().unwrap()
}

fn target_moved_rad(a: &SimTruth, b: &SimTruth) -> f64 {
    (0..6)
        .map(|i| (a.target_joints_rad[i] - b.target_joints_rad[i]).abs())
        .fold(0.0, f64::max)
}

/// Waits until the simulated clock reaches `time_ns`.
async fn sim_time_reaches(sim: &SimControl, time_ns: u64) -> SimTruth {
    loop {
        let truth = sim.truth();
        if truth.time_ns >= time_ns {
            return truth;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Asserts the arm's commanded joint target does not change for `for_ms` of simulated time,
/// while the virtual hand still pushes.
async fn assert_target_still(sim: &SimControl, for_ms: u64, what: &str) {
    let first = sim.truth();
    loop {
        tokio::time::sleep(Duration::from_millis(20)).await;
        let now = sim.truth();
        let moved = target_moved_rad(&first, &now);
        assert!(
            moved <= 1e-9,
            "{what}: the commanded joint target moved {moved:.3e} rad"
        );
        assert!(
            now.hand_on_part_in_base.force.x >= PUSH_N * 0.5,
            "{what}: the check needs the hand still pushing"
        );
        if now.time_ns - first.time_ns >= for_ms * 1_000_000 {
            return;
        }
    }
}

/// Asserts the target moves within 2 s of simulated time (the positive control).
async fn assert_moving(sim: &SimControl, what: &str) {
    let before = sim.truth();
    loop {
        let now = sim_time_reaches(sim, sim.truth().time_ns + 50_000_000).await;
        if target_moved_rad(&before, &now) > 1e-5 {
            return;
        }
        assert!(
            now.time_ns - before.time_ns < 2_000_000_000,
            "{what}: the arm should follow the hand"
        );
    }
}

/// Stops the heartbeat and checks the 200 ms rule on the simulated clock: from the last
/// heartbeat's answer + 200 ms + 5 cycles on, the commanded target never changes again.
async fn heartbeat_stops_and_the_arm_stands_still(sim: &SimControl, heartbeat: Heartbeat) {
    assert_moving(sim, "before the fault").await;
    heartbeat.stop().await;
    let last_beat_ns = sim.truth().time_ns;
    sim_time_reaches(sim, last_beat_ns + ENABLING_TIMEOUT_NS + SLACK_NS).await;
    assert_target_still(sim, 400, "after the enabling lapsed").await;
}

/// The lease loss latched the guiding (`protective_stop: true`), unless a protective stop had
/// already latched it (then audited before the loss).
fn latched_by_the_lease_loss_or_before(rows: &[Value]) {
    let loss = rows.iter().find(|r| r["event"] == "lease_expired").unwrap();
    eprintln!("lease loss: {}", loss["detail"]);
    if loss["detail"] != r#"{"protective_stop":true}"# {
        assert!(
            rows.iter().any(|r| r["event"] == "protective_stop_latched"
                && r["seq"].as_i64() < loss["seq"].as_i64()),
            "the lease was lost in a sequence without latching it: {rows:?}"
        );
    }
}

/// Waits for an audit row that satisfies `pred`; returns all rows, newest first.
async fn wait_for_audit(eng: &Api, what: &str, pred: impl Fn(&Value) -> bool) -> Vec<Value> {
    let start = std::time::Instant::now();
    loop {
        let rows = eng.get("/api/audit").await;
        if rows.as_array().unwrap().iter().any(&pred) {
            return rows.as_array().unwrap().clone();
        }
        assert!(
            start.elapsed() < Duration::from_secs(3),
            "no audit row for {what}: {rows}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The lease holder's browser is gone (its HTTP client and telemetry WebSocket closed, so the
/// heartbeats stop): standstill within the enabling rule, the lease is lost after its timeout
/// and the guiding latched; when the same user signs in again, nothing moves until they
/// re-acquire the lease, reset the stop and re-arm.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_lease_holder_disconnects_mid_guiding() {
    let (running, _dir, mut op, eng) = start("fault-disconnect", "1000").await;
    let sim = sim(&running);
    let ws = telemetry(&op.url, &op.token).await;
    let heartbeat = calibrate_and_guide(&mut op, &eng, 30_000).await;
    drop(ws);
    let gone = op.clone();
    drop(op);
    heartbeat_stops_and_the_arm_stands_still(&sim, heartbeat).await;
    drop(gone);

    let lost = wait_for(&eng, "the lease to be lost", Duration::from_secs(5), |s| {
        s["lease_holder"].is_null()
    })
    .await;
    let state = wait_for(&eng, "the latch", Duration::from_secs(2), |s| {
        mode(s) == "protective_stop"
    })
    .await;
    assert_eq!(
        state["supervisor"]["enabling"], false,
        "{state} (lost: {lost})"
    );
    let rows = wait_for_audit(&eng, "the lease loss", |r| r["event"] == "lease_expired").await;
    latched_by_the_lease_loss_or_before(&rows);
    assert_target_still(&sim, 300, "lease lost").await;

    // The same user comes back (a new sign-in), the hand still pushing.
    let mut back = Api::login(&eng.url, "operator", "operator-demo").await;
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
    let (status, _) = back
        .post(
            "/api/lease/heartbeat",
            Some(json!({"enabling": true, "press": true})),
        )
        .await;
    assert_eq!(status, 409, "no enabling without the lease");
    back.acquire_lease().await;
    let (status, body) = back
        .post(
            "/api/lease/heartbeat",
            Some(json!({"enabling": true, "press": true})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (409, Some("stop_latched")),
        "{body}"
    );
    assert_target_still(&sim, 300, "lease re-acquired, stop still latched").await;
    let (status, body) = back.post("/api/reset", None).await;
    assert_eq!((status, mode(&body)), (200, "idle".to_owned()), "{body}");
    let heartbeat = Heartbeat::start(&back);
    wait_for(&back, "the new enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;
    assert_target_still(&sim, 300, "reset and enabled, guiding not restarted").await;
    let (status, body) = back
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "translation_only"}})),
        )
        .await;
    assert_eq!(status, 200, "re-armed: {body}");
    assert_moving(&sim, "re-armed").await;
    heartbeat.stop().await;
    running.shutdown().await;
}

/// The lease holder releases the lease (`DELETE /api/lease`) while guiding, the hand still
/// pushing: the guiding is latched in a protective stop (audited with the release), the arm stands
/// still, and whoever takes the lease next finds the stop latched instead of a guiding to resume.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_lease_is_released_mid_guiding() {
    let (running, _dir, mut op, eng) = start("fault-release", "4000").await;
    let sim = sim(&running);
    let heartbeat = calibrate_and_guide(&mut op, &eng, 30_000).await;
    let (status, body) = op.send(reqwest::Method::DELETE, "/api/lease", None).await;
    assert_eq!(status, 204, "{body}");
    let state = wait_for(&eng, "the latch", Duration::from_secs(2), |s| {
        mode(s) == "protective_stop"
    })
    .await;
    assert!(state["lease_holder"].is_null(), "{state}");
    let rows = wait_for_audit(&eng, "the release", |r| r["event"] == "lease_release").await;
    let release = rows.iter().find(|r| r["event"] == "lease_release").unwrap();
    assert_eq!(
        release["detail"], r#"{"protective_stop":true}"#,
        "{release}"
    );
    assert_target_still(&sim, 300, "lease released mid-guiding").await;
    op.acquire_lease().await;
    let (status, body) = op
        .post(
            "/api/lease/heartbeat",
            Some(json!({"enabling": true, "press": true})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (409, Some("stop_latched")),
        "{body}"
    );
    assert_target_still(&sim, 300, "lease re-acquired, stop still latched").await;
    heartbeat.stop().await;
    running.shutdown().await;
}

/// The browser's heartbeat stops while its lease is still held and its WebSocket open: the arm
/// stands still within the enabling rule although the lease is still held, the telemetry shows
/// it; when the lease then lapses the guiding is latched.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_browser_heartbeat_stops_while_the_lease_is_held() {
    let (running, _dir, mut op, eng) = start("fault-heartbeat", "4000").await;
    let sim = sim(&running);
    let heartbeat = calibrate_and_guide(&mut op, &eng, 30_000).await;
    let mut ws = telemetry(&op.url, &op.token).await;
    heartbeat_stops_and_the_arm_stands_still(&sim, heartbeat).await;
    let checked_at_ms = featherlift::store::now_unix_ms();

    let lease = op.get("/api/lease").await;
    assert_eq!(lease["holder"], "operator", "still nominally held: {lease}");
    assert_eq!(lease["held_by_you"], true);
    assert_eq!(lease["enabling"], false, "{lease}");
    let mut seen = 0;
    while seen < 5 {
        let Some(Ok(Message::Text(text))) = ws.next().await else {
            panic!("the telemetry socket stays open")
        };
        let frame: Value = serde_json::from_str(&text).unwrap();
        if frame["server_time_unix_ms"].as_u64() >= Some(checked_at_ms) {
            assert_eq!(frame["lease_holder"], "operator", "{frame}");
            assert_eq!(frame["supervisor"]["enabling"], false, "{frame}");
            let twist = &frame["commanded_twist_in_base"]["linear_mm_per_s"];
            assert_eq!(twist, &json!([0.0, 0.0, 0.0]), "{frame}");
            seen += 1;
        }
    }

    let state = wait_for(
        &op,
        "the lease to lapse and latch",
        Duration::from_secs(5),
        |s| s["lease_holder"].is_null() && mode(s) == "protective_stop",
    )
    .await;
    assert_eq!(state["supervisor"]["enabling"], false);
    let rows = wait_for_audit(&eng, "the lease loss", |r| r["event"] == "lease_expired").await;
    latched_by_the_lease_loss_or_before(&rows);
    let (status, body) = op
        .post(
            "/api/lease/heartbeat",
            Some(json!({"enabling": true, "press": true})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (409, Some("lease_required")),
        "{body}"
    );
    assert_target_still(&sim, 500, "the late heartbeat after the lease lapsed").await;
    running.shutdown().await;
}

/// The database stops taking writes while guiding: the next command that needs an audit row is
/// refused with `store_unavailable`, the arm is stopped (protective stop), `/api/health` says so,
/// and reset and re-arming are refused while the store is unhealthy. When it takes writes again
/// the store recovers without a restart (audited), but the stop stays latched until reset,
/// press and re-arm.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_database_turns_read_only_while_guiding() {
    let (running, _dir, mut op, eng) = start("fault-readonly", "1000").await;
    let sim = sim(&running);
    let heartbeat = calibrate_and_guide(&mut op, &eng, 30_000).await;
    assert_moving(&sim, "before the fault").await;
    let health = op.get("/api/health").await;
    assert_eq!(health["store_ok"], true, "{health}");

    running.state.store.inject_read_only().await.unwrap();
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (503, Some("store_unavailable")),
        "{body}"
    );
    let state = wait_for(&op, "the protective stop", Duration::from_secs(3), |s| {
        mode(s) == "protective_stop"
    })
    .await;
    assert_eq!(state["supervisor"]["enabling"], false, "{state}");
    assert_target_still(&sim, 500, "store read-only").await;
    let health = op.get("/api/health").await;
    assert_eq!(health["store_ok"], false, "{health}");
    let metrics = op
        .client
        .get(format!("{}/metrics", op.url))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(metrics.contains("featherlift_store_healthy 0"), "{metrics}");

    for (path, body) in [
        ("/api/reset", None),
        (
            "/api/lease/heartbeat",
            Some(json!({"enabling": true, "press": true})),
        ),
        (
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        ),
        (
            "/api/assembly/start",
            Some(json!({"structure_serial": "SAT-1", "part_number": "PNL", "part_serial": "SN-1"})),
        ),
    ] {
        let (status, reply) = op.post(path, body).await;
        assert_eq!(
            (status, reply["error"]["code"].as_str()),
            (503, Some("store_unavailable")),
            "{path}: {reply}"
        );
    }
    let (status, reply) = op
        .post("/api/lease/heartbeat", Some(json!({"enabling": true})))
        .await;
    assert_eq!(
        (status, reply["error"]["code"].as_str()),
        (409, Some("enabling_lapsed")),
        "the stop ended the enabling; holding on does not take it again: {reply}"
    );
    assert_target_still(&sim, 300, "after the refused re-arm").await;

    // The medium takes writes again: the probe notices and audits it, no restart; the stop
    // stays latched and nothing moves until the operator resets, presses and re-arms. (The
    // plain heartbeats go on meanwhile: refused enabling_lapsed, but they keep the lease.)
    running.state.store.inject_writable().await.unwrap();
    wait_for(&op, "the store to recover", Duration::from_secs(5), |_| {
        running.state.store.is_healthy()
    })
    .await;
    assert_eq!(op.get("/api/health").await["store_ok"], true);
    let rows = wait_for_audit(&eng, "the recovery", |r| r["event"] == "store_recovered").await;
    let recovered = rows
        .iter()
        .find(|r| r["event"] == "store_recovered")
        .unwrap();
    assert!(
        recovered["detail"].as_str().unwrap().contains("readonly"),
        "the cause is recorded: {recovered}"
    );
    let state = op.state().await;
    assert_eq!(mode(&state), "protective_stop", "still latched: {state}");
    assert_target_still(&sim, 500, "store recovered, stop still latched").await;
    let (status, body) = op.post("/api/reset", None).await;
    assert_eq!((status, mode(&body)), (200, "idle".to_owned()), "{body}");
    heartbeat.stop().await;
    let pressed = Heartbeat::start(&op);
    wait_for(&op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;
    assert_target_still(&sim, 300, "reset and pressed, guiding not restarted").await;
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "translation_only"}})),
        )
        .await;
    assert_eq!(status, 200, "re-armed: {body}");
    assert_moving(&sim, "re-armed after the recovery").await;
    pressed.stop().await;
    running.shutdown().await;
}

/// The database stops taking writes while the arm moves on its own (visiting calibration poses)
/// and no command needs the store: the idle probe notices, and the sequence is latched.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_store_failure_stops_a_sequence_without_any_command() {
    let (running, _dir, mut op, _eng) = start("fault-readonly-idle", "1000").await;
    let sim = sim(&running);
    op.acquire_lease().await;
    let heartbeat = Heartbeat::start(&op);
    wait_for(&op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;
    crate::common::operator::start_fixture_calibration(&op).await;
    assert_moving(&sim, "visiting the first calibration pose").await;
    running.state.store.inject_read_only().await.unwrap();
    let state = wait_for(&op, "the protective stop", Duration::from_secs(5), |s| {
        mode(s) == "protective_stop"
    })
    .await;
    assert_eq!(state["supervisor"]["enabling"], false, "{state}");
    assert_eq!(op.get("/api/health").await["store_ok"], false);
    let truth = sim.truth();
    sim_time_reaches(&sim, truth.time_ns + 100_000_000).await;
    let first = sim.truth();
    sim_time_reaches(&sim, first.time_ns + 500_000_000).await;
    let moved = target_moved_rad(&first, &sim.truth());
    assert!(
        moved <= 1e-9,
        "the target moved {moved:.3e} rad after the stop"
    );
    heartbeat.stop().await;
    running.shutdown().await;
}

/// The store notices by itself that the database stopped taking writes (the idle probe), with
/// no command needing it: unhealthy, writes refused, reads still answered; and that it takes
/// writes again: healthy, the recovery audited, the audit chain intact.
#[tokio::test]
async fn an_idle_store_notices_it_turned_read_only() {
    let dir = crate::common::temp_dir("fault-probe");
    let store =
        featherlift::store::Store::open(&dir.join("probe.db"), &dir.join("probe.db.audit-key"), 8)
            .unwrap();
    tokio::time::sleep(featherlift::store::PROBE_INTERVAL * 2).await;
    assert!(
        store.is_healthy(),
        "the probe commits while the database takes writes"
    );
    store.inject_read_only().await.unwrap();
    let deadline = std::time::Instant::now() + featherlift::store::PROBE_INTERVAL * 10;
    while store.is_healthy() {
        assert!(
            std::time::Instant::now() < deadline,
            "the probe should notice"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let event = featherlift::store::audit::AuditEvent::system("system", "x", String::new());
    assert!(
        store
            .write(move |tx| featherlift::store::audit::append(tx, &event))
            .await
            .is_err()
    );
    let count = store.read(featherlift::store::records::user_count).await;
    assert!(count.is_ok(), "reads still work: {count:?}");
    assert!(store.failure().unwrap().cause.contains("readonly"));

    // Writable again while jobs keep coming (faster than the idle probe's interval): the store
    // still probes, and is healthy again with the recovery audited.
    store.inject_writable().await.unwrap();
    let deadline = std::time::Instant::now() + featherlift::store::PROBE_INTERVAL * 10;
    while !store.is_healthy() {
        assert!(
            std::time::Instant::now() < deadline,
            "the probe should notice the recovery under a steady stream of writes"
        );
        let event = featherlift::store::audit::AuditEvent::system("system", "busy", String::new());
        store
            .write(move |tx| featherlift::store::audit::append(tx, &event))
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(store.failure().is_none());
    let recovered = store
        .read(|conn| {
            Ok(conn.query_row(
                "SELECT count(*) FROM audit WHERE event = 'store_recovered'",
                [],
                |r| r.get::<_, i64>(0),
            )?)
        })
        .await
        .unwrap();
    assert_eq!(recovered, 1, "audited once");
    drop(store);
    featherlift::store::check_file(&dir.join("probe.db"), &dir.join("probe.db.audit-key")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
