//! The panels' per-frame update (at most 30 Hz): status bar, pose readout, the step cards and
//! the events. Text comes from the string table and the formatting module;
//! the rules (preconditions, next action) from [`crate::view`].

use super::app::{App, Link};
use super::{charts, dom};
use crate::format::{NO_VALUE, Unit, number, quantity, vector3};
use crate::i18n::{Lang, T, tr, tr_args};
use crate::view::{self, Card, Me, Precondition};
use featherlift_protocol::calibration::Stage;
use featherlift_protocol::telemetry::{Mode, TelemetryFrame};

/// Updates every panel from the app's state.
pub fn update(app: &App) {
    status_bar(app);
    let Some(frame) = app.cell.frame.as_ref() else {
        return;
    };
    readout(frame);
    let username = app
        .cell
        .session
        .as_ref()
        .map(|s| s.username.as_str())
        .unwrap_or("");
    let me = Me {
        username,
        holds_lease: app.cell.holds_lease,
        observer: app
            .cell
            .session
            .as_ref()
            .is_some_and(|s| s.role == featherlift_protocol::auth::Role::Supervisor),
    };
    calibration(app, frame, &me);
    super::step_cards::guiding(app, frame, &me);
    super::step_cards::unload(app, frame, &me);
    events(app, frame);
    dom::set_text("hand-status", app.status_of("hand"));
}

fn stat(id: &str, text: &str, class: &str) {
    if let Some(el) = dom::by_id(id) {
        dom::set_el_text(&el, text);
        for c in ["ok", "bad", "warn"] {
            dom::set_class(&el, c, c == class);
        }
    }
}

fn status_bar(app: &App) {
    let lang = app.lang;
    let (conn, class) = match app.cell.link {
        Link::Up => (tr(lang, T::Connected), "ok"),
        Link::Connecting => (tr(lang, T::Connecting), "warn"),
        Link::Lost => (tr(lang, T::Disconnected), "bad"),
    };
    stat("conn-v", conn, class);
    dom::set_body_data(
        "conn",
        match app.cell.link {
            Link::Up => "up",
            Link::Connecting => "connecting",
            Link::Lost => "lost",
        },
    );
    let signed_in = app.cell.session.is_some();
    super::app::notice_if(
        app.cell.link == Link::Lost && signed_in,
        tr(lang, T::LinkLost),
    );
    if let Some(s) = &app.cell.session {
        let role = match s.role {
            featherlift_protocol::auth::Role::Operator => T::RoleOperator,
            featherlift_protocol::auth::Role::Supervisor => T::RoleSupervisor,
            featherlift_protocol::auth::Role::Engineer => T::RoleEngineer,
        };
        dom::set_text("user-v", &format!("{} · {}", s.username, tr(lang, role)));
    }
    let Some(frame) = app.cell.frame.as_ref() else {
        return;
    };
    let mode_class = match frame.mode {
        Mode::ProtectiveStop { .. } | Mode::Fault { .. } => "bad",
        Mode::Idle => "",
        _ => "ok",
    };
    let mut mode = tr(lang, view::mode_key(&frame.mode)).to_string();
    if frame.simulated {
        mode = format!("{mode} · {}", tr(lang, T::Simulation));
    }
    stat("mode-v", &mode, mode_class);
    let lease = match (&frame.lease_holder, app.cell.holds_lease) {
        (Some(who), true) => tr_args(lang, T::LeaseYou, &[who]),
        (Some(who), false) => who.clone(),
        (None, _) => tr(lang, T::LeaseFree).to_string(),
    };
    stat(
        "lease-v",
        &lease,
        if app.cell.holds_lease { "ok" } else { "" },
    );
    dom::show("lease-take", !app.cell.holds_lease);
    dom::show("lease-release", app.cell.holds_lease);
    let faults = view::faults(lang, frame);
    let text = if faults.is_empty() {
        tr(lang, T::FaultsNone).to_string()
    } else {
        faults.join(" · ")
    };
    stat(
        "faults-v",
        &text,
        if faults.is_empty() { "ok" } else { "bad" },
    );
    // Only a latched stop: after a re-arm the cell stands clear (the trip stays in the events).
    let stop = view::latched_cause(frame)
        .map(|c| crate::causes::text(lang, c))
        .unwrap_or_else(|| tr(lang, T::FaultsNone).to_string());
    stat(
        "stop-v",
        &stop,
        if view::latched(frame) { "bad" } else { "ok" },
    );
    // The way out of a latched stop from whichever card is open (the holder only).
    dom::show("stop-rearm", view::latched(frame) && app.cell.holds_lease);
    // The settings in force, by the first 8 hex digits of their checksum (the settings card and
    // every assembly record show the same).
    let sum = frame.settings_checksum.get(..8).unwrap_or("");
    stat("settings-sum-v", sum, "");
}

