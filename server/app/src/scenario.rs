//! The paper's two experiments run against this server: `featherlift scenario <cabin-panel|
//! onboard-unit> --results DIR [--url URL]` (see `main.rs`), the example binary and the
//! acceptance tests use it.
//!
//! ```text
//!   in process (default):  config file + scenario's [sim] overrides + 127.0.0.1:0 + a fresh
//!                          store ─▶ server::start ─▶ featherlift_scenario::run over HTTP with
//!                          a SimTechnician on the same simulated world ─▶ stop, store removed
//!   --url (loopback only): featherlift_scenario::run over HTTP with an HttpTechnician
//!                          (the server's /api/sim/... acts) against a server started apart
//! ```
//! Either way the report (`report.html`, `record.json`) lands in the results folder.

use crate::Running;
use crate::config::Config;
use featherlift_scenario::{
    HttpTechnician, Options, Report, ScenarioError, ScenarioName, SimTechnician,
};
use std::path::{Path, PathBuf};

/// Why an in-process server could not be started for a scenario.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The configuration was refused.
    #[error("configuration {path}: {message}")]
    Config {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The store folder could not be made.
    #[error("cannot create {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The server did not start.
    #[error("the server did not start: {0}")]
    Start(String),
    /// The configuration is not the simulated cell with a payload.
    #[error(
        "scenarios run on the simulated cell with a payload (robot.driver = sensor.driver = \"sim\")"
    )]
    NotSimulated,
}

/// A server started in this process for one scenario.
#[derive(Debug)]
pub struct Launched {
    /// The server.
    pub running: Running,
    /// Its store's folder (removed by [`Launched::stop`]).
    pub store_dir: PathBuf,
    /// The technician's hands on its simulated world.
    pub technician: SimTechnician,
    /// Options for [`featherlift_scenario::run`].
    pub options: Options,
}

impl Launched {
    /// Runs the scenario (HTTP to this server, the technician in process).
    pub async fn run(&self, name: ScenarioName) -> Result<Report, ScenarioError> {
        featherlift_scenario::run(name, &self.options, &self.technician).await
    }

    /// Standstill, shutdown, store removed.
    pub async fn stop(self) {
        self.running.shutdown().await;
        let _ = std::fs::remove_dir_all(&self.store_dir);
    }
}

/// The configuration `config_path` for scenario `name`: its `[sim]` overrides (paths under
/// `root`), listening on 127.0.0.1 with a free port, the store in `store_dir`, then `extra`
/// (`FEATHERLIFT_*` pairs; later ones win).
pub fn scenario_config(
    name: ScenarioName,
    config_path: &Path,
    root: &Path,
    store_dir: &Path,
    extra: &[(String, String)],
) -> Result<Config, LaunchError> {
    let refused = |message: String| LaunchError::Config {
        path: config_path.to_owned(),
        message,
    };
    let text = std::fs::read_to_string(config_path).map_err(|e| refused(e.to_string()))?;
    let abs = |p: &str| root.join(p).display().to_string();
    let mut vars: Vec<(String, String)> = vec![
        ("FEATHERLIFT_HTTP_LISTEN".into(), "127.0.0.1:0".into()),
        ("FEATHERLIFT_HTTP_STATIC_DIR".into(), abs("static")),
        (
            "FEATHERLIFT_STORE_PATH".into(),
            store_dir.join("featherlift.db").display().to_string(),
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
            "FEATHERLIFT_CELL_OBSTACLES".into(),
            abs("config/cell/obstacles.toml"),
        ),
        (
            "FEATHERLIFT_SAFETY_BOUNDS".into(),
            abs("config/safety-bounds.toml"),
        ),
    ];
    for (key, value) in name.sim_overrides() {
        let value = if key == "FEATHERLIFT_SIM_PAYLOAD" {
            abs(&value)
        } else {
            value
        };
        vars.push((key.to_owned(), value));
    }
    for (k, v) in extra {
        vars.retain(|(key, _)| key != k);
        vars.push((k.clone(), v.clone()));
    }
    Config::from_toml_with_env(&text, config_path, vars)
        .map(|(config, _)| config)
        .map_err(|e| refused(e.to_string()))
}

