//! The panels' per-frame update (at most 30 Hz): status bar, pose readout, the step cards and
//! the events. Text comes from the string table and the formatting module;
//! the rules (preconditions, next action) from [`crate::view`].

use super::app::{App, Link};
use super::{charts, dom};
use crate::format::{NO_VALUE, Unit, number, quantity, vector3};
use crate::i18n::{Lang, T, tr, tr_args};
use crate::view::{self, Card, Me, Precondition};
use featherlift_core::follow::SCurve;
use featherlift_protocol::calibration::Stage;
use featherlift_protocol::telemetry::{Mode, TelemetryFrame, UnloadPhase};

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
    guiding(app, frame, &me);
    unload(app, frame, &me);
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

fn preconditions(id: &str, pre: &[Precondition], lang: Lang) {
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

fn next(id: &str, app: &App, card_key: &str, text: String) {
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

fn bar(id: &str, fraction: f64) {
    if let Some(el) = dom::by_id(id) {
        let _ = el.style().set_property(
            "width",
            &format!("{:.1}%", (fraction.clamp(0.0, 1.0) * 100.0)),
        );
    }
}

fn guiding(app: &App, frame: &TelemetryFrame, me: &Me<'_>) {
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
    next(
        "guide-next",
        app,
        "guide",
        view::next_action(lang, Card::Guiding, frame, &pre, me),
    );
}

fn unload(app: &App, frame: &TelemetryFrame, me: &Me<'_>) {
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