fn cells(id: &str, values: &[String]) {
    if let Some(row) = dom::by_id(id) {
        let tds = row.children();
        for (i, v) in values.iter().enumerate() {
            if let Some(td) = tds.item(i as u32) {
                dom::set_el_text(&td, v);
            }
        }
    }
}

fn readout(frame: &TelemetryFrame) {
    let pose: Vec<String> = match &frame.tool_pose_in_base {
        Some(p) => p
            .position_mm
            .iter()
            .map(|v| quantity(Some(*v), Unit::Mm))
            .chain(p.abc_deg.iter().map(|v| quantity(Some(*v), Unit::Deg)))
            .collect(),
        None => vec![NO_VALUE.to_string(); 6],
    };
    cells("pose-row", &pose);
    let joints: Vec<String> = match &frame.joints_deg {
        Some(j) => j.iter().map(|v| quantity(Some(*v), Unit::Deg)).collect(),
        None => vec![NO_VALUE.to_string(); 6],
    };
    cells("joints-row", &joints);
}

pub(super) fn preconditions(id: &str, pre: &[Precondition], lang: Lang) {
    let mut html = String::new();
    for p in pre {
        let (class, flag) = if p.met {
            ("met", tr(lang, T::Met))
        } else {
            ("unmet", tr(lang, T::NotMet))
        };
        html.push_str(&format!(
            "<li class=\"{class}\"><span class=\"flag\">{}</span><span class=\"what\">{}</span><span class=\"why\">{}</span></li>",
            dom::esc(flag),
            dom::esc(&p.label),
            dom::esc(&p.why)
        ));
    }
    dom::set_html(id, &html);
}

pub(super) fn next(id: &str, app: &App, card_key: &str, text: String) {
    let status = app.status_of(card_key);
    dom::set_text(id, if status.is_empty() { &text } else { status });
}

fn stage_name(lang: Lang, stage: Stage) -> &'static str {
    tr(
        lang,
        match stage {
            Stage::Offset => T::CalStageOffset,
            Stage::Fixture => T::CalStageFixture,
            Stage::Payload => T::CalStagePayload,
        },
    )
}

