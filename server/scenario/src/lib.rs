//! # featherlift-scenario
//!
//! The paper's two experiments (Liu et al. 2020) end to end over the headless API of a running
//! Featherlift server on the simulated cell:
//! - [`ScenarioName::CabinPanel`]: the 1500 x 1500 x 30 mm, 100 kg structural cabin panel,
//!   lowered straight onto its mounting face;
//! - [`ScenarioName::OnboardUnit`]: the 450 x 300 x 450 mm, 46 kg on-board unit, carried out to
//!   the side, brought in from the side in a tilted attitude, aligned, then seated.
//!
//! ```text
//!   run(name, options, technician)
//!     ─▶ client::Api (operator with the lease + enabling heartbeat, engineer for decisions)
//!     ─▶ recorder (telemetry WebSocket, every frame)
//!     ─▶ sequence: fixture calibration → payload calibration → verify → assembly start (the
//!        record names the calibration in force) → approach (steer::steer, virtual hand) →
//!        seat::seat onto the pins and the face → fasten (technician) →
//!        confirm → gravity unload → open the clamps (technician) → assembly finish
//!     ─▶ report::write: <results_dir>/report.html (inline SVG) + record.json
//! ```
//! The technician's physical acts (clamping the payload on, turning the bolts, opening the
//! clamps) go through a [`Technician`]; on the simulated cell that is [`SimTechnician`].

pub mod approach;
pub mod client;
pub mod hand;
pub mod recorder;
pub mod report;
pub mod seat;
mod sequence;
pub mod steer;
pub mod technician;

pub use report::Report;
pub use sequence::run;
pub use technician::{HttpTechnician, PartView, SimTechnician, Technician};

use std::path::PathBuf;

/// Why a scenario failed.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The server refused a request.
    #[error("{request} answered {status} {code}: {message}")]
    Api {
        /// Method and path.
        request: String,
        /// HTTP status.
        status: u16,
        /// The API's error code.
        code: String,
        /// The API's message.
        message: String,
    },
    /// The connection failed.
    #[error("transport: {0}")]
    Transport(String),
    /// The server answered something the scenario cannot use.
    #[error("unexpected answer: {0}")]
    Unexpected(String),
    /// Only loopback servers are driven.
    #[error("{0} is not a loopback http:// URL (127.0.0.1, localhost or [::1])")]
    NotLoopback(String),
    /// A state was not reached in time.
    #[error("timed out after {after_s} s waiting for {what} (mode {mode}; {why})")]
    Timeout {
        /// What was awaited.
        what: String,
        /// The timeout, s.
        after_s: f64,
        /// The mode at the end.
        mode: String,
        /// The last stop, the last sequence exit and the limit holding motion.
        why: String,
    },
    /// The hand did not bring the part to its target.
    #[error(
        "steering did not converge in {after_s} s: {remaining_mm:.2} mm, {remaining_deg:.2} deg left ({why})"
    )]
    Steering {
        /// Remaining position error, mm.
        remaining_mm: f64,
        /// Remaining attitude error, deg.
        remaining_deg: f64,
        /// The timeout, s.
        after_s: f64,
        /// The last stop, the last sequence exit and the limit holding motion.
        why: String,
    },
    /// A calibration fit was refused by its validity criterion.
    #[error("the {stage} calibration is invalid: R {r:.4}, sigma {sigma_n:.3} N")]
    CalibrationInvalid {
        /// The stage.
        stage: String,
        /// Correlation coefficient.
        r: f64,
        /// Force standard deviation, N.
        sigma_n: f64,
    },
    /// A technician's act was refused by the cell.
    #[error("technician: {0}")]
    Technician(String),
    /// A step of the sequence failed.
    #[error("failed after step {step:?} ({t_s:.1} s into the run): {source}")]
    Step {
        /// The last step that completed (or `start`).
        step: String,
        /// Seconds since the assembly session opened.
        t_s: f64,
        /// Why.
        source: Box<ScenarioError>,
    },
    /// Writing the results failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The two experiments of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioName {
    /// Experiment 1: 1500 x 1500 x 30 mm, 100 kg structural cabin panel.
    CabinPanel,
    /// Experiment 2: 450 x 300 x 450 mm, 46 kg on-board unit, reached from the side, tilted.
    OnboardUnit,
}

impl ScenarioName {
    /// Every scenario.
    pub const ALL: [ScenarioName; 2] = [ScenarioName::CabinPanel, ScenarioName::OnboardUnit];

