//! In-process launcher: the real server on the simulated cell carrying a scenario's payload, on
//! 127.0.0.1 with a free port and a fresh store, plus the technician acting on the same
//! simulated world. Shared (by `#[path]`) by the example binary and the
//! acceptance tests, which depend on the server; the library does not.

use featherlift::Running;
use featherlift::config::Config;
use featherlift_cell::sim::{MountedLoad, load_load_spec};
use featherlift_scenario::{Options, ScenarioName, SimTechnician};
use std::path::{Path, PathBuf};

/// A started server with what a scenario needs to drive it.
#[derive(Debug)]
pub struct Launched {
    /// The server.
    pub running: Running,
    /// Its store's directory (removed by [`Launched::stop`]).
    pub dir: PathBuf,
    /// The technician's hands on its simulated world.
    pub technician: SimTechnician,
    /// Options for [`featherlift_scenario::run`].
    pub options: Options,
}

impl Launched {
    /// Standstill, shutdown, store removed.
    pub async fn stop(self) {
        self.running.shutdown().await;
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The repository root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = if root.join("config/default.toml").exists() {
        root
    } else {
        root.join("..")
    };
    root.canonicalize().unwrap_or(root)
}

/// The shipped configuration with the test overrides and `extra` (`FEATHERLIFT_*` pairs).
pub fn config(name: ScenarioName, dir: &Path, extra: &[(&str, &str)]) -> Result<Config, String> {
    let root = repo_root();
    let path = root.join("config/default.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let abs = |p: &str| root.join(p).display().to_string();
    let mut vars: Vec<(String, String)> = vec![
        ("FEATHERLIFT_HTTP_LISTEN".into(), "127.0.0.1:0".into()),
        ("FEATHERLIFT_HTTP_STATIC_DIR".into(), abs("static")),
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
        ("FEATHERLIFT_SIM_PAYLOAD".into(), abs(name.payload_file())),
        ("FEATHERLIFT_TELEMETRY_MAX_CLIENTS".into(), "400".into()),
        (
            "FEATHERLIFT_SIM_STANDOFF_MM".into(),
            name.standoff_mm().to_string(),
        ),
    ];
    for (k, v) in extra {
        vars.retain(|(key, _)| key != k);
        vars.push((k.to_string(), v.to_string()));
    }
    Config::from_toml_with_env(&text, &path, vars)
        .map(|(config, _)| config)
        .map_err(|e| e.to_string())
}

/// Starts the server for scenario `name`, reports into `results_dir`.
pub async fn launch(
    name: ScenarioName,
    results_dir: &Path,
    extra: &[(&str, &str)],
) -> Result<Launched, String> {
    let dir = std::env::temp_dir().join(format!(
        "featherlift-scenario-{}-{}-{}",
        name.slug(),
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let config = config(name, &dir, extra)?;
    let fixture_file = config
        .sim
        .fixture
        .clone()
        .ok_or("the scenario needs a fixture")?;
    let payload_file = config
        .sim
        .payload
        .clone()
        .ok_or("the scenario needs a payload")?;
    let fixture = load_load_spec(&fixture_file).map_err(|e| e.to_string())?;
    let payload = load_load_spec(&payload_file).map_err(|e| e.to_string())?;
    let standoff_mm = config.sim.standoff_mm;
    let running = featherlift::start(config)
        .await
        .map_err(|e| e.to_string())?;
    let sim = running
        .state
        .cell
        .sim
        .clone()
        .ok_or("the server is not on the simulated cell")?;
    let clamped = MountedLoad {
        load: payload,
        sensor_from_load: nalgebra::Isometry3::translation(0.0, 0.0, fixture.mating_face_m),
    };
    let mut options = Options::simulated(running.url(), results_dir);
    options.tool_point_in_payload_mm = [0.0, 0.0, -fixture.mating_face_m * 1000.0];
    options.standoff_mm = standoff_mm;
    Ok(Launched {
        running,
        dir,
        technician: SimTechnician::new(sim, clamped),
        options,
    })
}