fn calibration(app: &App, frame: &TelemetryFrame, me: &Me<'_>) {
    let lang = app.lang;
    let pre = view::calibration_preconditions(lang, frame, me);
    preconditions("cal-pre", &pre, lang);
    let mut html = String::new();
    for stage in [Stage::Offset, Stage::Fixture, Stage::Payload] {
        let fit = match stage {
            Stage::Offset => &frame.offset_calibration,
            Stage::Fixture => &frame.fixture_calibration,
            Stage::Payload => &frame.payload_calibration,
        };
        let done = fit.as_ref().is_some_and(|a| a.valid);
        let class = match (stage == view::stage_for(&frame.mounted), done) {
            (true, true) => "current done",
            (true, false) => "current",
            (false, true) => "done",
            (false, false) => "",
        };
        let name = format!("{stage:?}").to_lowercase();
        html.push_str(&format!(
            "<li class=\"{class}\" data-stage=\"{name}\">{}</li>",
            dom::esc(stage_name(lang, stage))
        ));
    }
    dom::set_html("cal-stages", &html);
    mount_selects(app, frame);
    let (done, count) = match &frame.calibration_progress {
        Some(p) => (p.poses_done, p.pose_count),
        None => match &frame.pending_calibration {
            Some(f) => (f.pose_count, f.pose_count),
            None => (0, 0),
        },
    };
    dom::set_text(
        "cal-poses",
        &tr_args(
            lang,
            T::CalPlannedPoses,
            &[&if count > 0 {
                count.to_string()
            } else {
                NO_VALUE.to_string()
            }],
        ),
    );
    dom::set_text(
        "cal-pose-of",
        &tr_args(
            lang,
            T::CalPoseDone,
            &[&done.to_string(), &count.to_string()],
        ),
    );
    bar(
        "cal-bar",
        if count > 0 {
            f64::from(done) / f64::from(count)
        } else {
            0.0
        },
    );
    monitor_line(lang, frame);
    fit_panel(app, frame);
    // Offered as soon as the part's fit is accepted (verification is what makes the
    // calibration valid for guiding), and while it runs.
    let verifying = matches!(frame.mode, Mode::Verifying)
        || (frame.pending_calibration.is_none()
            && frame.payload_calibration.as_ref().is_some_and(|p| p.valid));
    dom::show("cal-verify", verifying);
    if verifying {
        let fmin = app.scene.thresholds.fmin_n;
        let live = app
            .cell
            .residual
            .latest()
            .map(|v| v[0])
            .or_else(|| view::force_magnitude(frame.residual_at_rest_in_tool.as_ref()));
        dom::set_text(
            "cal-verify-v",
            &format!(
                "|F| {}  (Fmin {})",
                quantity(live, Unit::N),
                quantity(Some(fmin), Unit::N)
            ),
        );
        charts::lines(
            "cal-verify-chart",
            &app.cell.residual,
            ["#1f5fbf"],
            &[(fmin, "#1f8f45")],
        );
    }
    next(
        "cal-next",
        app,
        "cal",
        view::next_action(lang, Card::Calibration, frame, &pre, me),
    );
}

/// The calibration collision monitor while a stage runs: now, peak and limit.
fn monitor_line(lang: Lang, frame: &TelemetryFrame) {
    let monitor = frame
        .calibration_progress
        .as_ref()
        .and_then(|p| p.collision_monitor);
    dom::show("cal-monitor", monitor.is_some());
    if let Some(m) = monitor {
        let n = |v: f64| format!("{v:.0}");
        dom::set_text(
            "cal-monitor",
            &tr_args(
                lang,
                T::CalMonitor,
                &[&n(m.deviation_n), &n(m.peak_n), &n(m.limit_n)],
            ),
        );
    }
}

fn mount_selects(app: &App, frame: &TelemetryFrame) {
    let Some(loads) = &app.cell.loads else { return };
    for (id, kind, mounted) in [
        (
            "mount-fixture",
            featherlift_protocol::loads::LoadKind::Fixture,
            frame.mounted.fixture,
        ),
        (
            "mount-payload",
            featherlift_protocol::loads::LoadKind::Payload,
            frame.mounted.payload,
        ),
    ] {
        let Some(select) = dom::by_id(id)
            .and_then(|e| wasm_bindgen::JsCast::dyn_into::<web_sys::HtmlSelectElement>(e).ok())
        else {
            continue;
        };
        if select.matches(":focus").unwrap_or(false) {
            continue;
        }
        let mut html = format!(
            "<option value=\"\">{}</option>",
            dom::esc(tr(app.lang, T::NoneMounted))
        );
        for l in loads.loads.iter().filter(|l| l.spec.kind == kind) {
            let selected = if mounted == Some(l.id) {
                " selected"
            } else {
                ""
            };
            html.push_str(&format!(
                "<option value=\"{}\"{selected}>{} ({})</option>",
                l.id,
                dom::esc(&l.spec.name),
                quantity(Some(l.spec.mass_kg), Unit::Kg)
            ));
        }
        // Compared with what was written last, not with inner_html(): the browser serialises
        // it differently (entities), and rewriting on every refresh would throw away the
        // operator's choice before they press Declare.
        let ds = select.dataset();
        if ds.get("built").as_deref() != Some(html.as_str()) {
            select.set_inner_html(&html);
            let _ = ds.set("built", &html);
        }
    }
}

