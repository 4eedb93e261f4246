//! The report's plots, from the telemetry samples and the assembly record: every plot over
//! time shares the run's time axis (0 to the last frame) and shows the run's phases as shaded
//! bands, so a supervisor reads them one above the other; the thresholds in force are drawn
//! as dashed lines on the wrench plots.
//!
//! Data flow: samples + record ─▶ [`Context`] (time range, phase bands, thresholds) ─▶
//! `chart::Plot` per plot ─▶ HTML fragments for `report::html`.

use super::chart::{Band, Plot, Series};
use super::numbers::SeatingSummary;
use crate::recorder::Sample;
use featherlift_protocol::assembly::{StopCycles, UnloadPoint};
use featherlift_protocol::calibration::{CalibrationResult, Stage};
use featherlift_protocol::settings::Settings;
use plotters::style::RGBColor;

/// What every plot over time shares.
pub struct Context {
    /// 0 to the last sample, s.
    pub x_range: (f64, f64),
    /// The run's phases.
    pub bands: Vec<Band>,
    /// The thresholds in force.
    pub settings: Settings,
}

fn phase(mode: &str) -> Option<(RGBColor, &'static str)> {
    match mode {
        "calibrating" => Some((RGBColor(0xf6, 0xe3, 0xb4), "calibration")),
        "verifying" => Some((RGBColor(0xf6, 0xe3, 0xb4), "verify")),
        "hand_guiding" => Some((RGBColor(0xcf, 0xe3, 0xf7), "guiding")),
        "unloading" => Some((RGBColor(0xd5, 0xef, 0xd5), "unload")),
        "protective_stop" => Some((RGBColor(0xf5, 0xc6, 0xc6), "STOP")),
        _ => None,
    }
}

impl Context {
    /// From the samples of a run and the settings it ran with.
    pub fn new(samples: &[Sample], settings: Settings) -> Context {
        let end = samples.last().map_or(1.0, |s| s.t_s.max(1e-3));
        let mut bands: Vec<Band> = Vec::new();
        for pair in samples.windows(2) {
            let Some((colour, label)) = phase(&pair[0].mode) else {
                continue;
            };
            match bands.last_mut() {
                Some(b) if b.label == label && (b.to - pair[0].t_s).abs() < 1e-9 => {
                    b.to = pair[1].t_s;
                }
                _ => bands.push(Band {
                    from: pair[0].t_s,
                    to: pair[1].t_s,
                    colour,
                    label,
                }),
            }
        }
        Context {
            x_range: (0.0, end),
            bands,
            settings,
        }
    }

    fn plot<'a>(&self, y_label: &'a str, series: Vec<Series<'a>>) -> Plot<'a> {
        let mut p = Plot::new("s", y_label, series);
        p.x_range = Some(self.x_range);
        p.bands = self.bands.clone();
        p
    }
}

fn component(samples: &[Sample], pick: impl Fn(&Sample) -> Option<f64>) -> Vec<Option<(f64, f64)>> {
    samples
        .iter()
        .map(|s| pick(s).map(|v| (s.t_s, v)))
        .collect()
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn xyz<'a>(
    samples: &[Sample],
    names: [&'a str; 3],
    pick: impl Fn(&Sample) -> Option<[f64; 3]> + Copy,
) -> Vec<Series<'a>> {
    (0..3)
        .map(|i| Series {
            name: names[i],
            points: component(samples, move |s| pick(s).map(|v| v[i])),
        })
        .collect()
}

