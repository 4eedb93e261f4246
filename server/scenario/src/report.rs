//! The report of a scenario run: a self-contained HTML file with inline SVG plots (external
//! wrench over time, the calibration fits' residuals per pose, the unload curve), the step log,
//! and `record.json` (the assembly record, the calibrations and every telemetry sample).
//!
//! Data flow: run data ─▶ [`Report`] (numbers the tests check) ─▶ `svg::line_plot` /
//! `svg::bar_plot` ─▶ `<results_dir>/report.html` + `record.json`.

mod numbers;
mod plots;
mod svg;

pub use numbers::{Durations, SeatingSummary, UnloadSummary};

use crate::recorder::Sample;
use crate::{Options, ScenarioError, ScenarioName};
use featherlift_protocol::assembly::{AssemblyRecord, StopCycles};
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
    let html = html(name, &report, samples);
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

/// The run's health, for an engineer reading a failure: the cell's counters over the run and
/// the telemetry's longest silence (a stalled machine shows there first).
fn diagnostics(samples: &[Sample], enabling_lapses: u32) -> String {
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return "<h2>Diagnostics</h2><p>No telemetry was recorded.</p>".into();
    };
    let names = [
        "late cycles",
        "robot gaps",
        "stale sensor samples",
        "lost sensor samples",
        "holds for late robot states",
        "steps taken again from where the robot held a late reply's cycle",
    ];
    let mut out = String::from(
        "<h2>Diagnostics</h2><table><tr><th>counter</th><th>at start</th><th>at end</th></tr>",
    );
    for (i, name) in names.iter().enumerate() {
        let _ = write!(
            out,
            "<tr><td>{name}</td><td>{}</td><td>{}</td></tr>",
            first.counters[i], last.counters[i]
        );
    }
    let (mut gap_s, mut gap_at, mut gaps) = (0.0f64, 0.0, 0usize);
    for pair in samples.windows(2) {
        let dt = pair[1].t_s - pair[0].t_s;
        if dt > 0.1 {
            gaps += 1;
        }
        if dt > gap_s {
            (gap_s, gap_at) = (dt, pair[0].t_s);
        }
    }
    let peak_raw = samples
        .iter()
        .filter(|s| s.mode == "hand_guiding")
        .map(|s| norm(s.raw_external_force_n))
        .fold(0.0, f64::max);
    let wall_s = last.t_s - first.t_s;
    let cell_s = last.cell_time_s - first.cell_time_s;
    let _ = write!(
        out,
        "</table><p>Telemetry frames {n}; {gaps} silences over 100 ms, the longest {gap_ms:.0} ms at \
         {gap_at:.1} s. Largest unfiltered external force while guiding {peak_raw:.1} N. The \
         cell's clock advanced {cell_s:.1} s in {wall_s:.1} s of wall time ({pace:.0} %: the \
         simulated cell falls behind real time on a loaded machine). The enabling lapsed \
         {enabling_lapses} times (a heartbeat late on a loaded machine; each time released and \
         pressed again, the cell stopping any motion under way).</p>",
        n = samples.len(),
        gap_ms = gap_s * 1000.0,
        pace = if wall_s > 0.0 {
            100.0 * cell_s / wall_s
        } else {
            100.0
        },
    );
    out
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
         <p>Assembly record {id}: operator {op}, structure {ss}, part {pn} / {ps}, result {res}, \
         {cal}, software {ver}. Thresholds F {fmin}..{fmax} N, M {mmin}..{mmax} N·m.</p>\
         <p>Peak external wrench while guiding {gf:.1} N, {gt:.2} N·m (telemetry, filtered). \
         Over the whole session the record's peak is {pf:.1} N, {pt:.2} N·m: it includes the \
         gravity unload, where the sensor sees the part's weight pass to the structure.</p>",
        title = escape(name.title()),
        id = r.id,
        op = escape(&r.operator),
        ss = escape(&r.structure_serial),
        pn = escape(&r.part_number),
        ps = escape(&r.part_serial),
        res = r
            .result
            .and_then(|v| serde_json::to_value(v).ok())
            .map_or_else(
                || "open (not finished)".to_owned(),
                |v| escape(v.as_str().unwrap_or("?"))
            ),
        cal = r.calibration_id.map_or_else(
            || "no calibration in force at its start".to_owned(),
            |c| format!("calibration {c} in force")
        ),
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
    if let Some(f) = &report.failure {
        let _ = write!(
            out,
            "<p style=\"color:#b00;font-weight:bold\">The run FAILED: {}</p>",
            escape(f)
        );
    }
    let ctx = plots::Context::new(samples, r.settings);
    out.push_str(
        "<p>Every plot over time shares the run's time axis (s since the recording started); \
         shaded: calibration (yellow), guiding (blue), unload (green), protective stop (red).</p>",
    );
    out.push_str("<h2>External wrench over time (tool frame, filtered)</h2>");
    out.push_str(&plots::wrench_plots(&ctx, samples));
    out.push_str("<h2>Sensor reading over time (sensor frame, as measured)</h2>");
    out.push_str(&plots::sensor_plot(&ctx, samples));
    out.push_str("<h2>Tool position and commanded speed over time (base frame)</h2>");
    out.push_str(&plots::position_plot(&ctx, samples));
    out.push_str("<h2>Seating on the locating pins and the face</h2>");
    match &report.seating {
        Some(s) => {
            let at =
                |t: Option<f64>| t.map_or_else(|| "never".to_owned(), |t| format!("at {t:.1} s"));
            let _ = write!(
                out,
                "<p>From {:.1} s to {:.1} s ({:.1} s on the cell's clock), {}. Largest external \
                 force {:.1} N filtered (commanded speed then {:.2} mm/s), {:.1} N unfiltered, \
                 against Fmax {} N; largest external torque {:.2} N·m against Mmax {} N·m. First contact with the structure {}; every pin in its hole {}.</p>",
                s.from_t_s,
                s.to_t_s,
                s.cell_s,
                if s.completed {
                    "ended seated"
                } else {
                    "<b>did not end seated</b>"
                },
                s.peak_force_n,
                s.speed_at_peak_mm_per_s,
                s.peak_raw_force_n,
                r.settings.force_max_n,
                s.peak_torque_nm,
                r.settings.torque_max_nm,
                at(s.first_contact_t_s),
                at(s.pins_in_t_s),
            );
            out.push_str(&plots::seating_plots(&ctx, samples, s));
        }
        None => out.push_str("<p><b>The run ended before the seating.</b></p>"),
    }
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
    if report.calibrations.is_empty() {
        out.push_str("<p><b>No calibration was accepted in this run.</b></p>");
    } else {
        out.push_str(&plots::residual_plot(&ctx, &report.calibrations));
    }
    out.push_str("<h2>Gravity unload (support taken over by the structure)</h2>");
    match plots::unload_plot(&r.unload_curve, samples) {
        Some(svg) => {
            if r.unload_curve.is_empty() {
                out.push_str(
                    "<p>The assembly record holds no unload curve; plotted from the telemetry.</p>",
                );
            }
            out.push_str(&svg);
        }
        None => {
            let _ = write!(
                out,
                "<p><b>No unload took place: the run ended before it ({}).</b></p>",
                escape(report.failure.as_deref().unwrap_or("no unload was started"))
            );
        }
    }
    if let Some(u) = &report.unload {
        let _ = write!(
            out,
            "<h3>Load path (simulation ground truth)</h3><p>At the end the structure carries \
             {:.1} N of the part's {:.1} N ({:.3} % off). Largest rate of change of its support \
             {:.0} N/s against the ramp's mean {:.0} N/s; largest step between frames {:.1} N.</p>",
            u.final_structure_support_n,
            u.part_weight_n,
            u.final_error_fraction * 100.0,
            u.max_support_rate_n_per_s,
            u.mean_ramp_rate_n_per_s,
            u.max_support_step_n
        );
        if let Some(svg) = plots::support_plot(samples) {
            out.push_str(&svg);
        }
    }
    out.push_str(&diagnostics(samples, report.enabling_lapses));
    out.push_str(
        "<h2>Steps</h2><p>t: s since the sequence started; the steps before the assembly \
         session opened (the calibration) are in this log only.</p>\
         <table><tr><th>t s</th><th>step</th><th>in the record</th></tr>",
    );
    for s in &report.steps {
        let _ = write!(
            out,
            "<tr><td>{:.1}</td><td>{}</td><td>{}</td></tr>",
            s.t_s,
            escape(&s.text),
            if s.recorded { "yes" } else { "no" }
        );
    }
    out.push_str("</table><h2>Record events</h2><table><tr><th>kind</th><th>text</th></tr>");
    let mut stops = Vec::new();
    for e in &r.events {
        let cycles = (e.kind == "stop_cycles")
            .then(|| serde_json::from_str::<StopCycles>(&e.text).ok())
            .flatten();
        let text = match cycles {
            Some(cycles) => {
                stops.push(cycles);
                format!(
                    "the last {} cycles: plotted below",
                    stops[stops.len() - 1].ipoc.len()
                )
            }
            None => e.text.clone(),
        };
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td></tr>",
            escape(&e.kind),
            escape(&text)
        );
    }
    out.push_str("</table>");
    for cycles in &stops {
        out.push_str(
            "<h2>The cycles before the stop</h2><p>One point per robot cycle, from the cell's \
             own recording (the plots above are the 60 Hz telemetry).</p>",
        );
        out.push_str(&plots::stop_cycles_plots(cycles, &r.settings));
    }
    out.push_str("</body></html>\n");
    out
}
