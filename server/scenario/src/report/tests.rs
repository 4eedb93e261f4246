//! The report's plots and page: lines, ticks, bands, references and clipping as drawn; the plots
//! over time on the run's axis; every plot of a whole page a well-formed SVG carrying its axis
//! labels; hostile text escaped.

use super::chart::{Band, LEFT_PX, Plot, RIGHT_PX, SIZE_PX, Series, TOP_PX, label};
use super::plots::*;
use crate::recorder::Sample;
use featherlift_protocol::assembly::StopCycles;
use featherlift_protocol::settings::Settings;
use plotters::style::RGBColor;

/// One SVG element as parsed: its name, attributes and text.
#[derive(Debug, Default)]
pub(super) struct Element {
    pub name: String,
    attributes: Vec<(String, String)>,
    pub text: String,
}

impl Element {
    pub fn get(&self, name: &str) -> &str {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map_or("", |(_, v)| v.as_str())
    }

    fn points(&self) -> Vec<(f64, f64)> {
        self.get("points")
            .split_whitespace()
            .filter_map(|p| p.split_once(','))
            .map(|(x, y)| (x.parse().unwrap(), y.parse().unwrap()))
            .collect()
    }
}

/// Parses one `<svg>` as XML (every element closed where it was opened), in document order.
pub(super) fn parse(svg: &str) -> Vec<Element> {
    let mut elements: Vec<Element> = Vec::new();
    let mut open: Vec<(String, usize)> = Vec::new();
    for token in xmlparser::Tokenizer::from(svg) {
        match token.unwrap_or_else(|e| panic!("not XML: {e}\n{svg}")) {
            xmlparser::Token::ElementStart { local, .. } => elements.push(Element {
                name: local.to_string(),
                ..Element::default()
            }),
            xmlparser::Token::Attribute { local, value, .. } => {
                let last = elements.last_mut().unwrap();
                last.attributes.push((local.to_string(), value.to_string()));
            }
            xmlparser::Token::ElementEnd { end, .. } => match end {
                xmlparser::ElementEnd::Open => {
                    let last = elements.len() - 1;
                    open.push((elements[last].name.clone(), last));
                }
                xmlparser::ElementEnd::Close(_, local) => {
                    let (name, _) = open.pop().expect("a close without an open");
                    assert_eq!(name, local.as_str(), "mis-nested in {svg}");
                }
                xmlparser::ElementEnd::Empty => {}
            },
            xmlparser::Token::Text { text } => {
                if let Some((_, i)) = open.last() {
                    elements[*i].text.push_str(text.as_str().trim());
                }
            }
            _ => {}
        }
    }
    assert!(open.is_empty(), "unclosed {open:?}");
    assert_eq!(elements.first().map(|e| e.name.as_str()), Some("svg"));
    elements
}

pub(super) fn texts(elements: &[Element]) -> Vec<&str> {
    elements
        .iter()
        .filter(|e| e.name == "text")
        .map(|e| e.text.as_str())
        .collect()
}

/// Every `<svg>…</svg>` in `html`, in order.
pub(super) fn svgs(html: &str) -> Vec<&str> {
    html.match_indices("<svg")
        .map(|(at, _)| {
            let end = html[at..].find("</svg>").expect("a closed <svg>");
            &html[at..at + end + "</svg>".len()]
        })
        .collect()
}

/// The polylines of the series drawn in `colour` (the axes, ticks and references are grey).
fn lines<'e>(elements: &'e [Element], colour: &str) -> Vec<&'e Element> {
    elements
        .iter()
        .filter(|e| e.name == "polyline" && e.get("stroke").eq_ignore_ascii_case(colour))
        .collect()
}

/// The pixel of `x` on a plot's x axis from `x0` to `x1`.
fn x_px(x: f64, (x0, x1): (f64, f64)) -> f64 {
    f64::from(LEFT_PX) + (x - x0) / (x1 - x0) * f64::from(SIZE_PX.0 - LEFT_PX - RIGHT_PX)
}

const RED: &str = "#C0392B";

#[test]
fn a_line_plot_draws_every_finite_point_and_breaks_on_gaps() {
    let s = Series {
        name: "a<b",
        points: vec![
            Some((0.0, 1.0)),
            Some((1.0, 2.0)),
            None,
            Some((2.0, f64::NAN)),
            Some((3.0, 0.0)),
        ],
    };
    let svg = Plot::new("s", "N", vec![s]).render();
    let elements = parse(&svg);
    let runs: Vec<usize> = lines(&elements, RED)
        .iter()
        .map(|l| l.points().len())
        .collect();
    assert_eq!(runs, [2, 1], "two pen-down runs, one segment in the first");
    assert!(svg.contains("a&lt;b"), "legend escaped");
    assert!(!svg.contains("NaN"));
}