    /// The command-line name.
    pub fn slug(self) -> &'static str {
        match self {
            ScenarioName::CabinPanel => "cabin-panel",
            ScenarioName::OnboardUnit => "onboard-unit",
        }
    }

    /// A title for the report.
    pub fn title(self) -> &'static str {
        match self {
            ScenarioName::CabinPanel => {
                "Experiment 1: structural cabin panel 1500 x 1500 x 30 mm, 100 kg"
            }
            ScenarioName::OnboardUnit => {
                "Experiment 2: on-board unit 450 x 300 x 450 mm, 46 kg, from the side, tilted"
            }
        }
    }

    /// The payload file (relative to the repository root) the simulated cell must carry.
    pub fn payload_file(self) -> &'static str {
        match self {
            ScenarioName::CabinPanel => "config/loads/cabin_panel_100kg.toml",
            ScenarioName::OnboardUnit => "config/loads/onboard_unit_46kg.toml",
        }
    }

    /// How far below the part's mating face (at the start pose) the simulated structure's face
    /// must be, mm: far enough that the calibration poses (tilted 20..40 degrees) keep the part
    /// clear of the structure, as a technician calibrates away from the satellite.
    pub fn standoff_mm(self) -> f64 {
        match self {
            ScenarioName::CabinPanel => 1100.0,
            ScenarioName::OnboardUnit => 600.0,
        }
    }

    /// The `[sim]` configuration the simulated cell needs for this scenario, as
    /// `FEATHERLIFT_SIM_*` overrides (paths relative to the repository root): the payload, and
    /// where the structure stands. The cabin panel's face lies [`Self::standoff_mm`] straight
    /// below it; the on-board unit's face is on the side of the cabin, 585 mm out in +y, its
    /// normal tilted 30 degrees about base X back towards the arm (the unit arrives from the
    /// side in that attitude).
    pub fn sim_overrides(self) -> Vec<(&'static str, String)> {
        let mut vars = vec![
            ("FEATHERLIFT_SIM_PAYLOAD", self.payload_file().to_owned()),
            (
                "FEATHERLIFT_SIM_STANDOFF_MM",
                self.standoff_mm().to_string(),
            ),
        ];
        if self == ScenarioName::OnboardUnit {
            vars.push((
                "FEATHERLIFT_SIM_STRUCTURE_FACE_MM",
                "[1475.0, 585.0, 206.0]".into(),
            ));
            vars.push((
                "FEATHERLIFT_SIM_STRUCTURE_FACE_ABC_DEG",
                "[180.0, 0.0, -30.0]".into(),
            ));
        }
        vars
    }

    /// The part's mass in the paper, kg.
    pub fn mass_kg(self) -> f64 {
        match self {
            ScenarioName::CabinPanel => 100.0,
            ScenarioName::OnboardUnit => 46.0,
        }
    }
}

impl std::str::FromStr for ScenarioName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ScenarioName::ALL
            .into_iter()
            .find(|n| n.slug() == s)
            .ok_or_else(|| format!("unknown scenario {s:?}: expected cabin-panel or onboard-unit"))
    }
}

/// How to run a scenario.
#[derive(Debug, Clone)]
pub struct Options {
    /// The server, `http://127.0.0.1:port` (loopback only).
    pub url: String,
    /// The operator who holds the lease and guides.
    pub operator: (String, String),
    /// The engineer who accepts calibrations.
    pub engineer: (String, String),
    /// The folder the report (`report.html`, `record.json`) is written into (created).
    pub results_dir: PathBuf,
    /// Poses per calibration stage (at least 3, not coplanar: the planner chooses them).
    pub calibration_poses: u32,
    /// The unload ramp's duration, s.
    pub unload_duration_s: f64,
    /// The tool origin in the payload's load frame, mm: where the virtual hand pushes so the
    /// push adds no moment (the fixture's height above the payload, negative z).
    pub tool_point_in_payload_mm: [f64; 3],
    /// The structure's face, this far below the payload's mating face at the start pose, mm
    /// (the server's `sim.standoff_mm`).
    pub standoff_mm: f64,
}

impl Options {
    /// The simulated cell's demo accounts, 4 calibration poses, a 6 s unload (the cell takes
    /// 5..=600 s), the shipped fixture (120 mm high) and the default 150 mm stand-off.
    pub fn simulated(url: impl Into<String>, results_dir: impl Into<PathBuf>) -> Options {
        Options {
            url: url.into(),
            operator: ("operator".into(), "operator-demo".into()),
            engineer: ("engineer".into(), "engineer-demo".into()),
            results_dir: results_dir.into(),
            calibration_poses: 4,
            unload_duration_s: 6.0,
            tool_point_in_payload_mm: [0.0, 0.0, -120.0],
            standoff_mm: 150.0,
        }
    }
}

#[cfg(test)]
/// (Tests) the paper's thresholds and the product's defaults.
pub(crate) fn paper_settings() -> featherlift_protocol::settings::Settings {
    featherlift_protocol::settings::Settings {
        force_min_n: 10.0,
        force_max_n: 30.0,
        torque_min_nm: 2.0,
        torque_max_nm: 5.0,
        fit_sigma_factor_k: 0.5,
        fit_min_correlation: 0.95,
        linear_speed_max_mm_per_s: 250.0,
        angular_speed_max_deg_per_s: 30.0,
        filter_cutoff_hz: 15.0,
        deadband_hysteresis_n: 1.0,
        deadband_hysteresis_nm: 0.4,
        deadband_fade_s: 0.1,
        linear_accel_max_mm_per_s2: 500.0,
        linear_jerk_max_mm_per_s3: 5000.0,
        angular_accel_max_deg_per_s2: 60.0,
        angular_jerk_max_deg_per_s3: 600.0,
        locks: Default::default(),
    }
}
