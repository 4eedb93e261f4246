//! The report of a scenario run: a self-contained HTML file with inline SVG plots (external
//! wrench over time, the calibration fits' residuals per pose, the unload curve), the step log,
//! and `record.json` (the assembly record, the calibrations and every telemetry sample).
//!
//! Data flow: run data ─▶ [`Report`] (numbers the tests check) ─▶ `svg::line_plot` /
//! `svg::bar_plot` ─▶ `results/<scenario>-<unix ms>/report.html` + `record.json`.

mod svg;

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
}

fn norm(v: Option<[f64; 3]>) -> f64 {
    v.map_or(0.0, |[x, y, z]| (x * x + y * y + z * z).sqrt())
}

/// Builds the report and writes it under `options.results_dir`.
pub fn write(
    name: ScenarioName,
    options: &Options,
    steps: &[StepLog],
    calibrations: &[CalibrationResult],
    record: &AssemblyRecord,
    samples: &[Sample],
) -> Result<Report, ScenarioError> {
    let guiding = samples.iter().filter(|s| s.mode == "hand_guiding");
    let (mut peak_f, mut peak_t) = (0.0f64, 0.0f64);
    for s in guiding {
        peak_f = peak_f.max(norm(s.external_force_n));
        peak_t = peak_t.max(norm(s.external_torque_nm));
    }
    let dir = options
        .results_dir
        .join(format!("{}-{}", name.slug(), record.started_at_unix_ms));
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
    };
    let html = html(name, &report, samples);
    save(&report.html_path, html.as_bytes())?;
    let json = serde_json::json!({ "report": &report, "samples": samples });
    save(&report.json_path, json.to_string().as_bytes())?;
    Ok(report)
}

fn save(path: &Path, bytes: &[u8]) -> Result<(), ScenarioError> {
    std::fs::write(path, bytes).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Escapes text for HTML.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn html(name: ScenarioName, report: &Report, samples: &[Sample]) -> String {
    let mut out = String::new();
    let r = &report.record;
    let _ = write!(
        out,
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\
         <style>body{{font:14px system-ui,sans-serif;margin:2em;max-width:1000px}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 8px;text-align:left}}\
         svg{{background:#fafafa;border:1px solid #ddd}}</style></head><body><h1>{title}</h1>\
         <p>Assembly record {id}: operator {op}, structure {ss}, part {pn} / {ps}, result {res:?}, \
         software {ver}. Peak force {pf:.1} N, peak torque {pt:.2} N·m (record); while guiding \
         {gf:.1} N, {gt:.2} N·m (telemetry). Thresholds F {fmin}..{fmax} N, M {mmin}..{mmax} N·m.</p>",
        title = escape(name.title()),
        id = r.id,
        op = escape(&r.operator),
        ss = escape(&r.structure_serial),
        pn = escape(&r.part_number),
        ps = escape(&r.part_serial),
        res = r.result,
        ver = escape(&r.software_version),
        pf = r.peak_force_n,
        pt = r.peak_torque_nm,
        gf = report.peak_guiding_force_n,
        gt = report.peak_guiding_torque_nm,
        fmin = r.settings.force_min_n,
        fmax = r.settings.force_max_n,
        mmin = r.settings.torque_min_nm,
        mmax = r.settings.torque_max_nm,
    );
    out.push_str("<h2>External wrench over time (tool frame, filtered)</h2>");
    out.push_str(&svg::wrench_plots(samples));
    out.push_str("<h2>Tool position over time (base frame)</h2>");
    out.push_str(&svg::position_plot(samples));
    out.push_str("<h2>Calibration fits (paper §2.1)</h2><table><tr><th>stage</th><th>mass kg</th>\
                  <th>centre of mass mm</th><th>R</th><th>σ N</th><th>σ N·m</th><th>poses</th></tr>");
    for c in &report.calibrations {
        let _ = write!(
            out,
            "<tr><td>{:?}</td><td>{:.3}</td><td>{:.1?}</td><td>{:.5}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>",
            c.stage, c.mass_kg, c.com_in_tool_mm, c.r, c.sigma_n, c.sigma_nm, c.pose_count
        );
    }
    out.push_str("</table>");
    out.push_str(&svg::residual_plot(&report.calibrations));
    out.push_str("<h2>Gravity unload (support taken over by the structure)</h2>");
    out.push_str(&svg::unload_plot(&r.unload_curve));
    out.push_str("<h2>Steps</h2><table><tr><th>t s</th><th>step</th></tr>");
    for s in &report.steps {
        let _ = write!(
            out,
            "<tr><td>{:.1}</td><td>{}</td></tr>",
            s.t_s,
            escape(&s.text)
        );
    }
    out.push_str("</table><h2>Record events</h2><table><tr><th>kind</th><th>text</th></tr>");
    for e in &r.events {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td></tr>",
            escape(&e.kind),
            escape(&e.text)
        );
    }
    out.push_str("</table></body></html>\n");
    out
}