/// The configuration overrides of a scenario over the wire: the simulated cell behind the KUKA
/// RSI and Net F/T emulators on loopback, driven by the real drivers, the devices in lockstep
/// with the cell on one virtual clock paced in real time (`[sim] lockstep`). Every threshold is
/// the product's, the data rules' 20 ms among them: in lockstep a stall of the host delays the
/// whole cell instead of reading as a robot gap or a stale sample. Normal scheduling.
pub fn over_the_wire_overrides() -> Vec<(String, String)> {
    [
        ("FEATHERLIFT_SIM_OVER_THE_WIRE", "true"),
        ("FEATHERLIFT_SIM_LOCKSTEP", "true"),
    ]
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .to_vec()
}

/// The same on the wall clock: the emulated devices keep their own time, as real ones do, and
/// the host's scheduling can make a reply late or a sample arrive late. The emulated box sends
/// each robot cycle's samples over the cycle after it, so they reach the cell one cycle (4 ms)
/// after they were taken: `[cell] sensor_latency_ms = 4`, as `config/emulator.toml` has it.
pub fn wall_clock_overrides() -> Vec<(String, String)> {
    [
        ("FEATHERLIFT_SIM_OVER_THE_WIRE", "true"),
        ("FEATHERLIFT_SIM_LOCKSTEP", "false"),
        ("FEATHERLIFT_CELL_SENSOR_LATENCY_MS", "4"),
    ]
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .to_vec()
}

/// Starts this server in process on the simulated cell for scenario `name` (configuration
/// `config_path`, data files under `root`); the report goes into `results_dir`.
pub async fn launch(
    name: ScenarioName,
    config_path: &Path,
    root: &Path,
    results_dir: &Path,
    extra: &[(String, String)],
) -> Result<Launched, LaunchError> {
    let unique = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let store_dir = std::env::temp_dir().join(format!(
        "featherlift-scenario-{}-{}-{unique}",
        name.slug(),
        std::process::id()
    ));
    std::fs::create_dir_all(&store_dir).map_err(|source| LaunchError::Io {
        path: store_dir.clone(),
        source,
    })?;
    // The run's recording stays with the results (the caller's extras may move it).
    let mut extra = extra.to_vec();
    extra.insert(
        0,
        (
            "FEATHERLIFT_STORE_RECORDINGS_DIR".into(),
            recordings_dir(results_dir).display().to_string(),
        ),
    );
    let config = scenario_config(name, config_path, root, &store_dir, &extra)?;
    let running = crate::start(config)
        .await
        .map_err(|e| LaunchError::Start(e.to_string()))?;
    let sim = running.state.cell.sim.clone();
    let payload = running
        .state
        .cell
        .sim_world
        .as_ref()
        .and_then(|w| w.clamped_payload.clone());
    let (Some(sim), Some(payload)) = (sim, payload) else {
        running.shutdown().await;
        let _ = std::fs::remove_dir_all(&store_dir);
        return Err(LaunchError::NotSimulated);
    };
    let mut options = Options::simulated(running.url(), results_dir);
    options.standoff_mm = running.state.config.sim.standoff_mm;
    Ok(Launched {
        running,
        store_dir,
        technician: SimTechnician::new(sim, payload),
        options,
    })
}

/// Where a launched scenario's recording goes: `recording/` in its results folder.
pub fn recordings_dir(results_dir: &Path) -> PathBuf {
    results_dir.join("recording")
}

/// Runs scenario `name` against the server at `url` (loopback only) over HTTP alone: the
/// technician's acts through `/api/sim/...`.
pub async fn run_over_http(
    name: ScenarioName,
    url: &str,
    results_dir: &Path,
) -> Result<Report, ScenarioError> {
    let mut options = Options::simulated(url, results_dir);
    options.standoff_mm = name.standoff_mm();
    featherlift_scenario::run(name, &options, &HttpTechnician).await
}