fn fit_panel(app: &App, frame: &TelemetryFrame) {
    let lang = app.lang;
    let Some(fit) = frame.pending_calibration.as_ref() else {
        dom::show("cal-fit", false);
        if let Some(why) = &frame.calibration_failure {
            dom::show("cal-fit", true);
            dom::set_text("cal-fit-title", why);
        }
        return;
    };
    dom::show("cal-fit", true);
    dom::set_text(
        "cal-fit-title",
        &tr_args(lang, T::FitTitle, &[stage_name(lang, fit.stage)]),
    );
    dom::set_text("fit-r", &number(Some(fit.r), 4));
    dom::set_text(
        "fit-sigma",
        &format!(
            "{} / {}",
            quantity(Some(fit.sigma_n), Unit::N),
            quantity(Some(fit.sigma_nm), Unit::Nm)
        ),
    );
    dom::set_text("fit-mass", &quantity(Some(fit.mass_kg), Unit::Kg));
    dom::set_text("fit-com", &vector3(Some(fit.com_in_tool_mm), Unit::Mm));
    let settings = app.cell.settings.as_ref();
    let k = settings.map(|s| s.fit_sigma_factor_k).unwrap_or(0.5);
    let r_min = settings.map(|s| s.fit_min_correlation).unwrap_or(0.95);
    let sigma_max = k * app.scene.thresholds.fmin_n;
    // The stored result of this same pending fit (fetched when it appears); its condition
    // number says how well the poses pin the parameters down.
    let cond = app
        .cell
        .cal_result
        .as_ref()
        .filter(|r| r.stage == fit.stage && r.pose_count == fit.pose_count)
        .and_then(|r| r.condition_number);
    dom::set_text("fit-cond", &number(cond, 1));
    let verdict = if fit.valid {
        tr_args(
            lang,
            T::VerdictPass,
            &[&number(Some(r_min), 2), &quantity(Some(sigma_max), Unit::N)],
        )
    } else {
        let mut why = Vec::new();
        if fit.r < r_min {
            why.push(format!(
                "R {} < {}",
                number(Some(fit.r), 3),
                number(Some(r_min), 2)
            ));
        }
        if fit.sigma_n > sigma_max {
            why.push(format!(
                "σ {} > {}",
                quantity(Some(fit.sigma_n), Unit::N),
                quantity(Some(sigma_max), Unit::N)
            ));
        }
        tr_args(lang, T::VerdictFail, &[&why.join(", ")])
    };
    if let Some(el) = dom::by_id("cal-verdict") {
        dom::set_el_text(&el, &verdict);
        dom::set_class(&el, "pass", fit.valid);
        dom::set_class(&el, "fail", !fit.valid);
    }
    dom::set_enabled("cal-accept", fit.valid);
    if let Some(result) = &app.cell.cal_result {
        charts::bars("cal-resid", &result.residuals_n, sigma_max, "N");
    }
}

pub(super) fn bar(id: &str, fraction: f64) {
    if let Some(el) = dom::by_id(id) {
        let _ = el.style().set_property(
            "width",
            &format!("{:.1}%", (fraction.clamp(0.0, 1.0) * 100.0)),
        );
    }
}

fn events(app: &App, frame: &TelemetryFrame) {
    let lang = app.lang;
    dom::set_text("ev-step", tr(lang, view::mode_key(&frame.mode)));
    dom::set_text(
        "ev-operator",
        frame
            .lease_holder
            .as_deref()
            .unwrap_or(tr(lang, T::LeaseFree)),
    );
    let html: String = app
        .cell
        .events
        .iter()
        .map(|e| format!("<li>{}</li>", dom::esc(e)))
        .collect();
    dom::set_html("events-list", &html);
    // The supervisor's strip: the same, short.
    dom::set_text("sup-step", tr(lang, view::mode_key(&frame.mode)));
    dom::set_text(
        "sup-operator",
        frame
            .lease_holder
            .as_deref()
            .unwrap_or(tr(lang, T::LeaseFree)),
    );
    let recent: String = app
        .cell
        .events
        .iter()
        .take(5)
        .map(|e| format!("<li>{}</li>", dom::esc(e)))
        .collect();
    dom::set_html("sup-events", &recent);
}