#[test]
fn tick_labels_are_round_numbers_inside_the_range() {
    let mut p = Plot::new(
        "s",
        "N",
        vec![Series {
            name: "F",
            points: vec![Some((0.0, -7.2)), Some((104.5, 16.7))],
        }],
    );
    p.x_range = Some((0.0, 104.5));
    p.y_clip = Some((-7.2, 16.7));
    let elements = parse(&p.render());
    let ticks = |anchor: &str| -> Vec<f64> {
        elements
            .iter()
            .filter(|e| e.name == "text" && e.get("text-anchor") == anchor)
            .filter_map(|e| e.text.parse().ok())
            .collect()
    };
    assert_eq!(ticks("middle"), [0.0, 20.0, 40.0, 60.0, 80.0, 100.0], "x");
    assert_eq!(ticks("end"), [-5.0, 0.0, 5.0, 10.0, 15.0], "y");
    assert_eq!(label(0.6000000000000001), "0.6");
    assert_eq!(label(0.25), "0.25");
    assert_eq!(label(250.0), "250");
    assert_eq!(label(-5.0), "-5");
}

#[test]
fn a_shared_range_bands_and_references_are_drawn() {
    let mut p = Plot::new(
        "s",
        "N",
        vec![Series {
            name: "F",
            points: vec![Some((50.0, 1.0)), Some((60.0, 2.0))],
        }],
    );
    p.x_range = Some((0.0, 100.0));
    p.references.push(("Fmax 30 N".into(), 30.0));
    p.bands.push(Band {
        from: 10.0,
        to: 40.0,
        colour: RGBColor(0xff, 0xdd, 0xee),
        label: "calibrating",
    });
    let elements = parse(&p.render());
    // The first point sits half way along the axis, not at its start.
    let first = lines(&elements, RED)[0].points()[0];
    assert!(
        (first.0 - x_px(50.0, (0.0, 100.0))).abs() <= 1.5,
        "{first:?}"
    );
    let dashes = lines(&elements, "#888888");
    assert!(dashes.len() > 20, "a dashed line: {}", dashes.len());
    let band = elements.iter().find(|e| e.name == "rect").expect("a band");
    assert_eq!(band.get("fill"), "#FFDDEE");
    let width: f64 = band.get("width").parse().unwrap();
    assert!((width - 0.3 * 812.0).abs() < 2.0, "{width}");
    let texts = texts(&elements);
    assert!(texts.contains(&"Fmax 30 N") && texts.contains(&"calibrating"));
}

#[test]
fn a_clipped_plot_draws_large_values_at_its_edge_and_crowded_labels_apart() {
    let mut p = Plot::new(
        "s",
        "N",
        vec![Series {
            name: "F",
            points: vec![Some((0.0, 12.0)), Some((1.0, 980.0))],
        }],
    );
    p.y_clip = Some((-60.0, 60.0));
    p.references = vec![("Fmin 10 N".into(), 10.0), ("Fmax 30 N".into(), 30.0)];
    let elements = parse(&p.render());
    // 980 N is drawn at the top edge, not off the plot.
    let last = *lines(&elements, RED)[0].points().last().unwrap();
    assert!((last.1 - f64::from(TOP_PX)).abs() <= 1.0, "{last:?}");
    assert!(
        !texts(&elements).contains(&"1000"),
        "no tick beyond the clip"
    );
    let anchor = |name: &str| {
        elements
            .iter()
            .find(|e| e.name == "text" && e.text == name)
            .map(|e| e.get("text-anchor").to_owned())
    };
    // 20 N apart is 29 px on this axis: both labels at the right end.
    assert_eq!(anchor("Fmin 10 N").as_deref(), Some("end"));
    assert_eq!(anchor("Fmax 30 N").as_deref(), Some("end"));
    // 1 N apart (a plot of hundreds of newtons): the second label goes to the left end.
    p.y_clip = Some((-1000.0, 1000.0));
    let elements = parse(&p.render());
    let crowded = elements
        .iter()
        .find(|e| e.name == "text" && e.text == "Fmax 30 N")
        .unwrap();
    assert_eq!(crowded.get("text-anchor"), "start");
    // A clip that is no range is ignored (the data's range is shown), never a panic.
    for clip in [(60.0, -60.0), (5.0, 5.0), (f64::NAN, 1.0)] {
        p.y_clip = Some(clip);
        let elements = parse(&p.render());
        assert!(texts(&elements).contains(&"800"), "{clip:?}");
    }
}