/// The filtered external wrench (tool frame) over the whole run, with |F| and |M| against the
/// dead band and the stop limit. Before the fixture is calibrated there is no estimate (the
/// sensor reading plot shows that stretch).
pub fn wrench_plots(ctx: &Context, samples: &[Sample]) -> String {
    let st = &ctx.settings;
    let mut forces = xyz(samples, ["Fx", "Fy", "Fz"], |s| s.external_force_n);
    forces.push(Series {
        name: "|F|",
        points: component(samples, |s| s.external_force_n.map(norm)),
    });
    // The unload's estimate carries the part's weight (hundreds of newtons): clipped at twice
    // the stop limit so the guiding's pushes stay readable (the unload has its own section).
    let mut f = ctx.plot("external force N (shown within ±2 Fmax)", forces);
    f.y_clip = Some((-2.0 * st.force_max_n, 2.0 * st.force_max_n));
    f.references = vec![
        (format!("Fmin {} N", st.force_min_n), st.force_min_n),
        (format!("Fmax {} N", st.force_max_n), st.force_max_n),
    ];
    let mut torques = xyz(samples, ["Mx", "My", "Mz"], |s| s.external_torque_nm);
    torques.push(Series {
        name: "|M|",
        points: component(samples, |s| s.external_torque_nm.map(norm)),
    });
    let mut t = ctx.plot("external torque N·m (shown within ±2 Mmax)", torques);
    t.y_clip = Some((-2.0 * st.torque_max_nm, 2.0 * st.torque_max_nm));
    t.references = vec![
        (format!("Mmin {} N·m", st.torque_min_nm), st.torque_min_nm),
        (format!("Mmax {} N·m", st.torque_max_nm), st.torque_max_nm),
    ];
    f.render() + &t.render()
}

/// The sensor's own reading (sensor frame) from the first frame: the loads' weight in each
/// calibration pose, the payload clamped on, the hand's pushes.
pub fn sensor_plot(ctx: &Context, samples: &[Sample]) -> String {
    ctx.plot(
        "sensor reading, force N (sensor frame)",
        xyz(samples, ["Fx", "Fy", "Fz"], |s| s.sensor_force_n),
    )
    .render()
}

/// Tool position and commanded speed over time.
pub fn position_plot(ctx: &Context, samples: &[Sample]) -> String {
    let position = ctx
        .plot(
            "tool position mm (base frame)",
            xyz(samples, ["x", "y", "z"], |s| s.tool_position_mm),
        )
        .render();
    let speed = ctx
        .plot(
            "commanded tool speed mm/s",
            vec![Series {
                name: "speed",
                points: component(samples, |s| Some(s.commanded_speed_mm_per_s)),
            }],
        )
        .render();
    position + &speed
}

/// Stretches where `flag` holds, as bands over the samples' time.
fn flag_bands(
    samples: &[Sample],
    flag: impl Fn(&Sample) -> bool,
    colour: RGBColor,
    label: &'static str,
) -> Vec<Band> {
    let mut bands: Vec<Band> = Vec::new();
    for pair in samples.windows(2) {
        if !flag(&pair[0]) {
            continue;
        }
        match bands.last_mut() {
            Some(b) if (b.to - pair[0].t_s).abs() < 1e-9 => b.to = pair[1].t_s,
            _ => bands.push(Band {
                from: pair[0].t_s,
                to: pair[1].t_s,
                colour,
                label,
            }),
        }
    }
    bands
}

