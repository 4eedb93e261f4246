//! The report of a scenario run: a self-contained HTML file with inline SVG plots (external
//! wrench over time, the calibration fits' residuals per pose, the unload curve), the step log,
//! and `record.json` (the assembly record, the calibrations and every telemetry sample).
//!
//! Data flow: run data ─▶ [`Report`] (numbers the tests check) ─▶ `plots` (plotters, SVG) ─▶
//! `page` (maud, escaped HTML) ─▶ `<results_dir>/report.html` + `record.json`.

mod chart;
mod numbers;
mod page;
#[cfg(test)]
mod page_tests;
mod plots;
#[cfg(test)]
mod tests;

pub use numbers::{Durations, SeatingSummary, UnloadSummary};

use crate::recorder::Sample;
use crate::{Options, ScenarioError, ScenarioName};
use featherlift_protocol::assembly::AssemblyRecord;
use featherlift_protocol::calibration::CalibrationResult;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One step as the runner did it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StepLog {
    /// Since the start of the sequence, s.
    pub t_s: f64,
    /// What was done.
    pub text: String,
    /// Written into the assembly record (false: before its session opened).
    pub recorded: bool,
}

/// The outcome of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    /// Which scenario (slug).
    pub scenario: String,
    /// `report.html`.
    pub html_path: PathBuf,
    /// `record.json`.
    pub json_path: PathBuf,
    /// The steps.
    pub steps: Vec<StepLog>,
    /// The accepted calibrations, in order (fixture, payload).
    pub calibrations: Vec<CalibrationResult>,
    /// The assembly record as the server keeps it.
    pub record: AssemblyRecord,
    /// Telemetry frames recorded.
    pub sample_count: usize,
    /// Largest filtered external force seen while guiding, N.
    pub peak_guiding_force_n: f64,
    /// Largest filtered external torque seen while guiding, N·m.
    pub peak_guiding_torque_nm: f64,
    /// The seating onto the pins and the face (None: not reached).
    pub seating: Option<SeatingSummary>,
    /// The unload as the simulated structure felt it (None without simulation truth).
    pub unload: Option<UnloadSummary>,
    /// Wall time of the phases.
    pub durations: Durations,
    /// Why the run failed (None: it completed).
    pub failure: Option<String>,
    /// How often the enabling lapsed (a late heartbeat) and was pressed again.
    pub enabling_lapses: u32,
    /// Commands sent again after `no_answer` or `data_not_fresh`.
    pub resends: crate::client::Resends,
}

impl Report {
    /// A few lines for a terminal: the calibrations, the unload, the durations, the files.
    pub fn summary(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{}: assembly record {} ({}, calibration {}), {} telemetry frames",
            self.scenario,
            self.record.id,
            self.record
                .result
                .and_then(|r| serde_json::to_value(r).ok())
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_else(|| "open".into()),
            self.record
                .calibration_id
                .map_or_else(|| "none".into(), |c| c.to_string()),
            self.sample_count
        );
        for c in &self.calibrations {
            let _ = writeln!(
                out,
                "  {:?} calibration: {:.3} kg, centre of mass {:.1?} mm (tool), R {:.5}, sigma {:.3} N / {:.3} N·m, {} poses",
                c.stage, c.mass_kg, c.com_in_tool_mm, c.r, c.sigma_n, c.sigma_nm, c.pose_count
            );
        }
        if let Some(s) = &self.seating {
            let _ = writeln!(
                out,
                "  seating: {:.1} s on the cell's clock ({}), peak external force {:.1} N filtered at {:.2} mm/s commanded, {:.1} N unfiltered, peak torque {:.2} N·m",
                s.cell_s,
                if s.completed { "seated" } else { "not seated" },
                s.peak_force_n,
                s.speed_at_peak_mm_per_s,
                s.peak_raw_force_n,
                s.peak_torque_nm
            );
        }
        if let Some(u) = &self.unload {
            let _ = writeln!(
                out,
                "  unload: structure carries {:.1} N of {:.1} N ({:.3} % off), largest support rate {:.0} N/s (ramp mean {:.0} N/s), largest step {:.1} N",
                u.final_structure_support_n,
                u.part_weight_n,
                u.final_error_fraction * 100.0,
                u.max_support_rate_n_per_s,
                u.mean_ramp_rate_n_per_s,
                u.max_support_step_n
            );
        }
        let d = &self.durations;
        let _ = writeln!(
            out,
            "  peak guiding force {:.1} N, torque {:.2} N·m; durations (wall): total {:.1} s ({:.1} s on the cell's clock), calibration {:.1} s, guiding {:.1} s, unload {:.1} s",
            self.peak_guiding_force_n,
            self.peak_guiding_torque_nm,
            d.total_s,
            d.cell_s,
            d.calibration_s,
            d.guiding_s,
            d.unload_s
        );
        let _ = writeln!(
            out,
            "  enabling lapses (each pressed again) {}; commands sent again after no_answer {}, \
             after data_not_fresh {}",
            self.enabling_lapses, self.resends.no_answer, self.resends.data_not_fresh
        );
        let _ = writeln!(out, "  report {}", self.html_path.display());
        out
    }
}

