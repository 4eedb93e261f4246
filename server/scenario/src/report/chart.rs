//! Inline SVG line plots for the report, drawn by `plotters` on its SVG backend: series over an
//! x axis with ticks, tick labels and a grid, dashed reference lines (the thresholds), shaded
//! bands (the phases of the run) and point markers for short series. Every number is checked
//! finite before it is drawn; the text is plain SVG `<text>` (no font library), escaped by the
//! backend.
//!
//! Data flow: [`Plot`] (series, x range, references, bands) ─▶ [`Plot::render`] ─▶ `<svg>`.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The plot's size (width, height), px.
pub const SIZE_PX: (u32, u32) = (900, 240);
/// Above the plotting area (the y label and the legend), px.
pub const TOP_PX: u32 = 28;
/// Right of the plotting area, px.
pub const RIGHT_PX: u32 = 24;
/// Left of the plotting area (the y ticks' labels), px.
pub const LEFT_PX: u32 = 64;
/// Below the plotting area (the x ticks' labels and the x label), px.
pub const BOTTOM_PX: u32 = 36;
/// The series' colours, in order.
pub const COLOURS: [RGBColor; 4] = [
    RGBColor(0xc0, 0x39, 0x2b),
    RGBColor(0x27, 0xae, 0x60),
    RGBColor(0x2c, 0x6f, 0xbb),
    RGBColor(0x7f, 0x5a, 0xa6),
];
const GRID: RGBColor = RGBColor(0xe4, 0xe4, 0xe4);
const AXIS: RGBColor = RGBColor(0x33, 0x33, 0x33);
const REFERENCE: RGBColor = RGBColor(0x88, 0x88, 0x88);
const NOTE: RGBColor = RGBColor(0x55, 0x55, 0x55);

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
    /// Start, x units.
    pub from: f64,
    /// End, x units.
    pub to: f64,
    /// Fill colour (drawn at 35 % opacity).
    pub colour: RGBColor,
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

/// A tick's label: whole numbers and values of 100 or more without decimals, else at most two.
pub fn label(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    }
}

/// Text of `px` pixels (plotters writes `font-size` as the style's size / 1.24).
fn text(px: f64, colour: RGBColor) -> TextStyle<'static> {
    ("sans-serif", px * 1.24).into_font().color(&colour)
}

