//! The guiding card's seating readout (simulated cell): the move and turn still to make to the
//! part's seated pose, the face gap and each pin (hole across its axis, mouth above its tip);
//! once the part is left on the structure, the fixture's distance from it and "arm clear".

use super::app::App;
use super::dom;
use crate::format::{Unit, quantity};
use crate::i18n::{T, tr, tr_args};
use crate::seating::{self, CLEAR_OF_PART_MM};
use featherlift_protocol::telemetry::TelemetryFrame;

fn mm(v: f64) -> String {
    quantity(Some(v), Unit::Mm)
}

/// Fills `#guide-seat`; returns what the technician does next on the guiding card (None: the
/// readout does not apply, the card's own rule holds).
pub(super) fn update(app: &App, frame: &TelemetryFrame) -> Option<T> {
    let lang = app.lang;
    let (Some(sim), Some(structure)) = (frame.sim.as_ref(), app.cell.sim_structure.as_ref()) else {
        dom::show("guide-seat", false);
        return None;
    };
    let part = sim.payload_pose_in_base.as_ref();
    let seat = part
        .filter(|_| sim.payload_on_arm)
        .and_then(|p| seating::seating(structure, p));
    let clearance = match (part, frame.tool_pose_in_base.as_ref()) {
        (Some(p), Some(tool)) if !sim.payload_on_arm => {
            seating::fixture_clearance_mm(structure, tool, p)
        }
        _ => None,
    };
    dom::show("guide-seat", seat.is_some() || clearance.is_some());
    let mut lines: Vec<(String, bool)> = Vec::new();
    if let Some(s) = &seat {
        let [x, y, z] = s.to_seat_mm;
        lines.push((
            tr_args(
                lang,
                T::SeatMove,
                &[
                    &mm(x),
                    &mm(y),
                    &mm(z),
                    &mm(s.distance_mm),
                    &quantity(Some(s.angle_deg), Unit::Deg),
                ],
            ),
            false,
        ));
        lines.push((tr_args(lang, T::SeatGap, &[&mm(s.gap_mm)]), false));
        let v_max = app
            .cell
            .settings
            .as_ref()
            .map_or(f64::INFINITY, |s| s.linear_speed_max_mm_per_s);
        if let Some(cap) = frame.approach_speed_cap_mm_per_s.filter(|&c| c < v_max) {
            lines.push((tr_args(lang, T::SeatSlowed, &[&format!("{cap:.1}")]), false));
        }
        for (i, pin) in s.pins.iter().enumerate() {
            lines.push((
                tr_args(
                    lang,
                    T::SeatPin,
                    &[
                        &(i + 1).to_string(),
                        &mm(pin.lateral_mm),
                        &mm(pin.above_tip_mm),
                    ],
                ),
                pin.lateral_mm <= seating::ALIGNED_MM,
            ));
        }
        if sim.seated {
            lines.push((tr(lang, T::SeatSeated).to_string(), true));
        }
    }
    if let Some(c) = clearance {
        lines.push((
            tr_args(lang, T::SeatClearance, &[&mm(c), &mm(CLEAR_OF_PART_MM)]),
            false,
        ));
        if c >= CLEAR_OF_PART_MM && sim.fastened {
            lines.push((tr(lang, T::SeatClear).to_string(), true));
        }
    }
    let html: String = lines
        .iter()
        .map(|(text, met)| {
            format!(
                "<li{}>{}</li>",
                if *met { " class=\"met\"" } else { "" },
                dom::esc(text)
            )
        })
        .collect();
    dom::set_html("seat-lines", &html);
    Some(seating::guide_next(sim, seat.as_ref(), clearance))
}