fn norm(v: Option<[f64; 3]>) -> f64 {
    v.map_or(0.0, |[x, y, z]| (x * x + y * y + z * z).sqrt())
}

/// What the runner kept of a run, besides the record and the telemetry.
#[derive(Debug, Clone, Copy)]
pub struct RunLog<'a> {
    /// The steps, in order.
    pub steps: &'a [StepLog],
    /// The accepted calibrations, in order.
    pub calibrations: &'a [CalibrationResult],
    /// The seating's stretch on the cell's clock, s (end infinite: it did not end seated).
    pub seating: Option<(f64, f64)>,
    /// How often the enabling was found lapsed (a late heartbeat) and pressed again.
    pub enabling_lapses: u32,
    /// Commands sent again after `no_answer` or `data_not_fresh`.
    pub resends: crate::client::Resends,
}

/// Builds the report and writes it into the folder `options.results_dir` (created).
pub fn write(
    name: ScenarioName,
    options: &Options,
    log: RunLog<'_>,
    record: &AssemblyRecord,
    samples: &[Sample],
    failure: Option<&str>,
) -> Result<Report, ScenarioError> {
    let RunLog {
        steps,
        calibrations,
        seating,
        enabling_lapses,
        resends,
    } = log;
    let guiding = samples.iter().filter(|s| s.mode == "hand_guiding");
    let (mut peak_f, mut peak_t) = (0.0f64, 0.0f64);
    for s in guiding {
        peak_f = peak_f.max(norm(s.external_force_n));
        peak_t = peak_t.max(norm(s.external_torque_nm));
    }
    let dir = options.results_dir.clone();
    std::fs::create_dir_all(&dir).map_err(|source| ScenarioError::Io {
        path: dir.clone(),
        source,
    })?;
    let report = Report {
        scenario: name.slug().into(),
        html_path: dir.join("report.html"),
        json_path: dir.join("record.json"),
        steps: steps.to_vec(),
        calibrations: calibrations.to_vec(),
        record: record.clone(),
        sample_count: samples.len(),
        peak_guiding_force_n: peak_f,
        peak_guiding_torque_nm: peak_t,
        seating: seating.and_then(|w| SeatingSummary::from_samples(samples, w)),
        unload: UnloadSummary::from_samples(
            samples,
            part_weight_n(name, calibrations),
            options.unload_duration_s,
        ),
        durations: Durations::from_samples(samples),
        failure: failure.map(str::to_owned),
        enabling_lapses,
        resends,
    };
    let html = page::page(name, &report, samples);
    save(&report.html_path, html.as_bytes())?;
    let json = serde_json::json!({ "report": &report, "samples": samples });
    save(&report.json_path, json.to_string().as_bytes())?;
    Ok(report)
}

/// The calibrated payload's weight (the unload's target), else the paper's mass.
fn part_weight_n(name: ScenarioName, calibrations: &[CalibrationResult]) -> f64 {
    let mass_kg = calibrations
        .iter()
        .rfind(|c| c.stage == featherlift_protocol::calibration::Stage::Payload)
        .map_or(name.mass_kg(), |c| c.mass_kg);
    mass_kg * featherlift_core::STANDARD_GRAVITY_M_PER_S2
}

fn save(path: &Path, bytes: &[u8]) -> Result<(), ScenarioError> {
    std::fs::write(path, bytes).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}
