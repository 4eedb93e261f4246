//! Inline SVG plots for the report: line plots of series over a shared x axis, bar plots.
//! Plain strings, no dependencies; every number is checked finite before it is drawn.

use crate::recorder::Sample;
use featherlift_protocol::assembly::UnloadPoint;
use featherlift_protocol::calibration::CalibrationResult;
use std::fmt::Write as _;

const W: f64 = 900.0;
const H: f64 = 240.0;
const PAD: f64 = 48.0;
const COLOURS: [&str; 4] = ["#c0392b", "#27ae60", "#2c6fbb", "#7f5aa6"];

/// A named series of (x, y) points; None breaks the line.
pub struct Series<'a> {
    /// Legend.
    pub name: &'a str,
    /// Points.
    pub points: Vec<Option<(f64, f64)>>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    }
}

/// A line plot with axes, tick labels at the ends and a legend.
pub fn line_plot(x_label: &str, y_label: &str, series: &[Series<'_>]) -> String {
    let all = || series.iter().flat_map(|s| s.points.iter().flatten());
    let (x0, x1) = range(all().map(|p| p.0));
    let (y0, y1) = range(all().map(|p| p.1));
    let sx = |x: f64| PAD + (x - x0) / (x1 - x0) * (W - 2.0 * PAD);
    let sy = |y: f64| H - PAD + (y0 - y) / (y1 - y0) * (H - 2.0 * PAD);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\">"
    );
    let _ = write!(
        out,
        "<line x1=\"{PAD}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"#333\"/><line x1=\"{PAD}\" y1=\"{PAD}\" x2=\"{PAD}\" y2=\"{b}\" stroke=\"#333\"/>\
         <text x=\"{PAD}\" y=\"{lb}\" font-size=\"11\">{x0:.1}</text><text x=\"{r}\" y=\"{lb}\" font-size=\"11\" text-anchor=\"end\">{x1:.1} {xl}</text>\
         <text x=\"4\" y=\"{b}\" font-size=\"11\">{y0:.1}</text><text x=\"4\" y=\"{t}\" font-size=\"11\">{y1:.1}</text>\
         <text x=\"4\" y=\"14\" font-size=\"12\">{yl}</text>",
        b = H - PAD,
        r = W - PAD,
        lb = H - PAD + 16.0,
        t = PAD + 4.0,
        xl = super::escape(x_label),
        yl = super::escape(y_label),
    );
    if y0 < 0.0 && y1 > 0.0 {
        let _ = write!(
            out,
            "<line x1=\"{PAD}\" y1=\"{z}\" x2=\"{r}\" y2=\"{z}\" stroke=\"#bbb\" stroke-dasharray=\"4 3\"/>",
            z = sy(0.0),
            r = W - PAD
        );
    }
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let mut d = String::new();
        let mut pen_down = false;
        for p in &s.points {
            match p {
                Some((x, y)) if x.is_finite() && y.is_finite() => {
                    let _ = write!(
                        d,
                        "{}{:.1},{:.1} ",
                        if pen_down { 'L' } else { 'M' },
                        sx(*x),
                        sy(*y)
                    );
                    pen_down = true;
                }
                _ => pen_down = false,
            }
        }
        let _ = write!(
            out,
            "<path d=\"{d}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.3\"/>\
             <text x=\"{lx}\" y=\"{ly}\" font-size=\"12\" fill=\"{colour}\">{name}</text>",
            lx = W - PAD - 150.0 + 50.0 * (i as f64 % 3.0),
            ly = 16.0 + 14.0 * (i as f64 / 3.0).floor(),
            name = super::escape(s.name),
        );
    }
    out.push_str("</svg>");
    out
}

fn component(samples: &[Sample], pick: impl Fn(&Sample) -> Option<f64>) -> Vec<Option<(f64, f64)>> {
    samples
        .iter()
        .map(|s| pick(s).map(|v| (s.t_s, v)))
        .collect()
}

/// Force and torque of the filtered external wrench over time.
pub fn wrench_plots(samples: &[Sample]) -> String {
    let f = |i: usize| component(samples, move |s| s.external_force_n.map(|v| v[i]));
    let t = |i: usize| component(samples, move |s| s.external_torque_nm.map(|v| v[i]));
    let forces = [
        Series {
            name: "Fx",
            points: f(0),
        },
        Series {
            name: "Fy",
            points: f(1),
        },
        Series {
            name: "Fz",
            points: f(2),
        },
    ];
    let torques = [
        Series {
            name: "Mx",
            points: t(0),
        },
        Series {
            name: "My",
            points: t(1),
        },
        Series {
            name: "Mz",
            points: t(2),
        },
    ];
    line_plot("s", "force N", &forces) + &line_plot("s", "torque N·m", &torques)
}

/// Tool position over time.
pub fn position_plot(samples: &[Sample]) -> String {
    let p = |i: usize| component(samples, move |s| s.tool_position_mm.map(|v| v[i]));
    let series = [
        Series {
            name: "x",
            points: p(0),
        },
        Series {
            name: "y",
            points: p(1),
        },
        Series {
            name: "z",
            points: p(2),
        },
    ];
    line_plot("s", "tool position mm", &series)
}

/// The residual force of each calibration pose, per stage (the fit's quality, paper §2.3).
pub fn residual_plot(calibrations: &[CalibrationResult]) -> String {
    let series: Vec<Series<'_>> = calibrations
        .iter()
        .map(|c| Series {
            name: match c.stage {
                featherlift_protocol::calibration::Stage::Offset => "offset",
                featherlift_protocol::calibration::Stage::Fixture => "fixture",
                featherlift_protocol::calibration::Stage::Payload => "payload",
            },
            points: c
                .residuals_n
                .iter()
                .enumerate()
                .map(|(i, r)| Some(((i + 1) as f64, *r)))
                .collect(),
        })
        .collect();
    line_plot("pose", "fit residual N", &series)
}

/// Target and measured support during the unload.
pub fn unload_plot(curve: &[UnloadPoint]) -> String {
    let target = curve.iter().map(|p| Some((p.t_s, p.target_n))).collect();
    let measured = curve
        .iter()
        .map(|p| p.measured_n.map(|m| (p.t_s, m)))
        .collect();
    let series = [
        Series {
            name: "target",
            points: target,
        },
        Series {
            name: "measured",
            points: measured,
        },
    ];
    line_plot("s", "support by the arm N", &series)
}

/// The weight's path during the unload, simulation ground truth: what the structure and the
/// arm carry (a stress jump would show as a step).
pub fn support_plot(samples: &[Sample]) -> String {
    let during: Vec<Sample> = samples
        .iter()
        .filter(|s| s.mode == "unloading")
        .cloned()
        .collect();
    let series = [
        Series {
            name: "structure",
            points: component(&during, |s| s.structure_support_n),
        },
        Series {
            name: "arm",
            points: component(&during, |s| s.arm_support_n),
        },
    ];
    line_plot("s", "weight carried N (simulation truth)", &series)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let svg = line_plot("s", "N", &[s]);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        let d = svg
            .split("<path d=\"")
            .nth(1)
            .and_then(|rest| rest.split('"').next())
            .unwrap_or("");
        assert_eq!(d.matches('M').count(), 2, "two pen-down runs: {d}");
        assert_eq!(
            d.matches('L').count(),
            1,
            "one segment in the first run: {d}"
        );
        assert!(svg.contains("a&lt;b"), "legend escaped");
        assert!(!svg.contains("NaN"));
    }
}
