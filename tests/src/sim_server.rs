//! The real server on the simulated cell, on 127.0.0.1 with a free port and a fresh store, for
//! system and browser tests.
//!
//! It reads the shipped `config/default.toml` (the paper's thresholds, the 100 kg cabin panel on
//! its fixture, demo accounts) and overrides only what a test must: the listen address, the store
//! path and absolute paths to the robot, load and static files.

use featherlift::config::Config;
use featherlift::server::Running;
use std::path::{Path, PathBuf};

/// The repository root.
pub fn repo_root() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    root.canonicalize().unwrap_or(root)
}

/// A started server and the directory of its store (removed on [`TestServer::stop`]).
#[derive(Debug)]
pub struct TestServer {
    /// The running server.
    pub running: Running,
    /// `http://127.0.0.1:port`.
    pub url: String,
    dir: PathBuf,
}

impl TestServer {
    /// Starts the simulated cell with `static_dir` as the HMI, plus `extra` overrides
    /// (`FEATHERLIFT_<SECTION>_<KEY>`, value).
    pub async fn start(static_dir: &Path, extra: &[(&str, &str)]) -> TestServer {
        let root = repo_root();
        let config_path = root.join("config/default.toml");
        let text = std::fs::read_to_string(&config_path).expect("config/default.toml");
        let dir = std::env::temp_dir().join(format!(
            "featherlift-test-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0)
        ));
        std::fs::create_dir_all(&dir).expect("test directory");
        let abs = |p: &str| root.join(p).display().to_string();
        let mut vars: Vec<(String, String)> = vec![
            ("FEATHERLIFT_HTTP_LISTEN".into(), "127.0.0.1:0".into()),
            (
                "FEATHERLIFT_HTTP_STATIC_DIR".into(),
                static_dir.display().to_string(),
            ),
            (
                "FEATHERLIFT_STORE_PATH".into(),
                dir.join("featherlift.db").display().to_string(),
            ),
            (
                "FEATHERLIFT_ROBOT_MODEL".into(),
                abs("config/robots/kr300_r2500_ultra.toml"),
            ),
            (
                "FEATHERLIFT_SIM_FIXTURE".into(),
                abs("config/loads/fixture_frame.toml"),
            ),
            (
                "FEATHERLIFT_SIM_PAYLOAD".into(),
                abs("config/loads/cabin_panel_100kg.toml"),
            ),
            (
                "FEATHERLIFT_CELL_OBSTACLES".into(),
                abs("config/cell/obstacles.toml"),
            ),
            (
                "FEATHERLIFT_SAFETY_BOUNDS".into(),
                abs("config/safety-bounds.toml"),
            ),
        ];
        vars.extend(extra.iter().map(|(k, v)| (k.to_string(), v.to_string())));
        let (config, _) = Config::from_toml_with_env(&text, &config_path, vars)
            .expect("valid test configuration");
        let running = featherlift::server::start(config)
            .await
            .expect("the server starts");
        let url = running.url();
        TestServer { running, url, dir }
    }

    /// Shuts the server down (standstill first) and removes its store.
    pub async fn stop(self) {
        self.running.shutdown().await;
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
