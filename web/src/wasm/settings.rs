//! The settings card: the form built from the server's settings (rounded values, units, allowed
//! ranges, the defaults), checked as the engineer types and again on Save with the
//! rules of [`crate::settings_form`]. A wrong value is refused in place, with its sentence under
//! its own field, and nothing is sent; a value laxer than the default is marked. The server's
//! own refusal, if any, is shown beside Save. Save proposes the change; it applies when a second
//! engineer, or an engineer at a cell station, presses Confirm (the server decides who may).

use super::api::{self, path};
use super::app::App;
use super::commands::input;
use super::dom;
use super::session::AppRc;
use crate::i18n::{T, tr, tr_args};
use crate::settings_form::{self, FIELDS, Problem};
use featherlift_protocol::settings::{ConfirmSettings, Settings, SettingsProposal};
use wasm_bindgen_futures::spawn_local;
use web_sys::Event;

/// Rebuilds the form from the server's settings, in the current language.
pub fn render(app: &App) {
    let Some(settings) = &app.cell.settings else {
        return;
    };
    let Ok(serde_json::Value::Object(values)) = serde_json::to_value(settings) else {
        return;
    };
    let mut html = String::new();
    for f in FIELDS {
        let name = f.name;
        let value = values
            .get(name)
            .and_then(|v| v.as_f64())
            .map(|v| settings_form::display(v, f.decimals))
            .unwrap_or_default();
        html.push_str(&format!(
            "<label for=\"set-{name}\">{label}</label>\
             <input id=\"set-{name}\" data-field=\"{name}\" inputmode=\"decimal\" value=\"{value}\">\
             <span class=\"unit\">{unit}</span>\
             <div class=\"range\" id=\"range-{name}\">{range}</div>\
             <div class=\"mark\" id=\"mark-{name}\" hidden></div>\
             <div class=\"err\" id=\"err-{name}\" hidden></div>",
            label = dom::esc(tr(app.lang, f.label)),
            unit = dom::esc(f.unit),
            range = dom::esc(&f.range_text(app.lang)),
        ));
    }
    dom::set_html("settings-form", &html);
    show_check(app);
}

/// Checks as the engineer types, and saves on Save.
pub fn wire(app: &AppRc) {
    let a = app.clone();
    dom::on("settings-form", "input", move |_: Event| {
        show_check(&a.borrow());
        dom::set_text("settings-status", "");
    });
    let a = app.clone();
    dom::on("settings-save", "click", move |_: Event| save(&a));
    let a = app.clone();
    dom::on("settings-confirm", "click", move |_: Event| confirm(&a));
    let a = app.clone();
    dom::on("settings-withdraw", "click", move |_: Event| withdraw(&a));
}

/// Shows the change waiting for confirmation (or hides the row).
fn show_proposal(app: &AppRc, proposal: Option<SettingsProposal>) {
    let lang = app.borrow().lang;
    if let Some(p) = &proposal {
        let short = p.checksum.get(..12).unwrap_or(&p.checksum);
        dom::set_text(
            "settings-proposal-text",
            &tr_args(lang, T::SetProposed, &[&p.proposed_by, short]),
        );
    }
    dom::show("settings-proposal", proposal.is_some());
    if proposal.is_some()
        && let Some(row) = dom::by_id("settings-proposal")
    {
        row.scroll_into_view();
    }
    app.borrow_mut().cell.settings_proposal = proposal;
}

/// Reads the change waiting for confirmation, if any (when the card opens).
pub fn refresh_proposal(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        let proposal = api::get::<SettingsProposal>(path::SETTINGS_PROPOSAL)
            .await
            .ok();
        show_proposal(&app, proposal);
    });
}