/// The seating close up (its own time axis, the stretch of `seating`): the external force,
/// filtered and unfiltered, and torque against the dead band and the stop limits, with the
/// stretches where every pin is in its hole (green) and where the part touches the structure
/// (red); the commanded speed; the distance still to go to where the seating ended.
pub fn seating_plots(ctx: &Context, samples: &[Sample], seating: &SeatingSummary) -> String {
    let during: Vec<Sample> = samples
        .iter()
        .filter(|s| s.t_s >= seating.from_t_s && s.t_s <= seating.to_t_s)
        .cloned()
        .collect();
    let Some(end) = during.iter().rev().find_map(|s| s.tool_position_mm) else {
        return String::new();
    };
    let x_range = Some((
        seating.from_t_s,
        seating.to_t_s.max(seating.from_t_s + 1e-3),
    ));
    let mut bands = flag_bands(
        &during,
        |s| s.pins_engaged == Some(true),
        RGBColor(0xbf, 0xe6, 0xbf),
        "pins in",
    );
    bands.extend(flag_bands(
        &during,
        |s| s.in_contact == Some(true),
        RGBColor(0xf3, 0xb3, 0xb3),
        "contact",
    ));
    let st = &ctx.settings;
    let mut force = Plot::new(
        "s",
        "external force |F| N while seating",
        vec![
            Series {
                name: "unfiltered",
                points: component(&during, |s| s.raw_external_force_n.map(norm)),
            },
            Series {
                name: "filtered",
                points: component(&during, |s| s.external_force_n.map(norm)),
            },
        ],
    );
    force.x_range = x_range;
    force.bands = bands.clone();
    force.references = vec![
        (format!("Fmin {} N", st.force_min_n), st.force_min_n),
        (format!("Fmax {} N", st.force_max_n), st.force_max_n),
    ];
    let mut torque = Plot::new(
        "s",
        "external torque |M| N·m while seating",
        vec![Series {
            name: "filtered",
            points: component(&during, |s| s.external_torque_nm.map(norm)),
        }],
    );
    torque.x_range = x_range;
    torque.bands = bands.clone();
    torque.references = vec![
        (format!("Mmin {} N·m", st.torque_min_nm), st.torque_min_nm),
        (format!("Mmax {} N·m", st.torque_max_nm), st.torque_max_nm),
    ];
    let mut speed = Plot::new(
        "s",
        "commanded tool speed mm/s while seating",
        vec![Series {
            name: "speed",
            points: component(&during, |s| Some(s.commanded_speed_mm_per_s)),
        }],
    );
    speed.x_range = x_range;
    speed.bands = bands.clone();
    let mut distance = Plot::new(
        "s",
        "distance to where the seating ended mm",
        vec![Series {
            name: "distance",
            points: component(&during, |s| {
                s.tool_position_mm
                    .map(|p| norm([p[0] - end[0], p[1] - end[1], p[2] - end[2]]))
            }),
        }],
    );
    distance.x_range = x_range;
    distance.bands = bands;
    force.render() + &torque.render() + &speed.render() + &distance.render()
}

/// The residual force of each calibration pose, per stage (the fit's quality, paper §2.3),
/// against the validity limit k·Fmin.
pub fn residual_plot(ctx: &Context, calibrations: &[CalibrationResult]) -> String {
    let series: Vec<Series<'_>> = calibrations
        .iter()
        .map(|c| Series {
            name: match c.stage {
                Stage::Offset => "offset",
                Stage::Fixture => "fixture",
                Stage::Payload => "payload",
            },
            points: c
                .residuals_n
                .iter()
                .enumerate()
                .map(|(i, r)| Some(((i + 1) as f64, *r)))
                .collect(),
        })
        .collect();
    let mut p = Plot::new("pose", "fit residual N", series);
    p.markers = true;
    let limit = ctx.settings.fit_sigma_factor_k * ctx.settings.force_min_n;
    p.references = vec![(format!("k·Fmin {limit} N"), limit)];
    p.render()
}

/// Target and measured support of the arm during the unload: from the assembly record's curve,
/// or (when the record has none, e.g. the run failed during the unload) from the telemetry.
/// None when there was no unload at all.
pub fn unload_plot(curve: &[UnloadPoint], samples: &[Sample]) -> Option<String> {
    let (target, measured): (Vec<_>, Vec<_>) = if curve.is_empty() {
        let during: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.unload_target_n.is_some())
            .collect();
        let t0 = during.first()?.t_s;
        during
            .iter()
            .map(|s| {
                let t = s.t_s - t0;
                (
                    s.unload_target_n.map(|n| (t, n)),
                    s.unload_measured_n.map(|m| (t, m)),
                )
            })
            .unzip()
    } else {
        curve
            .iter()
            .map(|p| (Some((p.t_s, p.target_n)), p.measured_n.map(|m| (p.t_s, m))))
            .unzip()
    };
    let series = vec![
        Series {
            name: "target",
            points: target,
        },
        Series {
            name: "measured",
            points: measured,
        },
    ];
    Some(Plot::new("s since the unload started", "support by the arm N", series).render())
}

