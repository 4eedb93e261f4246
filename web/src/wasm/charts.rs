//! 2D charts on `<canvas>`: the six wrench channels with their Fmin/Fmax bands, the S-curve with
//! the live operating point, residual bars and simple live lines.
//!
//! Every chart redraws from decimated data ([`crate::plot::Envelope`]) or a handful of points,
//! so drawing costs the same whatever the sensor rate.

use crate::plot::{Envelope, chart_range};
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

/// A canvas ready to draw in CSS pixels (the backing store follows the device pixel ratio).
pub struct Pen {
    ctx: CanvasRenderingContext2d,
    /// Width, CSS px.
    pub w: f64,
    /// Height, CSS px.
    pub h: f64,
}

impl Pen {
    /// Prepares `#id` for a fresh drawing; `None` if it is missing or not laid out.
    pub fn open(id: &str) -> Option<Pen> {
        let canvas: HtmlCanvasElement = super::dom::by_id(id)?.dyn_into().ok()?;
        let ratio = web_sys::window()
            .map(|w| w.device_pixel_ratio())
            .unwrap_or(1.0);
        let (w, h) = (
            f64::from(canvas.client_width()),
            f64::from(canvas.client_height()),
        );
        if w < 10.0 || h < 10.0 {
            return None;
        }
        let (bw, bh) = ((w * ratio) as u32, (h * ratio) as u32);
        if canvas.width() != bw || canvas.height() != bh {
            canvas.set_width(bw);
            canvas.set_height(bh);
        }
        let ctx: CanvasRenderingContext2d = canvas.get_context("2d").ok()??.dyn_into().ok()?;
        let _ = ctx.set_transform(ratio, 0.0, 0.0, ratio, 0.0, 0.0);
        ctx.clear_rect(0.0, 0.0, w, h);
        ctx.set_font("12px sans-serif");
        Some(Pen { ctx, w, h })
    }

    fn stroke(&self, color: &str, width: f64) {
        self.ctx.set_stroke_style_str(color);
        self.ctx.set_line_width(width);
    }

    fn line(&self, x0: f64, y0: f64, x1: f64, y1: f64) {
        self.ctx.begin_path();
        self.ctx.move_to(x0, y0);
        self.ctx.line_to(x1, y1);
        self.ctx.stroke();
    }

    fn text(&self, s: &str, x: f64, y: f64, color: &str) {
        self.ctx.set_fill_style_str(color);
        let _ = self.ctx.fill_text(s, x, y);
    }

    fn rect(&self, x: f64, y: f64, w: f64, h: f64, color: &str) {
        self.ctx.set_fill_style_str(color);
        self.ctx.fill_rect(x, y, w, h);
    }
}

/// A value → pixel map of one axis.
#[derive(Clone, Copy)]
struct Scale {
    lo: f64,
    hi: f64,
    px_lo: f64,
    px_hi: f64,
}

impl Scale {
    fn at(&self, v: f64) -> f64 {
        self.px_lo + (v - self.lo) / (self.hi - self.lo) * (self.px_hi - self.px_lo)
    }
}

const CHANNELS: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
const CHANNEL_COLORS: [&str; 6] = [
    "#d6272d", "#1f9d4a", "#1f5fbf", "#c1561a", "#2f8f8a", "#7a3fc0",
];

/// Seconds between the time axis's ticks.
const TIME_TICK_S: f64 = 2.0;

/// The time grid: a faint line every [`TIME_TICK_S`], labelled in seconds before now along the
/// bottom.
fn time_grid(pen: &Pen, x: &Scale, now: f64, bottom: f64) {
    pen.stroke("rgba(90,100,110,0.18)", 1.0);
    let mut back = 0.0;
    while now - back >= x.lo - 1e-9 {
        let px = x.at(now - back);
        pen.line(px, 0.0, px, bottom);
        let label = if back == 0.0 {
            "0 s".to_string()
        } else {
            format!("−{back:.0} s")
        };
        pen.text(
            &label,
            px - if back == 0.0 { 22.0 } else { 12.0 },
            bottom - 3.0,
            "#5b6570",
        );
        back += TIME_TICK_S;
    }
}

/// A threshold line's value, just above the line at `x_px`, in small type.
fn band_label(pen: &Pen, value: f64, x_px: f64, y_px: f64, color: &str) {
    pen.ctx.set_font("10px sans-serif");
    pen.text(
        &format!("±{}", crate::settings_form::display(value, 1)),
        x_px,
        y_px - 2.0,
        color,
    );
    pen.ctx.set_font("12px sans-serif");
}

