//! Shared test harness: a server on 127.0.0.1:0 over the simulated cell (wall-clock paced),
//! with its store in a fresh temporary directory.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod operator;
pub mod spawned;
pub mod wizard;

use featherlift::Running;
use featherlift::config::Config;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The folder `scripts/tools.sh` installs the test tools into (`$FEATHERLIFT_TOOLS_DIR`, else
/// `$XDG_CACHE_HOME/featherlift-tools`, else `~/.cache/featherlift-tools`).
pub fn tools_dir() -> PathBuf {
    std::env::var_os("FEATHERLIFT_TOOLS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap()).join(".cache"))
                .join("featherlift-tools")
        })
}

/// A fresh temporary directory, removed with everything in it when the test drops it.
#[derive(Debug)]
pub struct TestDir(PathBuf);

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh temporary directory (see [`TestDir`]).
pub fn temp_dir(name: &str) -> TestDir {
    static N: AtomicU32 = AtomicU32::new(0);
    let dir = std::env::temp_dir().join(format!(
        "featherlift-{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TestDir(dir)
}

/// The default configuration with test overrides (absolute paths, port 0, a fresh store)
/// plus `extra` (`FEATHERLIFT_*` pairs).
pub fn config(dir: &Path, extra: &[(&str, &str)]) -> Config {
    let root = root();
    let path = root.join("config/default.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut vars: Vec<(String, String)> = vec![
        ("FEATHERLIFT_HTTP_LISTEN".into(), "127.0.0.1:0".into()),
        (
            "FEATHERLIFT_HTTP_STATIC_DIR".into(),
            root.join("static").display().to_string(),
        ),
        (
            "FEATHERLIFT_STORE_PATH".into(),
            dir.join("featherlift.db").display().to_string(),
        ),
        (
            "FEATHERLIFT_ROBOT_MODEL".into(),
            root.join("config/robots/kr300_r2500_ultra.toml")
                .display()
                .to_string(),
        ),
        (
            "FEATHERLIFT_SIM_FIXTURE".into(),
            root.join("config/loads/fixture_frame.toml")
                .display()
                .to_string(),
        ),
        (
            "FEATHERLIFT_SIM_PAYLOAD".into(),
            root.join("config/loads/cabin_panel_100kg.toml")
                .display()
                .to_string(),
        ),
        (
            "FEATHERLIFT_CELL_OBSTACLES".into(),
            root.join("config/cell/obstacles.toml")
                .display()
                .to_string(),
        ),
        (
            "FEATHERLIFT_SAFETY_BOUNDS".into(),
            root.join("config/safety-bounds.toml").display().to_string(),
        ),
        ("FEATHERLIFT_TELEMETRY_MAX_CLIENTS".into(), "400".into()),
    ];
    for (k, v) in extra {
        vars.retain(|(name, _)| name != k);
        vars.push((k.to_string(), v.to_string()));
    }
    Config::from_toml_with_env(&text, &path, vars).unwrap().0
}

/// Starts a server.
pub async fn start(name: &str, extra: &[(&str, &str)]) -> (Running, TestDir) {
    let dir = temp_dir(name);
    let running = featherlift::start(config(&dir, extra)).await.unwrap();
    (running, dir)
}

/// Signs in over HTTP; returns the bearer token.
pub async fn login(client: &reqwest::Client, url: &str, user: &str, password: &str) -> String {
    let response = client
        .post(format!("{url}/api/session"))
        .json(&serde_json::json!({ "username": user, "password": password }))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200, "login {user}");
    let body: serde_json::Value = response.json().await.unwrap();
    body["token"].as_str().unwrap().to_owned()
}

/// What the router answered to one [`router_call`].
pub struct RouterReply {
    /// The HTTP status.
    pub status: axum::http::StatusCode,
    /// The JSON body, or `Null` when the body was not JSON.
    pub body: serde_json::Value,
    /// The content-type header, if any.
    pub content_type: Option<String>,
}

/// Sends one request through the router (no socket), with an optional bearer token, lease id
/// and JSON body.
pub async fn router_call(
    state: &featherlift::state::AppState,
    method: &str,
    path: &str,
    token: Option<&str>,
    lease: Option<&str>,
    body: Option<serde_json::Value>,
) -> RouterReply {
    use tower::ServiceExt;
    let mut req = axum::http::Request::builder().method(method).uri(path);
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    if let Some(l) = lease {
        req = req.header("x-featherlift-lease", l);
    }
    let req = match body {
        Some(b) => req
            .header("content-type", "application/json")
            .body(axum::body::Body::from(b.to_string()))
            .unwrap(),
        None => req.body(axum::body::Body::empty()).unwrap(),
    };
    let response = featherlift::router(state.clone())
        .oneshot(req)
        .await
        .unwrap();
    let status = response.status();
    let content_type = response
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_owned());
    let bytes = axum::body::to_bytes(response.into_body(), 1 << 22)
        .await
        .unwrap();
    RouterReply {
        status,
        body: serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null),
        content_type,
    }
}
