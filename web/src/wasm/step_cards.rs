//! The hand-guiding and gravity-unload cards' per-frame update: preconditions, the follow
//! law's charts, the seating readout while the part goes onto its pins and the fixture's
//! clearance once it is left on the structure, the unload's ramp and its completion record.

use super::app::App;
use super::charts;
use super::dom;
use super::panels::{bar, next, preconditions};
use crate::format::{NO_VALUE, Unit, quantity};
use crate::i18n::{T, tr, tr_args};
use crate::view::{self, Card, Me};
use featherlift_core::follow::SCurve;
use featherlift_protocol::telemetry::{Mode, TelemetryFrame, UnloadPhase};

pub(super) fn guiding(app: &App, frame: &TelemetryFrame, me: &Me<'_>) {
    let lang = app.lang;
    let th = app.scene.thresholds;
    let pre = view::guiding_preconditions(lang, frame, me, th.fmin_n);
    preconditions("guide-pre", &pre, lang);
    let tripped = view::latched(frame);
    dom::show("guide-trip", tripped);
    if tripped {
        dom::set_text(
            "guide-trip-reason",
            &tr_args(
                lang,
                view::trip_label(frame),
                &[&view::stop_cause(lang, frame).unwrap_or_default()],
            ),
        );
    }
    // Ending the guiding at rest: not while the hold is held (releasing stops the arm first).
    dom::show(
        "guide-end",
        matches!(frame.mode, Mode::HandGuiding { .. }) && !app.guide_hold.is_held(),
    );
    if let Some(b) = dom::by_id("guide-hold") {
        dom::set_class(&b, "held", app.guide_hold.is_held());
        let guiding = matches!(frame.mode, Mode::HandGuiding { .. }) && frame.supervisor.enabling;
        b.set_inner_text(tr(lang, if guiding { T::Guiding } else { T::HoldToEnable }));
    }
    let settings = app.cell.settings.as_ref();
    let v_max = settings
        .map(|s| s.linear_speed_max_mm_per_s)
        .unwrap_or(250.0);
    let w_max = settings
        .map(|s| s.angular_speed_max_deg_per_s)
        .unwrap_or(30.0);
    let force = SCurve {
        x_min: th.fmin_n,
        x_max: th.fmax_n,
        y_max: v_max,
    };
    let torque = SCurve {
        x_min: th.mmin_nm,
        x_max: th.mmax_nm,
        y_max: w_max,
    };
    let f_live = view::force_magnitude(
        frame
            .filtered_wrench_in_tool
            .as_ref()
            .or(frame.external_wrench_in_tool.as_ref()),
    );
    let m_live = view::torque_magnitude(
        frame
            .filtered_wrench_in_tool
            .as_ref()
            .or(frame.external_wrench_in_tool.as_ref()),
    );
    let pts = |c: &SCurve| {
        (0..=80)
            .map(|i| {
                let x = c.x_max * 1.3 * f64::from(i) / 80.0;
                (x, c.value(x))
            })
            .collect::<Vec<_>>()
    };
    charts::curve(
        "scurve-force",
        &pts(&force),
        (th.fmin_n, th.fmax_n),
        f_live,
        f_live.map(|x| force.value(x)),
        ("|F| N", "mm/s"),
    );
    charts::curve(
        "scurve-torque",
        &pts(&torque),
        (th.mmin_nm, th.mmax_nm),
        m_live,
        m_live.map(|x| torque.value(x)),
        ("|M| N·m", "°/s"),
    );
    // With every precondition met, the seating readout says where the job stands.
    let seat_next = super::seat_panel::update(app, frame);
    let text = match seat_next {
        Some(key) if me.holds_lease && !tripped && pre.iter().all(|p| p.met) => {
            tr_args(lang, T::NextAction, &[tr(lang, key)])
        }
        _ => view::next_action(lang, Card::Guiding, frame, &pre, me),
    };
    next("guide-next", app, "guide", text);
}

pub(super) fn unload(app: &App, frame: &TelemetryFrame, me: &Me<'_>) {
    let lang = app.lang;
    let pre = view::unload_preconditions(lang, frame, me);
    preconditions("unload-pre", &pre, lang);
    if let Some(cb) = dom::by_id("unload-fastened")
        .and_then(|e| wasm_bindgen::JsCast::dyn_into::<web_sys::HtmlInputElement>(e).ok())
        && cb.checked() != frame.fastened
        && !cb.matches(":focus").unwrap_or(false)
    {
        cb.set_checked(frame.fastened);
    }
    let phase = match frame.mode {
        Mode::Unloading { phase } => Some(phase),
        _ => None,
    };
    dom::show("unload-pause", phase == Some(UnloadPhase::Ramping));
    dom::show("unload-resume", phase == Some(UnloadPhase::Paused));
    dom::show(
        "unload-abort",
        matches!(phase, Some(UnloadPhase::Ramping | UnloadPhase::Paused)),
    );
    let ready = pre.iter().all(|p| p.met);
    dom::show("unload-hold", phase != Some(UnloadPhase::Complete));
    dom::set_enabled("unload-hold", ready || phase.is_some());
    if let Some(b) = dom::by_id("unload-hold") {
        dom::set_class(&b, "held", app.unload_hold.is_held());
        let label = match phase {
            Some(UnloadPhase::Aborting) => T::HoldToRestore,
            Some(UnloadPhase::Ramping) if frame.supervisor.enabling => T::Unloading,
            _ => T::HoldToUnload,
        };
        b.set_inner_text(tr(lang, label));
    }
    if let Some(u) = &frame.unload {
        let fraction = if u.duration_s > 0.0 {
            u.elapsed_s / u.duration_s
        } else {
            0.0
        };
        bar("unload-bar", fraction);
        dom::set_text(
            "unload-pct",
            &format!("{:.0} %", fraction.clamp(0.0, 1.0) * 100.0),
        );
        dom::set_text("unload-force", &quantity(u.measured_support_n, Unit::N));
        dom::set_text(
            "unload-target",
            &tr_args(
                lang,
                T::SupportTarget,
                &[&quantity(Some(u.target_support_n), Unit::N)],
            ),
        );
        charts::lines(
            "unload-chart",
            &app.cell.support,
            ["#d98200", "#1f5fbf"],
            &[(u.weight_n, "#5b6570"), (0.0, "#1f8f45")],
        );
        let complete = phase == Some(UnloadPhase::Complete);
        dom::show("unload-record", complete);
        if complete {
            let rows = [
                (
                    tr(lang, T::WeightHandedOver),
                    quantity(Some(u.weight_n), Unit::N),
                ),
                (
                    tr(lang, T::FinalSupport),
                    quantity(u.measured_support_n, Unit::N),
                ),
                (
                    tr(lang, T::Duration),
                    crate::format::duration_ms(Some(u.elapsed_s * 1e3)),
                ),
                (
                    tr(lang, T::AssemblyId),
                    frame
                        .open_assembly_id
                        .map(|id| format!("#{id}"))
                        .unwrap_or_else(|| NO_VALUE.to_string()),
                ),
            ];
            let html: String = rows
                .iter()
                .map(|(k, v)| format!("<tr><th>{}</th><td>{}</td></tr>", dom::esc(k), dom::esc(v)))
                .collect();
            dom::set_html("unload-record-t", &html);
        }
    }
    next(
        "unload-next",
        app,
        "unload",
        view::next_action(lang, Card::Unload, frame, &pre, me),
    );
}