/// The weight's path during the unload, simulation ground truth: what the structure and the
/// arm carry (a stress jump would show as a step). None without an unload.
pub fn support_plot(samples: &[Sample]) -> Option<String> {
    let during: Vec<Sample> = samples
        .iter()
        .filter(|s| s.mode == "unloading")
        .cloned()
        .collect();
    let t0 = during.first()?.t_s;
    let series = vec![
        Series {
            name: "structure",
            points: component(&during, |s| s.structure_support_n)
                .into_iter()
                .map(|p| p.map(|(t, n)| (t - t0, n)))
                .collect(),
        },
        Series {
            name: "arm",
            points: component(&during, |s| s.arm_support_n)
                .into_iter()
                .map(|p| p.map(|(t, n)| (t - t0, n)))
                .collect(),
        },
    ];
    Some(
        Plot::new(
            "s since the unload started",
            "weight carried N (simulation truth)",
            series,
        )
        .render(),
    )
}

/// The cycles before a stop (the record's `stop_cycles` event), one point per 4 ms cycle: the
/// unfiltered external force and torque the stop limits are checked on, the commanded speed,
/// and bands where a late robot state held the arm (red), the robot missed a reply (orange)
/// or a held cycle's jolt was taken out (grey).
pub fn stop_cycles_plots(cycles: &StopCycles, st: &Settings) -> String {
    let t = &cycles.t_ms;
    let column = |values: &[Option<f64>]| -> Vec<Option<(f64, f64)>> {
        t.iter()
            .zip(values)
            .map(|(t, v)| v.map(|v| (*t, v)))
            .collect()
    };
    // The flagged cycles: each from the cycle before it (its own length, 4 or 12 ms) to itself.
    let flagged = |flags: &[u64]| -> Vec<(f64, f64)> {
        (0..t.len().min(flags.len()))
            .filter(|&i| flags[i] > 0)
            .map(|i| {
                let from = if i > 0 {
                    t[i - 1]
                } else {
                    t[i] - t.get(1).map_or(4.0, |t1| t1 - t[0])
                };
                (from, t[i])
            })
            .collect()
    };
    let flags = |flags: &[u64], colour: RGBColor, label: &'static str| -> Vec<Band> {
        flagged(flags)
            .into_iter()
            .map(|(from, to)| Band {
                from,
                to,
                colour,
                label,
            })
            .collect()
    };
    let bands: Vec<Band> = [
        flags(&cycles.late_holds, RGBColor(0xf5, 0xb7, 0xb1), "late state"),
        flags(
            &cycles.late_replies,
            RGBColor(0xfa, 0xd7, 0xa0),
            "reply missed",
        ),
        flags(&cycles.jolt, RGBColor(0xd5, 0xd8, 0xdc), "jolt"),
    ]
    .concat();
    let plot = |label, series, references: Vec<(String, f64)>| {
        let mut p = Plot::new("ms before the last cycle recorded", label, series);
        p.references = references;
        p.bands = bands.clone();
        p.render()
    };
    let force = plot(
        "external force N (unfiltered)",
        vec![Series {
            name: "|F|",
            points: column(&cycles.external_force_n),
        }],
        vec![(format!("Fmax {} N", st.force_max_n), st.force_max_n)],
    );
    let torque = plot(
        "external torque N·m (unfiltered)",
        vec![Series {
            name: "|M|",
            points: column(&cycles.external_torque_nm),
        }],
        vec![(format!("Mmax {} N·m", st.torque_max_nm), st.torque_max_nm)],
    );
    let speeds: Vec<Option<f64>> = cycles
        .commanded_speed_mm_per_s
        .iter()
        .map(|v| Some(*v))
        .collect();
    let speed = plot(
        "commanded speed mm/s",
        vec![Series {
            name: "speed",
            points: column(&speeds),
        }],
        Vec::new(),
    );
    let when = |flags: &[u64]| -> String {
        let at: Vec<String> = flagged(flags)
            .iter()
            .map(|(_, t)| format!("{t:.0}"))
            .collect();
        if at.is_empty() {
            "none".into()
        } else {
            format!("at {} ms", at.join(", "))
        }
    };
    let legend = maud::html! {
        p {
            "Shaded: a late robot state held the arm (red: " (when(&cycles.late_holds))
            "), the robot missed a reply (orange: " (when(&cycles.late_replies))
            "), a held cycle's jolt was taken out (grey: " (cycles.jolt.iter().sum::<u64>())
            " cycles)."
        }
    };
    legend.into_string() + &force + &torque + &speed
}
