//! The report's HTML page, from maud templates (compiled with the crate; every spliced value is
//! escaped, only the plots' SVG, drawn by [`super::plots`], goes in as it is): the record's
//! header, the plots over time, the seating, the calibration fits, the unload, the diagnostics,
//! the step log and the record's events with the cycles before each stop.
//!
//! Data flow: [`Report`] + samples ─▶ [`page`] ─▶ one self-contained HTML string.

use super::{Report, plots};
use crate::ScenarioName;
use crate::recorder::Sample;
use featherlift_protocol::assembly::{AssemblyRecord, StopCycles};
use maud::{DOCTYPE, Markup, PreEscaped, html};

const STYLE: &str = "body{font:14px system-ui,sans-serif;margin:2em;max-width:1000px}\
    table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}\
    svg{background:#fafafa;border:1px solid #ddd}";

/// The whole page.
pub fn page(name: ScenarioName, report: &Report, samples: &[Sample]) -> String {
    let r = &report.record;
    let ctx = plots::Context::new(samples, r.settings);
    let (events, stops) = events(r);
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                title { (name.title()) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                h1 { (name.title()) }
                (header(report))
                p {
                    "Every plot over time shares the run's time axis (s since the recording \
                     started); shaded: calibration (yellow), guiding (blue), unload (green), \
                     protective stop (red)."
                }
                h2 { "External wrench over time (tool frame, filtered)" }
                (PreEscaped(plots::wrench_plots(&ctx, samples)))
                h2 { "Sensor reading over time (sensor frame, as measured)" }
                (PreEscaped(plots::sensor_plot(&ctx, samples)))
                h2 { "Tool position and commanded speed over time (base frame)" }
                (PreEscaped(plots::position_plot(&ctx, samples)))
                (seating(report, &ctx, samples))
                (calibrations(report, &ctx))
                (unload(report, samples))
                (diagnostics(samples, report.enabling_lapses))
                (steps(report))
                (events)
                @for cycles in &stops {
                    h2 { "The cycles before the stop" }
                    p {
                        "One point per robot cycle, from the cell's own recording (the plots \
                         above are the 60 Hz telemetry)."
                    }
                    (PreEscaped(plots::stop_cycles_plots(cycles, &r.settings)))
                }
            }
        }
    }
    .into_string()
        + "\n"
}

fn header(report: &Report) -> Markup {
    let r = &report.record;
    let st = &r.settings;
    let result = r
        .result
        .and_then(|v| serde_json::to_value(v).ok())
        .map_or_else(
            || "open (not finished)".to_owned(),
            |v| v.as_str().unwrap_or("?").to_owned(),
        );
    let calibration = r.calibration_id.map_or_else(
        || "no calibration in force at its start".to_owned(),
        |c| format!("calibration {c} in force"),
    );
    html! {
        p {
            "Assembly record " (r.id) ": operator " (r.operator) ", structure "
            (r.structure_serial) ", part " (r.part_number) " / " (r.part_serial) ", result "
            (result) ", " (calibration) ", software " (r.software_version) ". Thresholds F "
            (st.force_min_n) ".." (st.force_max_n) " N, M " (st.torque_min_nm) ".."
            (st.torque_max_nm) " N·m."
        }
        p {
            "Peak external wrench while guiding " (format!("{:.1}", report.peak_guiding_force_n))
            " N, " (format!("{:.2}", report.peak_guiding_torque_nm)) " N·m (telemetry, \
            filtered). Over the whole session the record's peak is "
            (format!("{:.1}", r.peak_force_n)) " N, " (format!("{:.2}", r.peak_torque_nm))
            " N·m: it includes the gravity unload, where the sensor sees the part's weight pass \
            to the structure."
        }
        @if let Some(f) = &report.failure {
            p style="color:#b00;font-weight:bold" { "The run FAILED: " (f) }
        }
    }
}

fn seating(report: &Report, ctx: &plots::Context, samples: &[Sample]) -> Markup {
    let st = &report.record.settings;
    let at = |t: Option<f64>| t.map_or_else(|| "never".to_owned(), |t| format!("at {t:.1} s"));
    html! {
        h2 { "Seating on the locating pins and the face" }
        @match &report.seating {
            Some(s) => {
                p {
                    "From " (format!("{:.1}", s.from_t_s)) " s to " (format!("{:.1}", s.to_t_s))
                    " s (" (format!("{:.1}", s.cell_s)) " s on the cell's clock), "
                    @if s.completed { "ended seated" } @else { b { "did not end seated" } }
                    ". Largest external force " (format!("{:.1}", s.peak_force_n))
                    " N filtered (commanded speed then "
                    (format!("{:.2}", s.speed_at_peak_mm_per_s)) " mm/s), "
                    (format!("{:.1}", s.peak_raw_force_n)) " N unfiltered, against Fmax "
                    (st.force_max_n) " N; largest external torque "
                    (format!("{:.2}", s.peak_torque_nm)) " N·m against Mmax " (st.torque_max_nm)
                    " N·m. First contact with the structure " (at(s.first_contact_t_s))
                    "; every pin in its hole " (at(s.pins_in_t_s)) "."
                }
                (PreEscaped(plots::seating_plots(ctx, samples, s)))
            }
            None => p { b { "The run ended before the seating." } }
        }
    }
}

