//! The whole report page of a synthetic run: every plot a well-formed SVG carrying its axis
//! labels and ticks, in the page's order; text from the run, the record and the operator
//! escaped.

use super::tests::{parse, sample, settings, stop_cycles, svgs, texts, with_unload};
use super::{Durations, Report, SeatingSummary, StepLog, UnloadSummary, page};
use crate::ScenarioName;
use crate::recorder::Sample;
use featherlift_protocol::WireWrench;
use featherlift_protocol::assembly::{AssemblyEvent, AssemblyRecord, AssemblyResult};
use featherlift_protocol::calibration::{CalibrationResult, Decision, Stage, Verdict};
use featherlift_protocol::loads::MountedLoads;
use std::path::PathBuf;

const HOSTILE_STEP: &str = "<script>alert(1)</script> moved & seated";
const HOSTILE_OPERATOR: &str = "<img src=x onerror=alert(2)>";
const HOSTILE_EVENT: &str = "</td></table><script>alert(3)</script>";
const HOSTILE_FAILURE: &str = "<iframe src=\"http://x\"></iframe>";

/// 0–50 s calibrating, then guiding with a seating from 60 to 90 s (pins in at 70 s, contact
/// from 80 s), then the unload from 90 s.
fn samples() -> Vec<Sample> {
    let samples: Vec<Sample> = (0..=100)
        .map(|i| {
            let t = f64::from(i);
            let mut s = sample(
                t,
                if t < 50.0 {
                    "calibrating"
                } else {
                    "hand_guiding"
                },
            );
            if t >= 50.0 {
                s.external_force_n = Some([0.0, 2.0, 12.0]);
                s.raw_external_force_n = Some([0.5, 2.0, 13.0]);
                s.external_torque_nm = Some([0.1, 0.0, 0.3]);
                s.commanded_speed_mm_per_s = 20.0 - 0.1 * t;
                s.tool_position_mm = Some([1450.0, 0.0, 1100.0 - 5.0 * (t - 50.0)]);
                s.pins_engaged = Some(t >= 70.0);
                s.in_contact = Some(t >= 80.0);
            }
            s
        })
        .collect();
    with_unload(samples)
}

fn calibration() -> CalibrationResult {
    CalibrationResult {
        id: 2,
        stage: Stage::Payload,
        r: 0.99998,
        sigma_n: 0.12,
        sigma_nm: 0.01,
        mass_kg: 100.0,
        com_in_tool_mm: [0.0, 0.0, 135.0],
        offset_in_sensor: WireWrench {
            force_n: [0.0; 3],
            torque_nm: [0.0; 3],
        },
        pose_count: 5,
        residuals_n: vec![0.1, 0.2, 0.15, 0.3, 0.12],
        condition_number: None,
        verdict: Verdict::Valid,
        decision: Decision::Accepted,
        decided_by: Some("engineer".into()),
        at_unix_ms: 0,
        mounted: MountedLoads::default(),
    }
}

fn event(kind: &str, text: String) -> AssemblyEvent {
    AssemblyEvent {
        at_unix_ms: 0,
        kind: kind.into(),
        text,
    }
}

