//! Real sockets on 127.0.0.1: the operator's whole flow (sign in, lease, enabling heartbeat,
//! calibrate the fixture, verify, guide with the virtual hand and watch the pose move in
//! telemetry, protective stop, reset, re-arm), and the WebSocket's refusals.

use crate::common::operator::{Api, Heartbeat, accept_calibration, wait_for, ws_request};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::{self, Message};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn guide_with_the_virtual_hand_stop_and_re_arm() {
    let (running, _dir) = crate::common::start(
        "flow",
        &[
            ("FEATHERLIFT_SIM_PAYLOAD", ""),
            ("FEATHERLIFT_CELL_AUTOMATIC_SPEED_SCALE", "1.0"),
        ],
    )
    .await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    op.acquire_lease().await;
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(
        status, 409,
        "no guiding without enabling and calibration: {body}"
    );

    // The enabling hold-to-run: pressed, then a heartbeat every 50 ms for the rest of the test.
    let heartbeat = Heartbeat::start(&op);
    wait_for(&op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;

    crate::common::operator::start_fixture_calibration(&op).await;
    wait_for(&op, "the fixture fit", Duration::from_secs(45), |s| {
        s["pending_calibration"].is_object()
    })
    .await;
    let (status, body) = op
        .post(
            "/api/calibration/accept",
            Some(json!({"calibration_id": 1})),
        )
        .await;
    assert_eq!(status, 403, "operators do not accept calibrations: {body}");
    accept_calibration(&eng).await;
    let history = eng.get("/api/calibration/history").await;
    assert_eq!(history["results"][0]["decision"], "accepted", "{history}");
    assert!(
        history["results"][0]["residuals_n"]
            .as_array()
            .is_some_and(|r| r.len() >= 3),
        "{history}"
    );

    let (status, body) = op.post("/api/calibration/verify", None).await;
    assert_eq!(status, 200, "{body}");
    wait_for(&op, "verification", Duration::from_secs(10), |s| {
        s["supervisor"]["calibration_valid"] == true && s["mode"]["kind"] == "idle"
    })
    .await;

    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "translation_only"}, "speed_scale": 1.0})),
        )
        .await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(body["mode"]["kind"], "hand_guiding");

    // Telemetry: watch the tool move while the virtual hand pushes along base +X.
    let (mut ws, _) = tokio_tungstenite::connect_async(ws_request(&url, Some(&op.token), None))
        .await
        .unwrap();
    ws.send(Message::Text(r#"{"rate_hz": 30}"#.into()))
        .await
        .unwrap();
    let x_of = |frame: &Value| frame["tool_pose_in_base"]["position_mm"][0].as_f64();
    let mut first_x = None;
    while first_x.is_none() {
        if let Some(Ok(Message::Text(text))) = ws.next().await {
            first_x = x_of(&serde_json::from_str(&text).unwrap());
        }
    }
    let (status, body) = op.post("/api/sim/hand", Some(json!({"force_in_base_n": [20.0, 0.0, 0.0], "point_in_load_mm": [0.0, 0.0, 0.0], "duration_ms": 1500}))).await;
    assert_eq!(status, 200, "{body}");
    let start = Instant::now();
    let mut moved_mm = 0.0f64;
    let mut frames = 0;
    while start.elapsed() < Duration::from_secs(3) && moved_mm < 10.0 {
        if let Ok(Some(Ok(Message::Text(text)))) =
            tokio::time::timeout(Duration::from_secs(1), ws.next()).await
        {
            let frame: Value = serde_json::from_str(&text).unwrap();
            frames += 1;
            if let (Some(x), Some(x0)) = (x_of(&frame), first_x) {
                moved_mm = moved_mm.max(x - x0);
            }
        }
    }
    assert!(
        moved_mm >= 10.0,
        "the tool should follow the hand along +X; moved {moved_mm:.2} mm in {frames} frames"
    );

    let (status, body) = op
        .post("/api/stop", Some(json!({"reason": "flow test"})))
        .await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(body["mode"]["kind"], "protective_stop");
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(status, 409, "no motion while the stop is latched: {body}");
    assert_eq!(body["error"]["code"], "stop_latched");
    let (status, _) = op.post("/api/sim/hand", Some(json!({"force_in_base_n": [0.0, 0.0, 0.0], "point_in_load_mm": [0.0, 0.0, 0.0], "duration_ms": 1}))).await;
    assert_eq!(status, 200, "the hand lets go");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (status, body) = op.post("/api/reset", None).await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(
        body["mode"]["kind"], "idle",
        "reset re-arms only; nothing moves"
    );
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "free"}})),
        )
        .await;
    assert_eq!(status, 200, "re-armed: {body}");
    let answers = heartbeat.answers();
    heartbeat.stop().await;
    assert!(
        answers
            .iter()
            .all(|(status, _)| *status == 200 || *status == 409),
        "{answers:?}"
    );
    wait_for(
        &op,
        "the enabling to lapse without heartbeat",
        Duration::from_secs(5),
        |s| s["supervisor"]["enabling"] == false,
    )
    .await;
    let audit = eng.get("/api/audit").await;
    let events: Vec<&str> = audit
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["event"].as_str())
        .collect();
    for expected in [
        "login",
        "lease_acquire",
        "enabling_on",
        "calibration_start",
        "calibration_accept",
        "guiding_start",
        "protective_stop",
        "reset_stop",
    ] {
        assert!(
            events.contains(&expected),
            "audit lacks {expected}: {events:?}"
        );
    }
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_websocket_refuses_no_session_foreign_origins_and_bad_messages() {
    let (running, _dir) = crate::common::start("ws", &[]).await;
    let client = reqwest::Client::new();
    let url = running.url();
    let token = crate::common::login(&client, &url, "supervisor", "supervisor-demo").await;
    let status_of = |e: tungstenite::Error| match e {
        tungstenite::Error::Http(r) => r.status().as_u16(),
        other => panic!("{other}"),
    };
    let e = tokio_tungstenite::connect_async(ws_request(&url, None, None))
        .await
        .unwrap_err();
    assert_eq!(status_of(e), 401);
    let e = tokio_tungstenite::connect_async(ws_request(&url, Some("forged"), None))
        .await
        .unwrap_err();
    assert_eq!(status_of(e), 401);
    let e = tokio_tungstenite::connect_async(ws_request(
        &url,
        Some(&token),
        Some("https://evil.example"),
    ))
    .await
    .unwrap_err();
    assert_eq!(status_of(e), 403);
    let own = url.clone();
    let (mut ws, _) = tokio_tungstenite::connect_async(ws_request(&url, Some(&token), Some(&own)))
        .await
        .unwrap();
    let Some(Ok(Message::Text(text))) = ws.next().await else {
        panic!("no frame")
    };
    let frame: Value = serde_json::from_str(&text).unwrap();
    assert!(frame["robot_sequence"].as_u64().is_some(), "{frame}");
    ws.send(Message::Text("x".repeat(4096).into()))
        .await
        .unwrap();
    let mut closed = false;
    while let Some(msg) = ws.next().await {
        if matches!(msg, Ok(Message::Close(_)) | Err(_)) {
            closed = true;
            break;
        }
    }
    assert!(closed, "an oversized message closes the socket");
    let (mut ws, _) = tokio_tungstenite::connect_async(ws_request(&url, Some(&token), None))
        .await
        .unwrap();
    ws.send(Message::Text(r#"{"rate_hz": 1e6}"#.into()))
        .await
        .unwrap();
    let mut code = None;
    while let Some(Ok(msg)) = ws.next().await {
        if let Message::Close(frame) = msg {
            code = frame.map(|f| u16::from(f.code));
            break;
        }
    }
    assert_eq!(
        code,
        Some(1008),
        "a rate outside 1..=60 Hz is a policy violation"
    );
    let state = client
        .get(format!("{url}/api/state"))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(state.status(), 200, "the server is unaffected");
    let wasm = client
        .get(format!("{url}/pkg/web_bg.wasm"))
        .send()
        .await
        .unwrap();
    if wasm.status() == 200 {
        assert_eq!(wasm.headers()["content-type"], "application/wasm");
    }
    let metrics = client
        .get(format!("{url}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics.contains("featherlift_cycle_seconds_bucket{le=\"+Inf\"}"),
        "{metrics}"
    );
    assert!(metrics.contains("featherlift_telemetry_clients"));
    // The default cell asks for no real-time priority: health and metrics say so.
    assert!(
        metrics.contains("\nfeatherlift_cell_fifo_priority 0\n"),
        "{metrics}"
    );
    let health: Value = serde_json::from_str(
        &client
            .get(format!("{url}/api/health"))
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap(),
    )
    .unwrap();
    assert_eq!(health["cell_fifo_priority"], Value::Null, "{health}");
    running.shutdown().await;
}
