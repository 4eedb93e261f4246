//! Inline SVG line plots for the report: series over an x axis with ticks and a grid, optional
//! dashed reference lines (the thresholds), shaded bands (the phases of the run) and point
//! markers for short series. Plain strings, no dependencies; every number is checked finite
//! before it is drawn.
//!
//! Data flow: [`Plot`] (series, x range, references, bands) ─▶ [`Plot::render`] ─▶ `<svg>`.

use std::fmt::Write as _;

const W: f64 = 900.0;
const H: f64 = 240.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 24.0;
const TOP: f64 = 28.0;
const BOTTOM: f64 = 36.0;
const COLOURS: [&str; 4] = ["#c0392b", "#27ae60", "#2c6fbb", "#7f5aa6"];

/// A named series of (x, y) points; None breaks the line.
pub struct Series<'a> {
    /// Legend.
    pub name: &'a str,
    /// Points.
    pub points: Vec<Option<(f64, f64)>>,
}

/// A shaded stretch of the x axis (a phase of the run).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Start and end, x units.
    pub from: f64,
    /// End.
    pub to: f64,
    /// Fill colour.
    pub colour: &'static str,
    /// Label written at the top of the band.
    pub label: &'static str,
}

/// One plot.
pub struct Plot<'a> {
    /// The x axis' unit.
    pub x_label: &'a str,
    /// What y is.
    pub y_label: &'a str,
    /// The lines.
    pub series: Vec<Series<'a>>,
    /// The x range to show (None: the data's). Plots of one run share it, so they line up.
    pub x_range: Option<(f64, f64)>,
    /// Dashed horizontal reference lines (label, y).
    pub references: Vec<(String, f64)>,
    /// Shaded bands.
    pub bands: Vec<Band>,
    /// Draw each point as a dot (for a few points, e.g. calibration poses).
    pub markers: bool,
    /// Show y only within this range (None: the data's), points beyond drawn at its edge: a
    /// plot whose few large values would flatten the rest.
    pub y_clip: Option<(f64, f64)>,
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

/// Tick positions at a "nice" step (1, 2 or 5 × 10ⁿ), four to seven over `lo..hi`.
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![lo];
    }
    let raw = span / 7.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

fn label(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    }
}

