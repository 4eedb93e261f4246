//! Assembly records (start, steps, finish; only the opener writes; append-only), the lease
//! lost on a missing heartbeat, the OpenAPI endpoint, and static hosting with the wasm MIME type.

use axum::http::StatusCode;
use featherlift::state::AppState;
use serde_json::{Value, json};
use std::time::Duration;

async fn call(
    state: &AppState,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<Value>,
) -> (StatusCode, Value, Option<String>) {
    let reply = crate::common::router_call(state, method, path, token, None, body).await;
    (reply.status, reply.body, reply.content_type)
}

async fn token(state: &AppState, user: &str, password: &str) -> String {
    let (status, body, _) = call(
        state,
        "POST",
        "/api/session",
        None,
        Some(json!({"username": user, "password": password})),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    body["token"].as_str().unwrap().to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_assembly_record_keeps_who_what_and_every_step() {
    let (running, _dir) = crate::common::start("assembly", &[]).await;
    let state = running.state.clone();
    let operator = token(&state, "operator", "operator-demo").await;
    let engineer = token(&state, "engineer", "engineer-demo").await;
    let (status, _, _) = call(
        &state,
        "POST",
        "/api/users",
        Some(&engineer),
        Some(json!({"username": "bob", "password": "bob-password-1", "role": "operator"})),
    )
    .await;
    assert_eq!(status, 201);
    let bob = token(&state, "bob", "bob-password-1").await;
    let start = json!({"structure_serial": "SAT-0042", "part_number": "PNL-1500", "part_serial": "SN-0007"});
    let (status, ack, _) = call(
        &state,
        "POST",
        "/api/assembly/start",
        Some(&operator),
        Some(start.clone()),
    )
    .await;
    assert_eq!(status, 200, "{ack}");
    let id = ack["id"].as_i64().unwrap();
    let (status, body, _) = call(
        &state,
        "POST",
        "/api/assembly/start",
        Some(&bob),
        Some(start),
    )
    .await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (StatusCode::CONFLICT, Some("conflict")),
        "one open session at a time"
    );
    let (status, _, _) = call(
        &state,
        "POST",
        &format!("/api/assembly/{id}/steps"),
        Some(&bob),
        Some(json!({"text": "not mine"})),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::FORBIDDEN,
        "only the operator who opened it writes to it"
    );
    for text in ["pins engaged", "bolts torqued"] {
        let (status, body, _) = call(
            &state,
            "POST",
            &format!("/api/assembly/{id}/steps"),
            Some(&operator),
            Some(json!({ "text": text })),
        )
        .await;
        assert_eq!(status, 200, "{body}");
        assert!(body["audit_seq"].as_i64().unwrap() > 0);
    }
    let (status, _, _) = call(
        &state,
        "POST",
        &format!("/api/assembly/{id}/steps"),
        Some(&operator),
        Some(json!({"text": ""})),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let (status, _, _) = call(
        &state,
        "POST",
        "/api/stop",
        Some(&operator),
        Some(json!({"reason": "check"})),
    )
    .await;
    assert_eq!(status, 200);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let (status, _, _) = call(
        &state,
        "POST",
        &format!("/api/assembly/{id}/finish"),
        Some(&operator),
        Some(json!({"result": "completed", "remarks": "ok"})),
    )
    .await;
    assert_eq!(status, 200);
    let (status, again, _) = call(
        &state,
        "POST",
        &format!("/api/assembly/{id}/finish"),
        Some(&operator),
        Some(json!({"result": "aborted"})),
    )
    .await;
    assert_eq!(
        status,
        StatusCode::CONFLICT,
        "a finished record cannot change: {again}"
    );
    let (status, record, _) = call(
        &state,
        "GET",
        &format!("/api/assembly/{id}"),
        Some(&bob),
        None,
    )
    .await;
    assert_eq!(status, 200);
    assert_eq!(record["operator"], "operator");
    assert_eq!(record["part_serial"], "SN-0007");
    assert_eq!(record["result"], "completed");
    assert_eq!(record["settings"]["force_min_n"], 10.0);
    let (_, frame, _) = call(&state, "GET", "/api/state", Some(&bob), None).await;
    assert_eq!(
        record["settings_checksum"], frame["settings_checksum"],
        "the record's settings checksum is not the one in force"
    );
    assert_eq!(record["settings_checksum"].as_str().map(str::len), Some(64));
    let kinds: Vec<&str> = record["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds.iter().filter(|k| **k == "step").count(),
        2,
        "{kinds:?}"
    );
    assert!(
        kinds.contains(&"stop")
            && kinds.first() == Some(&"start")
            && kinds.last() == Some(&"finish"),
        "{kinds:?}"
    );
    // The stop comes with the cycles before it, cycle by cycle, the last one the stop's.
    let cycles = record["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "stop_cycles")
        .expect("the cycles before the stop are recorded");
    let cycles: featherlift_protocol::assembly::StopCycles =
        serde_json::from_str(cycles["text"].as_str().unwrap()).unwrap();
    let n = cycles.ipoc.len();
    assert!((10..=250).contains(&n), "{n} cycles");
    assert!(cycles.ipoc.windows(2).all(|w| w[1] > w[0]), "in order");
    assert_eq!(cycles.t_ms.last(), Some(&0.0));
    assert!(cycles.t_ms[0] < -0.004 * 1e3 * (n as f64 - 2.0));
    assert!(
        cycles.commanded_speed_mm_per_s.iter().all(|v| *v == 0.0),
        "idle"
    );
    let path = running.state.config.store.path.clone();
    let key = running.state.config.store.audit_key_path();
    running.shutdown().await;
    let refusals = rusqlite_check(&path);
    assert!(
        refusals.matches("append-only").count() == 2 && refusals.contains("cannot change"),
        "{refusals}"
    );
    featherlift::store::check_file(&path, &key).unwrap();
}

fn rusqlite_check(path: &std::path::Path) -> String {
    // The triggers refuse changes to the audit trail and the events even through plain SQL.
    let conn = rusqlite::Connection::open(path).unwrap();
    let delete = conn
        .execute("DELETE FROM audit", [])
        .unwrap_err()
        .to_string();
    let update = conn
        .execute("UPDATE assembly_events SET text = 'x'", [])
        .unwrap_err()
        .to_string();
    let closed = conn
        .execute("UPDATE assembly SET part_serial = 'forged'", [])
        .unwrap_err()
        .to_string();
    format!("{delete} / {update} / {closed}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_lease_is_lost_and_audited() {
    let (running, _dir) =
        crate::common::start("lease-timeout", &[("FEATHERLIFT_LEASE_TIMEOUT_MS", "300")]).await;
    let state = running.state.clone();
    let operator = token(&state, "operator", "operator-demo").await;
    let (status, grant, _) = call(&state, "POST", "/api/lease", Some(&operator), None).await;
    assert_eq!(status, 200, "{grant}");
    tokio::time::sleep(Duration::from_millis(800)).await;
    let (_, lease, _) = call(&state, "GET", "/api/lease", Some(&operator), None).await;
    assert_eq!(lease["holder"], Value::Null, "{lease}");
    let engineer = token(&state, "engineer", "engineer-demo").await;
    let (_, audit, _) = call(&state, "GET", "/api/audit", Some(&engineer), None).await;
    assert!(
        audit
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["event"] == "lease_expired" && r["username"] == "operator"),
        "{audit}"
    );
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_and_static_files_are_served() {
    let dir = crate::common::temp_dir("static");
    std::fs::create_dir_all(dir.join("pkg")).unwrap();
    std::fs::write(
        dir.join("index.html"),
        "<!doctype html><title>Featherlift</title>",
    )
    .unwrap();
    std::fs::write(dir.join("pkg/web_bg.wasm"), b"\0asm\x01\0\0\0").unwrap();
    let static_dir = dir.display().to_string();
    let (running, _store) =
        crate::common::start("static", &[("FEATHERLIFT_HTTP_STATIC_DIR", &static_dir)]).await;
    let state = running.state.clone();
    let (status, doc, _) = call(&state, "GET", "/api/openapi.json", None, None).await;
    assert_eq!(status, 200);
    assert_eq!(doc["openapi"], "3.1.0");
    let documented: usize = doc["paths"]
        .as_object()
        .unwrap()
        .values()
        .map(|p| p.as_object().unwrap().len())
        .sum();
    assert_eq!(documented, featherlift::routes::docs().len());
    let (status, _, content_type) = call(&state, "GET", "/pkg/web_bg.wasm", None, None).await;
    assert_eq!(
        (status, content_type.as_deref()),
        (StatusCode::OK, Some("application/wasm"))
    );
    let (status, _, content_type) = call(&state, "GET", "/", None, None).await;
    assert_eq!(status, 200);
    assert!(content_type.unwrap().starts_with("text/html"));
    let (status, demo, _) = call(&state, "GET", "/api/demo-accounts", None, None).await;
    assert_eq!(status, 200);
    assert_eq!(demo["accounts"].as_array().unwrap().len(), 3);
    running.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
}