pub(super) fn sample(t_s: f64, mode: &str) -> Sample {
    Sample {
        t_s,
        mode: mode.into(),
        external_force_n: None,
        external_torque_nm: None,
        raw_external_force_n: None,
        sensor_force_n: Some([0.0, 0.0, -176.5]),
        sensor_torque_nm: Some([0.0; 3]),
        commanded_speed_mm_per_s: 0.0,
        cell_time_s: t_s,
        counters: [0; 6],
        in_contact: None,
        pins_engaged: None,
        tool_position_mm: Some([1450.0, 0.0, 1100.0]),
        tool_abc_deg: None,
        unload_target_n: None,
        unload_measured_n: None,
        structure_support_n: None,
        arm_support_n: None,
    }
}

pub(super) fn settings() -> Settings {
    crate::paper_settings()
}

/// A run that calibrates for 50 s (no external estimate yet), then guides until 100 s.
fn run() -> Vec<Sample> {
    (0..=100)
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
                s.external_force_n = Some([0.0, 0.0, 12.0]);
                s.external_torque_nm = Some([0.0; 3]);
            }
            s
        })
        .collect()
}

#[test]
fn plots_over_time_share_the_run_axis_from_zero() {
    let samples = run();
    let ctx = Context::new(&samples, settings());
    assert_eq!(ctx.x_range, (0.0, 100.0));
    let labels: Vec<_> = ctx.bands.iter().map(|b| (b.label, b.from, b.to)).collect();
    assert_eq!(
        labels,
        vec![("calibration", 0.0, 50.0), ("guiding", 50.0, 100.0)]
    );
    let wrench = wrench_plots(&ctx, &samples);
    let force = parse(svgs(&wrench)[0]);
    // The estimate starts half way along the axis (at 50 s), not at its left end.
    let first = lines(&force, RED)[0].points()[0];
    assert!(
        (first.0 - x_px(50.0, (0.0, 100.0))).abs() <= 1.5,
        "{first:?}"
    );
    assert!(wrench.contains("Fmax 30 N") && wrench.contains("Mmax 5 N·m"));
    // The sensor reading is there from the first frame.
    let sensor = parse(&sensor_plot(&ctx, &samples));
    let first = lines(&sensor, RED)[0].points()[0];
    assert!(
        (first.0 - f64::from(LEFT_PX)).abs() <= 1.0,
        "from t = 0: {first:?}"
    );
}

/// `samples` unloading from 90 s on: the target and measured support falling, the structure
/// taking the weight.
pub(super) fn with_unload(mut samples: Vec<Sample>) -> Vec<Sample> {
    for (i, s) in samples.iter_mut().enumerate().skip(90) {
        s.mode = "unloading".into();
        s.unload_target_n = Some(981.0 - 98.1 * (i - 90) as f64);
        s.unload_measured_n = Some(980.0 - 98.1 * (i - 90) as f64);
        s.structure_support_n = Some(98.1 * (i - 90) as f64);
        s.arm_support_n = Some(981.0 - 98.1 * (i - 90) as f64);
    }
    samples
}

#[test]
fn the_unload_plot_falls_back_on_telemetry_and_is_absent_without_an_unload() {
    let samples = run();
    assert!(unload_plot(&[], &samples).is_none());
    assert!(support_plot(&samples).is_none());
    let with_unload = with_unload(samples);
    let svg = unload_plot(&[], &with_unload).expect("from the telemetry");
    let elements = parse(&svg);
    assert_eq!(lines(&elements, RED).len(), 1, "target");
    assert_eq!(lines(&elements, "#27AE60").len(), 1, "measured");
    assert!(support_plot(&with_unload).is_some());
}

pub(super) fn stop_cycles() -> StopCycles {
    let n = 250;
    let mut c = StopCycles::default();
    for i in 0..n {
        c.ipoc.push(1000 + 4 * i as u64);
        c.t_ms.push(-4.0 * (n - 1 - i) as f64);
        c.external_force_n
            .push(Some(if i == n - 2 { 32.3 } else { 18.0 }));
        c.external_torque_nm.push(Some(3.0));
        c.commanded_speed_mm_per_s.push(22.0);
        c.sample_age_ms.push(Some(0.2));
        c.samples.push(28);
        c.late_holds.push(u64::from(i == 100));
        c.late_replies.push(0);
        c.jolt.push(0);
    }
    c
}

#[test]
fn the_cycles_before_a_stop_plot_the_limits_and_flag_the_late_cycles() {
    let html = stop_cycles_plots(&stop_cycles(), &settings());
    assert_eq!(html.matches("<svg").count(), 3, "force, torque, speed");
    assert!(html.contains("Fmax 30 N") && html.contains("Mmax 5 N·m"));
    // One late state: its band on each plot; no missed reply, no jolt.
    let html = html.to_lowercase();
    assert_eq!(html.matches("fill=\"#f5b7b1\"").count(), 3);
    assert!(!html.contains("#fad7a0") && !html.contains("#d5d8dc"));
    assert!(html.contains("(red: at -596 ms)") && html.contains("(orange: none)"));
}