fn report(samples: &[Sample]) -> Report {
    let record = AssemblyRecord {
        id: 7,
        operator: HOSTILE_OPERATOR.into(),
        structure_serial: "SIM-CABIN-001".into(),
        part_number: "cabin-panel".into(),
        part_serial: "SIM-CABIN-PANEL".into(),
        started_at_unix_ms: 0,
        finished_at_unix_ms: Some(1),
        result: Some(AssemblyResult::Aborted),
        remarks: String::new(),
        calibration_id: Some(2),
        settings: settings(),
        settings_checksum: "0".into(),
        peak_force_n: 983.2,
        peak_torque_nm: 119.55,
        unload_curve: Vec::new(),
        events: vec![
            event("step", HOSTILE_EVENT.into()),
            event(
                "stop_cycles",
                serde_json::to_string(&stop_cycles()).unwrap(),
            ),
        ],
        software_version: "0.1.0".into(),
        audit_head: None,
    };
    Report {
        scenario: "cabin-panel".into(),
        html_path: PathBuf::from("report.html"),
        json_path: PathBuf::from("record.json"),
        steps: vec![StepLog {
            t_s: 1.5,
            text: HOSTILE_STEP.into(),
            recorded: true,
        }],
        calibrations: vec![calibration()],
        record,
        sample_count: samples.len(),
        peak_guiding_force_n: 12.2,
        peak_guiding_torque_nm: 0.32,
        seating: SeatingSummary::from_samples(samples, (60.0, 90.0)),
        unload: Some(UnloadSummary {
            part_weight_n: 981.0,
            final_structure_support_n: 981.0,
            final_error_fraction: 0.0,
            max_support_rate_n_per_s: 98.1,
            mean_ramp_rate_n_per_s: 98.1,
            max_support_step_n: 98.1,
        }),
        durations: Durations::default(),
        failure: Some(HOSTILE_FAILURE.into()),
        enabling_lapses: 0,
        resends: Default::default(),
    }
}

#[test]
fn every_plot_is_an_svg_with_its_axis_labels_and_ticks() {
    let samples = samples();
    let report = report(&samples);
    assert!(report.seating.is_some(), "the fixture seats");
    let html = page::page(ScenarioName::CabinPanel, &report, &samples);
    let over = "ms before the last cycle recorded";
    let unload = "s since the unload started";
    let expected = [
        ("external force N (shown within ±2 Fmax)", "s"),
        ("external torque N·m (shown within ±2 Mmax)", "s"),
        ("sensor reading, force N (sensor frame)", "s"),
        ("tool position mm (base frame)", "s"),
        ("commanded tool speed mm/s", "s"),
        ("external force |F| N while seating", "s"),
        ("external torque |M| N·m while seating", "s"),
        ("commanded tool speed mm/s while seating", "s"),
        ("distance to where the seating ended mm", "s"),
        ("fit residual N", "pose"),
        ("support by the arm N", unload),
        ("weight carried N (simulation truth)", unload),
        ("external force N (unfiltered)", over),
        ("external torque N·m (unfiltered)", over),
        ("commanded speed mm/s", over),
    ];
    let plots = svgs(&html);
    assert_eq!(plots.len(), expected.len(), "one <svg> per plot");
    for (svg, (y_label, x_label)) in plots.iter().zip(expected) {
        let elements = parse(svg);
        let texts = texts(&elements);
        assert!(
            texts.contains(&y_label) && texts.contains(&x_label),
            "{y_label} / {x_label}: {texts:?}"
        );
        let ticks = |anchor: &str| {
            elements
                .iter()
                .filter(|e| e.name == "text" && e.get("text-anchor") == anchor)
                .filter(|e| e.text.parse::<f64>().is_ok())
                .count()
        };
        assert!(
            ticks("middle") >= 2 && ticks("end") >= 2,
            "{y_label}: ticks on both axes: {texts:?}"
        );
    }
}

#[test]
fn the_page_escapes_text_from_the_run_and_the_record() {
    let samples = samples();
    let html = page::page(ScenarioName::CabinPanel, &report(&samples), &samples);
    for raw in ["<script", "<img", "<iframe", "</td></table>"] {
        assert!(!html.contains(raw), "{raw} passed unescaped");
    }
    for escaped in [
        "&lt;script&gt;alert(1)&lt;/script&gt; moved &amp; seated",
        "&lt;img src=x onerror=alert(2)&gt;",
        "&lt;/td&gt;&lt;/table&gt;&lt;script&gt;alert(3)&lt;/script&gt;",
        "The run FAILED: &lt;iframe src=&quot;http://x&quot;&gt;&lt;/iframe&gt;",
    ] {
        assert!(html.contains(escaped), "{escaped} missing");
    }
    // The page's own markup is intact: one document, the tables closed.
    assert!(html.starts_with("<!DOCTYPE html><html lang=\"en\">"));
    assert!(html.trim_end().ends_with("</body></html>"));
    assert_eq!(
        html.matches("<table>").count(),
        html.matches("</table>").count()
    );
}