type Area<DB> = DrawingArea<DB, Shift>;
type Chart<'b, DB> = ChartContext<'b, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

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

    fn x_range(&self) -> (f64, f64) {
        let (lo, hi) = self
            .x_range
            .unwrap_or_else(|| range(self.points().map(|p| p.0)));
        if hi > lo {
            (lo, hi)
        } else {
            range([lo, hi].into_iter())
        }
    }

    fn y_range(&self) -> (f64, f64) {
        if let Some(clip) = self.clip() {
            return clip;
        }
        let refs = self.references.iter().map(|r| r.1);
        let (lo, hi) = range(self.points().map(|p| p.1).chain(refs));
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }

    /// `y_clip` when it is a range (a clamp to an empty or unbounded one would panic).
    fn clip(&self) -> Option<(f64, f64)> {
        self.y_clip
            .filter(|(lo, hi)| hi > lo && (hi - lo).is_finite())
    }

    fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.series
            .iter()
            .flat_map(|s| s.points.iter().flatten().copied())
    }

    /// The `<svg>` element (a paragraph saying why, should plotters refuse to draw).
    pub fn render(&self) -> String {
        let mut svg = String::new();
        let drawn = {
            let root = SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area();
            self.draw(&root).and_then(|()| root.present())
        };
        match drawn {
            Ok(()) => svg,
            Err(e) => format!(
                "<p>The plot “{}” could not be drawn: {}</p>",
                maud::html!((self.y_label)).into_string(),
                maud::html!((e.to_string())).into_string()
            ),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<DB> {
        let (x0, x1) = self.x_range();
        let (y0, y1) = self.y_range();
        let mut chart = ChartBuilder::on(root)
            .margin_top(TOP_PX)
            .margin_right(RIGHT_PX)
            .x_label_area_size(BOTTOM_PX)
            .y_label_area_size(LEFT_PX)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        self.draw_bands(root, &mut chart, (x0, x1), (y0, y1))?;
        let format = |v: &f64| label(*v);
        chart
            .configure_mesh()
            .x_labels(8)
            .y_labels(7)
            .x_label_formatter(&format)
            .y_label_formatter(&format)
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .axis_style(AXIS)
            .label_style(text(11.0, BLACK))
            .axis_desc_style(text(11.0, BLACK))
            .x_desc(self.x_label)
            .draw()?;
        self.draw_references(root, &mut chart, (x0, x1))?;
        for (i, s) in self.series.iter().enumerate() {
            self.draw_series(root, &mut chart, i, s)?;
        }
        root.draw(&Text::new(
            self.y_label,
            (4, 4),
            text(12.0, BLACK).pos(Pos::new(HPos::Left, VPos::Top)),
        ))
    }

    fn draw_bands<DB: DrawingBackend>(
        &self,
        root: &Area<DB>,
        chart: &mut Chart<'_, DB>,
        (x0, x1): (f64, f64),
        (y0, y1): (f64, f64),
    ) -> Drawn<DB> {
        for b in &self.bands {
            let (from, to) = (b.from.max(x0), b.to.min(x1));
            if !(from.is_finite() && to.is_finite() && to > from) {
                continue;
            }
            chart.draw_series(std::iter::once(Rectangle::new(
                [(from, y1), (to, y0)],
                b.colour.mix(0.35).filled(),
            )))?;
            // A label only where it fits (a short verification would overwrite the next).
            let (a, top) = chart.backend_coord(&(from, y1));
            let (z, _) = chart.backend_coord(&(to, y1));
            if f64::from(z - a) >= 8.0 * b.label.len() as f64 {
                let style = text(10.0, NOTE).pos(Pos::new(HPos::Left, VPos::Top));
                root.draw(&Text::new(b.label, (a + 3, top + 2), style))?;
            }
        }
        Ok(())
    }

    /// Labels at the right end; one that would overlap the previous (lines closer than 12 px,
    /// e.g. Fmin and Fmax on a plot that also shows the unload) goes to the left end.
    fn draw_references<DB: DrawingBackend>(
        &self,
        root: &Area<DB>,
        chart: &mut Chart<'_, DB>,
        (x0, x1): (f64, f64),
    ) -> Drawn<DB> {
        let mut last_right: Option<i32> = None;
        for (name, y) in &self.references {
            if !y.is_finite() {
                continue;
            }
            chart.draw_series(DashedLineSeries::new(
                [(x0, *y), (x1, *y)],
                6,
                4,
                REFERENCE.stroke_width(1),
            ))?;
            let (left, v) = chart.backend_coord(&(x0, *y));
            let (right, _) = chart.backend_coord(&(x1, *y));
            let crowded = last_right.is_some_and(|r| (r - v).abs() < 12);
            let (tx, h) = if crowded {
                (left + 4, HPos::Left)
            } else {
                last_right = Some(v);
                (right - 2, HPos::Right)
            };
            let style = text(10.0, NOTE).pos(Pos::new(h, VPos::Bottom));
            root.draw(&Text::new(name.as_str(), (tx, v - 3), style))?;
        }
        Ok(())
    }

    fn draw_series<DB: DrawingBackend>(
        &self,
        root: &Area<DB>,
        chart: &mut Chart<'_, DB>,
        i: usize,
        s: &Series<'_>,
    ) -> Drawn<DB> {
        let colour = COLOURS[i % COLOURS.len()];
        let clip = |y: f64| self.clip().map_or(y, |(lo, hi)| y.clamp(lo, hi));
        // Runs of finite points: a gap (None or not finite) lifts the pen.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in &s.points {
            match p {
                Some((x, y)) if x.is_finite() && y.is_finite() => {
                    if let Some(run) = runs.last_mut() {
                        run.push((*x, clip(*y)));
                    }
                }
                _ => runs.push(Vec::new()),
            }
        }
        for run in runs.iter().filter(|r| !r.is_empty()) {
            chart.draw_series(LineSeries::new(run.iter().copied(), colour.stroke_width(1)))?;
            if self.markers {
                chart.draw_series(run.iter().map(|p| Circle::new(*p, 3, colour.filled())))?;
            }
        }
        let legend_x = (SIZE_PX.0 - RIGHT_PX) as i32 - 300 + 75 * i as i32;
        let style = text(12.0, colour).pos(Pos::new(HPos::Left, VPos::Top));
        root.draw(&Text::new(s.name, (legend_x, 6), style))
    }
}
