//! An operator (and an engineer) over real HTTP on 127.0.0.1, for the flow and fault-matrix
//! tests: sign in, take the lease, hold the enabling with a heartbeat loop, calibrate the
//! fixture, verify, start guiding and push with the virtual hand until the arm is seen moving;
//! the telemetry WebSocket.
//!
//! ```text
//!   start_guiding_cell ─▶ Api::login (operator, engineer) ─▶ Api::acquire_lease
//!     ─▶ Heartbeat::start (50 ms; press, then enabling: true)
//!     ─▶ calibrate_fixture (3 poses; accept_calibration by the engineer) ─▶ verify
//!     ─▶ guide + push                          telemetry / ws_request: the WebSocket
//! ```

use featherlift::Running;
use serde_json::{Value, json};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The overrides every fault test starts with: the fixture only (one calibration stage), the
/// calibration poses visited at full automatic speed, a 1 s lease timeout.
pub const GUIDING_CELL: &[(&str, &str)] = &[
    ("FEATHERLIFT_SIM_PAYLOAD", ""),
    ("FEATHERLIFT_CELL_AUTOMATIC_SPEED_SCALE", "1.0"),
    ("FEATHERLIFT_LEASE_TIMEOUT_MS", "1000"),
];

/// The virtual hand's push while guiding, N along base +X: just above Fmin (10 N), so the arm
/// follows slowly (a few mm/s) and the standstill at a lapsed enabling does not itself trip the
/// force limit (Fmax 30 N) with the load's inertia.
pub const PUSH_N: f64 = 12.0;

/// One signed-in user.
#[derive(Clone)]
pub struct Api {
    /// Its own HTTP client (dropping every clone closes its connections).
    pub client: reqwest::Client,
    /// `http://127.0.0.1:port`.
    pub url: String,
    /// The bearer token.
    pub token: String,
    /// The lease id, once acquired.
    pub lease: Option<String>,
}

impl Api {
    /// Signs in `user` with a new HTTP client.
    pub async fn login(url: &str, user: &str, password: &str) -> Api {
        let client = reqwest::Client::new();
        let token = super::login(&client, url, user, password).await;
        Api {
            client,
            url: url.to_owned(),
            token,
            lease: None,
        }
    }

    /// Sends a request with the token (and the lease id, if any); returns status and JSON.
    pub async fn send(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Option<Value>,
    ) -> (u16, Value) {
        let mut req = self
            .client
            .request(method, format!("{}{path}", self.url))
            .bearer_auth(&self.token)
            .timeout(Duration::from_secs(20));
        if let Some(lease) = &self.lease {
            req = req.header("x-featherlift-lease", lease);
        }
        if let Some(body) = body {
            req = req.json(&body);
        }
        let response = req.send().await.unwrap();
        let status = response.status().as_u16();
        (status, response.json().await.unwrap_or(Value::Null))
    }

    /// POST.
    pub async fn post(&self, path: &str, body: Option<Value>) -> (u16, Value) {
        self.send(reqwest::Method::POST, path, body).await
    }

    /// GET (the body only).
    pub async fn get(&self, path: &str) -> Value {
        self.send(reqwest::Method::GET, path, None).await.1
    }

    /// `GET /api/state`.
    pub async fn state(&self) -> Value {
        self.get("/api/state").await
    }

    /// `POST /api/lease`; keeps the id.
    pub async fn acquire_lease(&mut self) {
        let (status, grant) = self.post("/api/lease", None).await;
        assert_eq!(status, 200, "lease: {grant}");
        self.lease = Some(grant["lease_id"].as_str().unwrap().to_owned());
    }

    /// Pushes the load with the virtual hand along base +X for `duration_ms`.
    pub async fn push(&self, force_n: f64, duration_ms: u64) {
        let (status, body) = self
            .post(
                "/api/sim/hand",
                Some(json!({"force_in_base_n": [force_n, 0.0, 0.0], "point_in_load_mm": [0.0, 0.0, 0.0], "duration_ms": duration_ms})),
            )
            .await;
        assert_eq!(status, 200, "virtual hand: {body}");
    }
}

/// The browser's enabling heartbeat, every 50 ms until stopped: `{"enabling": true, "press":
/// true}` on the first beat (the button went down), then `{"enabling": true}` (still held; it
/// never presses again by itself). Every answer is kept (status, error code).
pub struct Heartbeat {
    stop: Arc<AtomicBool>,
    task: tokio::task::JoinHandle<()>,
    answers: Arc<Mutex<Vec<BeatAnswer>>>,
}