/// The six wrench channels in six lanes, each with its dead band (green, labelled ±Fmin) and
/// stop lines (red, labelled ±Fmax), a time grid in seconds before now, and the window's peak
/// marked with its value (red beyond the stop line: what tripped).
pub fn wrench(env: &Envelope<6>, force_band: (f64, f64), torque_band: (f64, f64)) {
    let Some(pen) = Pen::open("wrench-chart") else {
        return;
    };
    let lane_h = pen.h / 6.0;
    let left = 34.0;
    let now = env.latest_t_s().unwrap_or(0.0);
    let x = Scale {
        lo: now - env.window_s(),
        hi: now,
        px_lo: left,
        px_hi: pen.w - 4.0,
    };
    for ch in 0..6 {
        let (min_band, max_band) = if ch < 3 { force_band } else { torque_band };
        let top = ch as f64 * lane_h;
        let (lo, hi) = chart_range(env.range(ch), &[min_band, max_band * 1.2]);
        let y = Scale {
            lo,
            hi,
            px_lo: top + lane_h - 2.0,
            px_hi: top + 2.0,
        };
        pen.rect(
            left,
            y.at(min_band),
            pen.w - left,
            y.at(-min_band) - y.at(min_band),
            "rgba(40,180,80,0.16)",
        );
        pen.stroke("rgba(200,20,20,0.75)", 1.0);
        for b in [max_band, -max_band] {
            pen.line(left, y.at(b), pen.w, y.at(b));
        }
        pen.stroke("#c9d0d7", 1.0);
        pen.line(0.0, top + lane_h, pen.w, top + lane_h);
        pen.stroke("#9aa3ad", 0.5);
        pen.line(left, y.at(0.0), pen.w, y.at(0.0));
        pen.stroke(CHANNEL_COLORS[ch], 1.5);
        pen.ctx.begin_path();
        for bucket in env.buckets() {
            let px = x.at(bucket.t_start_s);
            let (y0, y1) = (y.at(bucket.min[ch]), y.at(bucket.max[ch]));
            pen.ctx.move_to(px, y0);
            pen.ctx
                .line_to(px, if (y0 - y1).abs() < 1.0 { y1 - 1.0 } else { y1 });
        }
        pen.ctx.stroke();
        band_label(
            &pen,
            max_band,
            left + 3.0,
            y.at(max_band).max(top + 11.0),
            "#c8161d",
        );
        band_label(&pen, min_band, left + 3.0, y.at(min_band) + 11.0, "#1f8f45");
        if let Some((t, v)) = env.peak(ch).filter(|p| p.1.abs() > min_band) {
            let (px, py) = (x.at(t), y.at(v));
            let color = if v.abs() > max_band {
                "#c8161d"
            } else {
                CHANNEL_COLORS[ch]
            };
            pen.ctx.set_fill_style_str(color);
            pen.ctx.begin_path();
            let _ = pen.ctx.arc(px, py, 3.5, 0.0, std::f64::consts::TAU);
            pen.ctx.fill();
            let label = crate::settings_form::display(v, 1);
            // Beside the point, on the side with room for the value.
            let lx = if px + 48.0 > pen.w {
                px - 44.0
            } else {
                px + 5.0
            };
            pen.text(
                &label,
                lx,
                (py + 4.0).clamp(top + 11.0, top + lane_h - 3.0),
                color,
            );
        }
        let unit = if ch < 3 { "N" } else { "N·m" };
        pen.text(CHANNELS[ch], 3.0, top + 14.0, CHANNEL_COLORS[ch]);
        let last = env.latest().map(|v| v[ch]);
        pen.text(&crate::format::number(last, 1), 3.0, top + 28.0, "#15191e");
        pen.text(unit, 3.0, top + 41.0, "#5b6570");
    }
    time_grid(&pen, &x, now, pen.h);
}