fn calibrations(report: &Report, ctx: &plots::Context) -> Markup {
    html! {
        h2 { "Calibration fits (paper §2.1)" }
        table {
            tr {
                th { "stage" } th { "mass kg" } th { "centre of mass mm" } th { "R" }
                th { "σ N" } th { "σ N·m" } th { "poses" }
            }
            @for c in &report.calibrations {
                tr {
                    td { (format!("{:?}", c.stage)) }
                    td { (format!("{:.3}", c.mass_kg)) }
                    td { (format!("{:.1?}", c.com_in_tool_mm)) }
                    td { (format!("{:.5}", c.r)) }
                    td { (format!("{:.3}", c.sigma_n)) }
                    td { (format!("{:.3}", c.sigma_nm)) }
                    td { (c.pose_count) }
                }
            }
        }
        @if report.calibrations.is_empty() {
            p { b { "No calibration was accepted in this run." } }
        } @else {
            (PreEscaped(plots::residual_plot(ctx, &report.calibrations)))
        }
    }
}

fn unload(report: &Report, samples: &[Sample]) -> Markup {
    let r = &report.record;
    html! {
        h2 { "Gravity unload (support taken over by the structure)" }
        @match plots::unload_plot(&r.unload_curve, samples) {
            Some(svg) => {
                @if r.unload_curve.is_empty() {
                    p { "The assembly record holds no unload curve; plotted from the telemetry." }
                }
                (PreEscaped(svg))
            }
            None => p {
                b {
                    "No unload took place: the run ended before it ("
                    (report.failure.as_deref().unwrap_or("no unload was started")) ")."
                }
            }
        }
        @if let Some(u) = &report.unload {
            h3 { "Load path (simulation ground truth)" }
            p {
                "At the end the structure carries " (format!("{:.1}", u.final_structure_support_n))
                " N of the part's " (format!("{:.1}", u.part_weight_n)) " N ("
                (format!("{:.3}", u.final_error_fraction * 100.0)) " % off). Largest rate of \
                change of its support " (format!("{:.0}", u.max_support_rate_n_per_s))
                " N/s against the ramp's mean " (format!("{:.0}", u.mean_ramp_rate_n_per_s))
                " N/s; largest step between frames " (format!("{:.1}", u.max_support_step_n))
                " N."
            }
            @if let Some(svg) = plots::support_plot(samples) { (PreEscaped(svg)) }
        }
    }
}

/// The run's health, for an engineer reading a failure: the cell's counters over the run and
/// the telemetry's longest silence (a stalled machine shows there first).
fn diagnostics(samples: &[Sample], enabling_lapses: u32) -> Markup {
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return html! { h2 { "Diagnostics" } p { "No telemetry was recorded." } };
    };
    let names = [
        "late cycles",
        "robot gaps",
        "stale sensor samples",
        "lost sensor samples",
        "holds for late robot states",
        "steps taken again from where the robot held a late reply's cycle",
    ];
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
        .map(|s| super::norm(s.raw_external_force_n))
        .fold(0.0, f64::max);
    let wall_s = last.t_s - first.t_s;
    let cell_s = last.cell_time_s - first.cell_time_s;
    let pace = if wall_s > 0.0 {
        100.0 * cell_s / wall_s
    } else {
        100.0
    };
    html! {
        h2 { "Diagnostics" }
        table {
            tr { th { "counter" } th { "at start" } th { "at end" } }
            @for (i, name) in names.iter().enumerate() {
                tr { td { (name) } td { (first.counters[i]) } td { (last.counters[i]) } }
            }
        }
        p {
            "Telemetry frames " (samples.len()) "; " (gaps) " silences over 100 ms, the longest "
            (format!("{:.0}", gap_s * 1000.0)) " ms at " (format!("{gap_at:.1}")) " s. Largest \
            unfiltered external force while guiding " (format!("{peak_raw:.1}")) " N. The cell's \
            clock advanced " (format!("{cell_s:.1}")) " s in " (format!("{wall_s:.1}"))
            " s of wall time (" (format!("{pace:.0}")) " %: the simulated cell falls behind real \
            time on a loaded machine). The enabling lapsed " (enabling_lapses) " times (a \
            heartbeat late on a loaded machine; each time released and pressed again, the cell \
            stopping any motion under way)."
        }
    }
}

fn steps(report: &Report) -> Markup {
    html! {
        h2 { "Steps" }
        p {
            "t: s since the sequence started; the steps before the assembly session opened (the \
             calibration) are in this log only."
        }
        table {
            tr { th { "t s" } th { "step" } th { "in the record" } }
            @for s in &report.steps {
                tr {
                    td { (format!("{:.1}", s.t_s)) }
                    td { (s.text) }
                    td { @if s.recorded { "yes" } @else { "no" } }
                }
            }
        }
    }
}

/// The record's events; a `stop_cycles` event is listed by its length and returned for plotting.
fn events(r: &AssemblyRecord) -> (Markup, Vec<StopCycles>) {
    let mut stops = Vec::new();
    let rows: Vec<(&str, String)> = r
        .events
        .iter()
        .map(|e| {
            let cycles = (e.kind == "stop_cycles")
                .then(|| serde_json::from_str::<StopCycles>(&e.text).ok())
                .flatten();
            let text = match cycles {
                Some(cycles) => {
                    let text = format!("the last {} cycles: plotted below", cycles.ipoc.len());
                    stops.push(cycles);
                    text
                }
                None => e.text.clone(),
            };
            (e.kind.as_str(), text)
        })
        .collect();
    let markup = html! {
        h2 { "Record events" }
        table {
            tr { th { "kind" } th { "text" } }
            @for (kind, text) in &rows { tr { td { (kind) } td { (text) } } }
        }
    };
    (markup, stops)
}
