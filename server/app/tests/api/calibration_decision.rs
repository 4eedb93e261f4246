//! Deciding a calibration names the result, over real HTTP on 127.0.0.1: an engineer's accept
//! or reject of any id but the pending one is refused `409 stale_calibration` naming the id
//! given and the id pending, and changes nothing (the result stays pending, the cell keeps the
//! fit, nothing is audited as decided); a body without the id is `400 malformed_body`; the
//! pending id accepts, and accepting it again is stale.

use crate::common::operator::{
    Api, GUIDING_CELL, Heartbeat, pending_calibration_id, start_fixture_calibration, wait_for,
};
use serde_json::{Value, json};
use std::time::Duration;

async fn decide(eng: &Api, verb: &str, body: Value) -> (u16, Value) {
    eng.post(&format!("/api/calibration/{verb}"), Some(body))
        .await
}

/// How many audit rows record `event`.
async fn audited(eng: &Api, event: &str) -> usize {
    let rows = eng.get("/api/audit").await;
    rows.as_array()
        .unwrap()
        .iter()
        .filter(|r| r["event"] == event)
        .count()
}

/// Asserts a `stale_calibration` refusal naming `given` and what is pending.
fn assert_stale(status: u16, body: &Value, given: i64, pending: &str) {
    assert_eq!(status, 409, "{body}");
    assert_eq!(body["error"]["code"], "stale_calibration", "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains(&format!("calibration result {given} is not pending")),
        "{message}"
    );
    assert!(message.contains(pending), "{message}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stale_calibration_id_changes_nothing_and_the_pending_one_accepts() {
    let (running, _dir) = crate::common::start("calibration-decision", GUIDING_CELL).await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    op.acquire_lease().await;
    let heartbeat = Heartbeat::start(&op);
    wait_for(&op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;

    let (status, body) = decide(&eng, "accept", json!({"calibration_id": 1})).await;
    assert_stale(
        status,
        &body,
        1,
        "no stored calibration result is waiting for a decision",
    );

    start_fixture_calibration(&op).await;
    wait_for(&op, "the fixture fit", Duration::from_secs(90), |s| {
        s["pending_calibration"].is_object()
    })
    .await;
    let id = pending_calibration_id(&eng).await;
    let pending = format!("calibration result {id} is the one waiting for a decision");
    for (verb, given) in [("accept", id - 1), ("accept", id + 1), ("reject", id + 7)] {
        let (status, body) = decide(&eng, verb, json!({ "calibration_id": given })).await;
        assert_stale(status, &body, given, &pending);
    }
    let (status, body) = decide(&eng, "accept", json!({})).await;
    assert_eq!(status, 400, "{body}");
    assert_eq!(body["error"]["code"], "malformed_body", "{body}");

    // Nothing changed: the result is still pending, the cell still holds the fit.
    let result = eng.get("/api/calibration/result").await;
    assert_eq!(result["id"], id, "{result}");
    assert_eq!(result["decision"], "pending", "{result}");
    let state = eng.state().await;
    assert!(state["pending_calibration"].is_object(), "{state}");
    assert_eq!(state["pending_calibration_id"], id, "{state}");
    assert!(state["fixture_calibration"].is_null(), "{state}");
    assert_eq!(audited(&eng, "calibration_accept").await, 0);
    assert_eq!(audited(&eng, "calibration_reject").await, 0);

    let (status, body) = decide(&eng, "accept", json!({ "calibration_id": id })).await;
    assert_eq!(status, 200, "{body}");
    let history = eng.get("/api/calibration/history").await;
    assert_eq!(history["results"][0]["id"], id, "{history}");
    assert_eq!(history["results"][0]["decision"], "accepted", "{history}");
    assert_eq!(history["results"][0]["decided_by"], "engineer", "{history}");
    let state = wait_for(&eng, "the accepted fit", Duration::from_secs(5), |s| {
        s["fixture_calibration"].is_object()
    })
    .await;
    assert!(state["pending_calibration"].is_null(), "{state}");
    assert!(state["pending_calibration_id"].is_null(), "{state}");
    assert_eq!(audited(&eng, "calibration_accept").await, 1);

    let (status, body) = decide(&eng, "accept", json!({ "calibration_id": id })).await;
    assert_stale(
        status,
        &body,
        id,
        "no stored calibration result is waiting for a decision",
    );
    heartbeat.stop().await;
    running.shutdown().await;
}