/// One heartbeat's answer: HTTP status and the error code, if refused.
pub type BeatAnswer = (u16, Option<String>);

impl Heartbeat {
    /// Presses and then holds for `api` (which must hold the lease). Like a technician who sees
    /// the enabling lapse (this test process stalled for more than 200 ms on a loaded machine),
    /// it releases and presses again: the next beat after an `enabling_lapsed` is a press.
    pub fn start(api: &Api) -> Heartbeat {
        Self::beat(api, true)
    }

    /// Holds without pressing: keeps an enabling that is still alive, never takes one.
    pub fn hold(api: &Api) -> Heartbeat {
        Self::beat(api, false)
    }

    fn beat(api: &Api, press_first: bool) -> Heartbeat {
        let stop = Arc::new(AtomicBool::new(false));
        let answers = Arc::new(Mutex::new(Vec::new()));
        let (flag, api, log) = (stop.clone(), api.clone(), answers.clone());
        let task = tokio::spawn(async move {
            let mut press = press_first;
            while !flag.load(Ordering::Relaxed) {
                // A server killed under it resets the connection: the beat is simply lost.
                let sent = api
                    .client
                    .post(format!("{}/api/lease/heartbeat", api.url))
                    .bearer_auth(&api.token)
                    .header("x-featherlift-lease", api.lease.clone().unwrap_or_default())
                    .json(&json!({"enabling": true, "press": press}))
                    .timeout(Duration::from_secs(5))
                    .send()
                    .await;
                if let Ok(response) = sent {
                    let status = response.status().as_u16();
                    let body: Value = response.json().await.unwrap_or(Value::Null);
                    let code = body["error"]["code"].as_str().map(str::to_owned);
                    press = press_first && code.as_deref() == Some("enabling_lapsed");
                    if press {
                        eprintln!("heartbeat: the enabling lapsed (a stall); pressing again");
                    }
                    log.lock().unwrap().push((status, code));
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        });
        Heartbeat {
            stop,
            task,
            answers,
        }
    }

    /// The answers so far: status and error code.
    pub fn answers(&self) -> Vec<BeatAnswer> {
        self.answers.lock().unwrap().clone()
    }

    /// Stops beating; returns once no heartbeat is in flight any more.
    pub async fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        self.task.await.unwrap();
    }
}

/// Polls `GET /api/state` until `pred` holds.
pub async fn wait_for(
    api: &Api,
    what: &str,
    timeout: Duration,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        let state = api.state().await;
        if pred(&state) {
            return state;
        }
        assert!(
            start.elapsed() < timeout,
            "timed out waiting for {what}: {state}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The tool's position in the base frame, mm.
pub fn tool_mm(state: &Value) -> [f64; 3] {
    let p = &state["tool_pose_in_base"]["position_mm"];
    std::array::from_fn(|i| p[i].as_f64().unwrap())
}

/// The mode's kind (`idle`, `hand_guiding`, `protective_stop`, ...).
pub fn mode(state: &Value) -> String {
    state["mode"]["kind"]
        .as_str()
        .unwrap_or_default()
        .to_owned()
}

/// A server on the [`GUIDING_CELL`] with the lease timeout `lease_timeout_ms`, and an operator
/// and an engineer signed in (each with their own HTTP client).
pub async fn start_guiding_cell(
    name: &str,
    lease_timeout_ms: &str,
) -> (Running, super::TestDir, Api, Api) {
    let mut overrides = GUIDING_CELL.to_vec();
    overrides.push(("FEATHERLIFT_LEASE_TIMEOUT_MS", lease_timeout_ms));
    let (running, dir) = super::start(name, &overrides).await;
    let url = running.url();
    let op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    (running, dir, op, eng)
}

/// The stored id of the pending fit, as the telemetry frame names it. The sampler stores the
/// fit with its raw samples a sample period after the cell finishes it (more under load): this
/// waits up to 10 s for it.
pub async fn pending_calibration_id(api: &Api) -> i64 {
    let state = wait_for(
        api,
        "the stored pending fit",
        Duration::from_secs(10),
        |s| s["pending_calibration_id"].is_i64(),
    )
    .await;
    state["pending_calibration_id"].as_i64().unwrap()
}

/// The engineer accepts the pending fit, naming its stored id.
pub async fn accept_calibration(eng: &Api) -> Value {
    let id = pending_calibration_id(eng).await;
    let (status, body) = eng
        .post(
            "/api/calibration/accept",
            Some(json!({ "calibration_id": id })),
        )
        .await;
    assert_eq!(status, 200, "accept calibration {id}: {body}");
    body
}

/// Starts the fixture stage on 3 poses (the lease and the enabling held) and checks that the
/// cell took it.
pub async fn start_fixture_calibration(op: &Api) {
    let (status, body) = op
        .post(
            "/api/calibration/start",
            Some(json!({"stage": "fixture", "pose_count": 3})),
        )
        .await;
    assert_eq!(status, 200, "calibration: {body}");
}

/// With the lease and the enabling held: calibrates the fixture (3 poses), has the engineer
/// accept the fit, and verifies it at rest.
pub async fn calibrate_fixture(op: &Api, eng: &Api) {
    start_fixture_calibration(op).await;
    wait_for(op, "the fixture fit", Duration::from_secs(90), |s| {
        s["pending_calibration"].is_object()
    })
    .await;
    accept_calibration(eng).await;
    let (status, body) = op.post("/api/calibration/verify", None).await;
    assert_eq!(status, 200, "verify: {body}");
    wait_for(op, "verification", Duration::from_secs(10), |s| {
        s["supervisor"]["calibration_valid"] == true && mode(s) == "idle"
    })
    .await;
}

/// From sign-in to guiding: takes the lease, starts the heartbeat, calibrates the fixture
/// (the engineer accepts), verifies, starts guiding (translation only, full speed) and pushes
/// along +X for `push_ms` until the tool has moved 2 mm. Returns the running heartbeat.
pub async fn calibrate_and_guide(op: &mut Api, eng: &Api, push_ms: u64) -> Heartbeat {
    op.acquire_lease().await;
    let heartbeat = Heartbeat::start(op);
    wait_for(op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;
    calibrate_fixture(op, eng).await;
    let (status, body) = op
        .post(
            "/api/guiding/start",
            Some(json!({"sub_mode": {"kind": "translation_only"}, "speed_scale": 1.0})),
        )
        .await;
    assert_eq!(status, 200, "guiding: {body}");
    let x0 = tool_mm(&op.state().await)[0];
    op.push(PUSH_N, push_ms).await;
    wait_for(
        op,
        "the tool to follow the hand",
        Duration::from_secs(20),
        |s| tool_mm(s)[0] - x0 >= 2.0,
    )
    .await;
    heartbeat
}

/// Asserts the tool stays within 0.05 mm of where it is, with zero commanded twist, for `for_ms`
/// (over HTTP: for a server in another process).
pub async fn assert_tool_still(api: &Api, for_ms: u64, what: &str) -> Value {
    let first = api.state().await;
    let p0 = tool_mm(&first);
    let start = Instant::now();
    loop {
        let s = api.state().await;
        let p = tool_mm(&s);
        let moved = (0..3).map(|i| (p[i] - p0[i]).abs()).fold(0.0, f64::max);
        assert!(moved <= 0.05, "{what}: the tool moved {moved:.3} mm: {s}");
        let twist = &s["commanded_twist_in_base"];
        for part in ["linear_mm_per_s", "angular_deg_per_s"] {
            if let Some(v) = twist[part].as_array() {
                assert!(
                    v.iter().all(|x| x.as_f64() == Some(0.0)),
                    "{what}: commanded twist {twist}"
                );
            }
        }
        if start.elapsed() >= Duration::from_millis(for_ms) {
            return s;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The telemetry WebSocket's upgrade request, with an optional bearer token and Origin.
pub fn ws_request(
    url: &str,
    token: Option<&str>,
    origin: Option<&str>,
) -> tokio_tungstenite::tungstenite::handshake::client::Request {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let mut req = format!(
        "{}/api/telemetry",
        url.replace("https://", "wss://")
            .replace("http://", "ws://")
    )
    .into_client_request()
    .unwrap();
    if let Some(t) = token {
        req.headers_mut()
            .insert("authorization", format!("Bearer {t}").parse().unwrap());
    }
    if let Some(o) = origin {
        req.headers_mut().insert("origin", o.parse().unwrap());
    }
    req
}

/// An open telemetry WebSocket.
pub type Telemetry =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Opens the telemetry WebSocket as `token`.
pub async fn telemetry(url: &str, token: &str) -> Telemetry {
    tokio_tungstenite::connect_async(ws_request(url, Some(token), None))
        .await
        .unwrap()
        .0
}