impl<'a> Plot<'a> {
    /// A plot with nothing but its series.
    pub fn new(x_label: &'a str, y_label: &'a str, series: Vec<Series<'a>>) -> Plot<'a> {
        Plot {
            x_label,
            y_label,
            series,
            x_range: None,
            references: Vec::new(),
            bands: Vec::new(),
            markers: false,
            y_clip: None,
        }
    }

    fn y_range(&self) -> (f64, f64) {
        if let Some((lo, hi)) = self.y_clip {
            return (lo, hi);
        }
        let data = self.series.iter().flat_map(|s| s.points.iter().flatten());
        let refs = self.references.iter().map(|r| r.1);
        let (lo, hi) = range(data.map(|p| p.1).chain(refs));
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }

    /// The `<svg>` element.
    pub fn render(&self) -> String {
        let (x0, x1) = self.x_range.unwrap_or_else(|| {
            range(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().flatten())
                    .map(|p| p.0),
            )
        });
        let (y0, y1) = self.y_range();
        let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * (W - LEFT - RIGHT);
        let sy = |y: f64| H - BOTTOM - (y - y0) / (y1 - y0) * (H - TOP - BOTTOM);
        let (bottom, right) = (H - BOTTOM, W - RIGHT);
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\">"
        );
        for b in &self.bands {
            let (a, z) = (sx(b.from.max(x0)), sx(b.to.min(x1)));
            if z > a {
                let _ = write!(
                    out,
                    "<rect x=\"{a:.1}\" y=\"{TOP}\" width=\"{w:.1}\" height=\"{h}\" fill=\"{c}\" opacity=\"0.35\"/>",
                    w = z - a,
                    h = bottom - TOP,
                    c = b.colour,
                );
                // A label only where it fits (a short verification would overwrite the next).
                if z - a >= 8.0 * b.label.len() as f64 {
                    let _ = write!(
                        out,
                        "<text x=\"{tx:.1}\" y=\"{ty}\" font-size=\"10\" fill=\"#555\">{l}</text>",
                        tx = a + 3.0,
                        ty = TOP + 11.0,
                        l = super::escape(b.label),
                    );
                }
            }
        }
        for t in ticks(x0, x1) {
            let x = sx(t);
            let _ = write!(
                out,
                "<line x1=\"{x:.1}\" y1=\"{TOP}\" x2=\"{x:.1}\" y2=\"{bottom}\" stroke=\"#e4e4e4\"/>\
                 <text x=\"{x:.1}\" y=\"{ly}\" font-size=\"11\" text-anchor=\"middle\">{l}</text>",
                ly = bottom + 14.0,
                l = label(t),
            );
        }
        for t in ticks(y0, y1) {
            let y = sy(t);
            let _ = write!(
                out,
                "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{right}\" y2=\"{y:.1}\" stroke=\"#e4e4e4\"/>\
                 <text x=\"{lx}\" y=\"{ty:.1}\" font-size=\"11\" text-anchor=\"end\">{l}</text>",
                lx = LEFT - 4.0,
                ty = y + 4.0,
                l = label(t),
            );
        }
        let _ = write!(
            out,
            "<line x1=\"{LEFT}\" y1=\"{bottom}\" x2=\"{right}\" y2=\"{bottom}\" stroke=\"#333\"/>\
             <line x1=\"{LEFT}\" y1=\"{TOP}\" x2=\"{LEFT}\" y2=\"{bottom}\" stroke=\"#333\"/>\
             <text x=\"{right}\" y=\"{xl}\" font-size=\"11\" text-anchor=\"end\">{x_label}</text>\
             <text x=\"4\" y=\"16\" font-size=\"12\">{y_label}</text>",
            xl = H - 4.0,
            x_label = super::escape(self.x_label),
            y_label = super::escape(self.y_label),
        );
        // Labels at the right end; one that would overlap the previous (lines closer than
        // 12 px, e.g. Fmin and Fmax on a plot that also shows the unload) goes to the left end.
        let mut last_right: Option<f64> = None;
        for (name, y) in &self.references {
            if y.is_finite() {
                let v = sy(*y);
                let crowded = last_right.is_some_and(|r| (r - v).abs() < 12.0);
                let (tx, anchor) = if crowded {
                    (LEFT + 4.0, "start")
                } else {
                    last_right = Some(v);
                    (right - 2.0, "end")
                };
                let _ = write!(
                    out,
                    "<line x1=\"{LEFT}\" y1=\"{v:.1}\" x2=\"{right}\" y2=\"{v:.1}\" stroke=\"#888\" stroke-dasharray=\"6 4\"/>\
                     <text x=\"{tx}\" y=\"{ty:.1}\" font-size=\"10\" fill=\"#666\" text-anchor=\"{anchor}\">{n}</text>",
                    ty = v - 3.0,
                    n = super::escape(name),
                );
            }
        }
        for (i, s) in self.series.iter().enumerate() {
            self.render_series(&mut out, i, s, &sx, &sy);
        }
        out.push_str("</svg>");
        out
    }

    fn render_series(
        &self,
        out: &mut String,
        i: usize,
        s: &Series<'_>,
        sx: &dyn Fn(f64) -> f64,
        sy: &dyn Fn(f64) -> f64,
    ) {
        let colour = COLOURS[i % COLOURS.len()];
        let mut d = String::new();
        let mut pen_down = false;
        for p in &s.points {
            match p {
                Some((x, y)) if x.is_finite() && y.is_finite() => {
                    let y = self.y_clip.map_or(*y, |(lo, hi)| y.clamp(lo, hi));
                    let (px, py) = (sx(*x), sy(y));
                    let _ = write!(d, "{}{px:.1},{py:.1} ", if pen_down { 'L' } else { 'M' });
                    pen_down = true;
                    if self.markers {
                        let _ = write!(
                            out,
                            "<circle cx=\"{px:.1}\" cy=\"{py:.1}\" r=\"3\" fill=\"{colour}\"/>"
                        );
                    }
                }
                _ => pen_down = false,
            }
        }
        let _ = write!(
            out,
            "<path d=\"{d}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.3\"/>\
             <text x=\"{lx}\" y=\"16\" font-size=\"12\" fill=\"{colour}\">{name}</text>",
            lx = W - RIGHT - 300.0 + 75.0 * i as f64,
            name = super::escape(s.name),
        );
    }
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
        let svg = Plot::new("s", "N", vec![s]).render();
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

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        assert_eq!(ticks(0.0, 104.5), vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(ticks(-7.2, 16.7), vec![-5.0, 0.0, 5.0, 10.0, 15.0]);
        let fine = ticks(0.0, 1.0);
        assert_eq!(fine.len(), 6);
        assert!(
            fine.iter()
                .zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        assert_eq!(label(fine[3]), "0.6");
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
            colour: "#fde",
            label: "calibrating",
        });
        let svg = p.render();
        // The first point sits half way along the axis, not at its start.
        let x_mid = LEFT + 0.5 * (W - LEFT - RIGHT);
        assert!(svg.contains(&format!("M{x_mid:.1},")), "{svg}");
        assert!(svg.contains("Fmax 30 N") && svg.contains("stroke-dasharray=\"6 4\""));
        assert!(svg.contains("<rect") && svg.contains("calibrating"));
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
        let svg = p.render();
        // 980 N is drawn at the top edge (y = TOP), not off the plot.
        assert!(
            svg.contains(&format!("L{:.1},{TOP:.1}", W - RIGHT)),
            "{svg}"
        );
        assert!(!svg.contains(">1000<"), "no tick beyond the clip");
        // 20 N apart is 29 px on this axis: both labels at the right end.
        assert_eq!(svg.matches("text-anchor=\"end\">F").count(), 2, "{svg}");
        // 1 N apart (a plot of hundreds of newtons): the second label goes to the left end.
        p.y_clip = Some((-1000.0, 1000.0));
        let crowded = p.render();
        assert!(
            crowded.contains("text-anchor=\"start\">Fmax 30 N"),
            "{crowded}"
        );
    }
}