fn confirm(app: &AppRc) {
    let (lang, proposal) = {
        let a = app.borrow();
        (a.lang, a.cell.settings_proposal.clone())
    };
    let Some(p) = proposal else { return };
    let body = ConfirmSettings {
        proposal_id: p.id,
        checksum: p.checksum,
    };
    let app = app.clone();
    spawn_local(async move {
        match api::post::<_, Settings>(path::SETTINGS_CONFIRM, &body).await {
            Ok(saved) => {
                app.borrow_mut().set_settings(saved);
                show_proposal(&app, None);
                dom::set_text("settings-status", tr(lang, T::Saved));
                dom::set_class_id("settings-status", "bad", false);
            }
            Err(e) => {
                dom::set_text(
                    "settings-status",
                    &tr_args(lang, T::Refused, &[&e.text(lang)]),
                );
                dom::set_class_id("settings-status", "bad", true);
            }
        }
    });
}

fn withdraw(app: &AppRc) {
    let app = app.clone();
    spawn_local(async move {
        let _ = api::delete(path::SETTINGS_PROPOSAL).await;
        show_proposal(&app, None);
        dom::set_text("settings-status", "");
    });
}

fn texts() -> Vec<String> {
    FIELDS
        .iter()
        .map(|f| {
            input(&format!("set-{}", f.name))
                .map(|i| i.value())
                .unwrap_or_default()
        })
        .collect()
}

/// The dead band's hysteresis (force, torque) of the current settings: Fmin and Mmin must clear it.
fn hysteresis(app: &App) -> (f64, f64) {
    app.cell
        .settings
        .map(|s| (s.deadband_hysteresis_n, s.deadband_hysteresis_nm))
        .unwrap_or((0.0, 0.0))
}

/// Checks the form and shows each field's problem under it and each laxer-than-default mark;
/// gives the values if all are fine.
fn show_check(app: &App) -> Option<Vec<f64>> {
    let texts = texts();
    let result = settings_form::check(&texts, hysteresis(app));
    let problems: &[(usize, Problem)] = match &result {
        Ok(_) => &[],
        Err(p) => p,
    };
    for (i, f) in FIELDS.iter().enumerate() {
        let problem = problems.iter().find(|(j, _)| *j == i);
        let text = problem
            .map(|(_, p)| settings_form::message(app.lang, i, p))
            .unwrap_or_default();
        dom::set_text(&format!("err-{}", f.name), &text);
        dom::show(&format!("err-{}", f.name), problem.is_some());
        let mark = settings_form::parse_number(&texts[i])
            .filter(|_| problem.is_none())
            .and_then(|v| f.default_mark(app.lang, v))
            .unwrap_or_default();
        dom::set_text(&format!("mark-{}", f.name), &mark);
        dom::show(&format!("mark-{}", f.name), !mark.is_empty());
        if let Some(el) = input(&format!("set-{}", f.name)) {
            dom::set_class(&el, "invalid", problem.is_some());
            dom::set_class(&el, "laxer", !mark.is_empty());
            el.set_attribute(
                "aria-invalid",
                if problem.is_some() { "true" } else { "false" },
            )
            .ok();
        }
    }
    result.ok()
}

fn save(app: &AppRc) {
    let lang = app.borrow().lang;
    let Some(values) = show_check(&app.borrow()) else {
        dom::set_text("settings-status", tr(lang, T::SetNotSaved));
        dom::set_class_id("settings-status", "bad", true);
        return;
    };
    let Some(current) = app.borrow().cell.settings else {
        return;
    };
    let Ok(serde_json::Value::Object(mut body)) = serde_json::to_value(current) else {
        return;
    };
    for (f, v) in FIELDS.iter().zip(values) {
        body.insert(f.name.to_string(), serde_json::json!(v));
    }
    let app = app.clone();
    spawn_local(async move {
        let answer =
            api::put::<_, SettingsProposal>(path::SETTINGS, &serde_json::Value::Object(body)).await;
        match answer {
            Ok(proposal) => {
                show_proposal(&app, Some(proposal));
                dom::set_text("settings-status", "");
                dom::set_class_id("settings-status", "bad", false);
            }
            Err(e) => {
                dom::set_text(
                    "settings-status",
                    &tr_args(lang, T::Refused, &[&e.text(lang)]),
                );
                dom::set_class_id("settings-status", "bad", true);
            }
        }
    });
}