/// An S-curve `points` (x, y) with the vertical Fmin/Fmax lines and the live operating point.
pub fn curve(
    id: &str,
    points: &[(f64, f64)],
    x_marks: (f64, f64),
    live_x: Option<f64>,
    live_y: Option<f64>,
    labels: (&str, &str),
) {
    let Some(pen) = Pen::open(id) else { return };
    let (Some(&(x0, _)), Some(&(x1, _))) = (points.first(), points.last()) else {
        return;
    };
    let y_hi = points.iter().fold(1e-9_f64, |m, p| m.max(p.1)) * 1.1;
    let x = Scale {
        lo: x0,
        hi: x1,
        px_lo: 30.0,
        px_hi: pen.w - 6.0,
    };
    let y = Scale {
        lo: 0.0,
        hi: y_hi,
        px_lo: pen.h - 18.0,
        px_hi: 8.0,
    };
    pen.rect(
        x.at(0.0),
        0.0,
        x.at(x_marks.0) - x.at(0.0),
        pen.h - 18.0,
        "rgba(40,180,80,0.16)",
    );
    pen.stroke("rgba(200,20,20,0.8)", 1.5);
    pen.line(x.at(x_marks.1), 0.0, x.at(x_marks.1), pen.h - 18.0);
    pen.stroke("#5b6570", 1.0);
    pen.line(x.px_lo, y.px_lo, x.px_hi, y.px_lo);
    pen.stroke("#1f5fbf", 2.5);
    pen.ctx.begin_path();
    for (i, &(px, py)) in points.iter().enumerate() {
        if i == 0 {
            pen.ctx.move_to(x.at(px), y.at(py));
        } else {
            pen.ctx.line_to(x.at(px), y.at(py));
        }
    }
    pen.ctx.stroke();
    if let (Some(lx), Some(ly)) = (live_x, live_y) {
        let (cx, cy) = (x.at(lx.clamp(x0, x1)), y.at(ly));
        pen.ctx
            .set_fill_style_str(if lx > x_marks.1 { "#c8161d" } else { "#d98200" });
        pen.ctx.begin_path();
        let _ = pen.ctx.arc(cx, cy, 7.0, 0.0, std::f64::consts::TAU);
        pen.ctx.fill();
    }
    pen.text(labels.0, pen.w - 70.0, pen.h - 4.0, "#5b6570");
    pen.text(labels.1, 2.0, 12.0, "#5b6570");
}

/// One bar per pose, each with its value, and the acceptance line `limit`.
pub fn bars(id: &str, values: &[f64], limit: f64, unit: &str) {
    let Some(pen) = Pen::open(id) else { return };
    let top = values
        .iter()
        .fold(limit * 1.3, |m, v| m.max(*v * 1.1))
        .max(1e-9);
    let y = Scale {
        lo: 0.0,
        hi: top,
        px_lo: pen.h - 18.0,
        px_hi: 6.0,
    };
    let n = values.len().max(1) as f64;
    let slot = (pen.w - 40.0) / n;
    for (i, v) in values.iter().enumerate() {
        let x0 = 36.0 + i as f64 * slot + slot * 0.15;
        let color = if *v <= limit { "#1f8f45" } else { "#c8161d" };
        pen.rect(x0, y.at(*v), slot * 0.7, y.px_lo - y.at(*v), color);
        if slot >= 26.0 {
            pen.text(
                &crate::settings_form::display(*v, 2),
                x0,
                (y.at(*v) - 3.0).max(11.0),
                "#15191e",
            );
        }
        pen.text(
            &format!("{}", i + 1),
            x0 + slot * 0.3,
            pen.h - 4.0,
            "#5b6570",
        );
    }
    pen.stroke("rgba(200,20,20,0.9)", 1.5);
    pen.line(30.0, y.at(limit), pen.w, y.at(limit));
    pen.text(
        &format!("{} {unit}", crate::format::number(Some(limit), 1)),
        2.0,
        y.at(limit) - 3.0,
        "#c8161d",
    );
}

/// Live lines of an envelope (one colour per channel) with optional horizontal marks.
pub fn lines<const N: usize>(
    id: &str,
    env: &Envelope<N>,
    colors: [&str; N],
    marks: &[(f64, &str)],
) {
    let Some(pen) = Pen::open(id) else { return };
    let now = env.latest_t_s().unwrap_or(0.0);
    let x = Scale {
        lo: now - env.window_s(),
        hi: now,
        px_lo: 40.0,
        px_hi: pen.w - 4.0,
    };
    let mut lo = marks.iter().fold(0.0_f64, |m, (v, _)| m.min(*v));
    let mut hi = marks.iter().fold(1e-9_f64, |m, (v, _)| m.max(*v));
    for ch in 0..N {
        if let Some((a, b)) = env.range(ch) {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    let span = (hi - lo).max(1e-9);
    let y = Scale {
        lo: lo - 0.05 * span,
        hi: hi + 0.1 * span,
        px_lo: pen.h - 6.0,
        px_hi: 6.0,
    };
    for (v, color) in marks {
        pen.stroke(color, 1.5);
        pen.line(40.0, y.at(*v), pen.w, y.at(*v));
        pen.text(
            &crate::format::number(Some(*v), 1),
            2.0,
            y.at(*v) + 4.0,
            color,
        );
    }
    for (ch, color) in colors.iter().enumerate() {
        pen.stroke(color, 2.0);
        pen.ctx.begin_path();
        for (i, b) in env.buckets().enumerate() {
            let (px, py) = (x.at(b.t_start_s), y.at(b.last[ch]));
            if i == 0 {
                pen.ctx.move_to(px, py);
            } else {
                pen.ctx.line_to(px, py);
            }
        }
        pen.ctx.stroke();
    }
}
