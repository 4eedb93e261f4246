//! The hold-to-run controls of the three motion steps: the calibration poses, hand guiding and
//! the gravity unload. Each has a big button (pointer held) and takes the space bar while its
//! card is on screen.
//!
//! Data flow: a press starts the step's motion if it is not running yet (calibration start,
//! guiding start, unload start) and marks the hold in [`App`]; [`super::session::heartbeat`]
//! then confirms the enabling to the server while any hold is held ([`App::enabling`]). A
//! release, a lost pointer, a blur or a hidden page ends the hold, and the cell stands still
//! (the unload ramp freezes where it is: the cell advances it only under the enabling).

use super::api::{self, path};
use super::app::App;
use super::commands::{input, may_command};
use super::dom;
use super::session::{self, AppRc};
use crate::hold::{HoldAction, HoldSource, HoldToRun};
use featherlift_protocol::calibration::{CalibrationStart, Stage};
use featherlift_protocol::motion::UnloadStart;
use featherlift_protocol::telemetry::Mode;
use wasm_bindgen::JsCast;
use web_sys::{Event, KeyboardEvent, PointerEvent};

/// The ramp time when the field is empty or invalid, s.
const DEFAULT_UNLOAD_S: f64 = 30.0;

/// Which step a hold runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The calibration poses.
    Calibration,
    /// Hand guiding.
    Guiding,
    /// The gravity unload ramp.
    Unload,
}

impl Step {
    /// Every step with a hold-to-run.
    pub const ALL: [Step; 3] = [Step::Calibration, Step::Guiding, Step::Unload];

    /// The hold button's element id.
    pub fn button_id(self) -> &'static str {
        match self {
            Step::Calibration => "cal-hold",
            Step::Guiding => "guide-hold",
            Step::Unload => "unload-hold",
        }
    }

    /// The card that takes the space bar for this step.
    fn card(self) -> &'static str {
        match self {
            Step::Calibration => "cal",
            Step::Guiding => "guide",
            Step::Unload => "unload",
        }
    }

    fn hold(self, app: &mut App) -> &mut HoldToRun {
        match self {
            Step::Calibration => &mut app.cal_hold,
            Step::Guiding => &mut app.guide_hold,
            Step::Unload => &mut app.unload_hold,
        }
    }
}

fn press(app: &AppRc, step: Step, source: HoldSource) {
    let started = {
        let mut a = app.borrow_mut();
        if !may_command(&a) || !a.cell.holds_lease {
            return;
        }
        let now = dom::now_ms();
        step.hold(&mut a).press(source, now) == Some(HoldAction::Start)
    };
    if !started {
        return;
    }
    if let Some(b) = dom::by_id(step.button_id()) {
        dom::set_class(&b, "held", true);
    }
    let mode = app.borrow().cell.frame.as_ref().map(|f| f.mode.clone());
    match step {
        Step::Calibration => start_calibration(app, mode.as_ref()),
        Step::Guiding if !matches!(mode, Some(Mode::HandGuiding { .. })) => {
            super::commands::start_guiding(app)
        }
        Step::Unload if !matches!(mode, Some(Mode::Unloading { .. })) => start_unload(app),
        _ => {}
    }
    session::heartbeat(app);
}

fn start_calibration(app: &AppRc, mode: Option<&Mode>) {
    let (stage, waiting) = {
        let a = app.borrow();
        let frame = a.cell.frame.as_ref();
        (
            frame
                .map(|f| crate::view::stage_for(&f.mounted))
                .unwrap_or(Stage::Offset),
            frame.is_some_and(|f| f.pending_calibration.is_some()),
        )
    };
    if matches!(mode, Some(Mode::Calibrating { .. })) || waiting {
        return;
    }
    let pose_count = match stage {
        Stage::Offset => None,
        _ => input("cal-pose-count").and_then(|i| i.value().parse::<u32>().ok()),
    };
    let body = CalibrationStart { stage, pose_count };
    session::run(app, "cal", async move {
        api::command(path::CAL_START, &body).await
    });
}

/// Starts the ramp on the first press; the hold then runs it.
fn start_unload(app: &AppRc) {
    let duration_s = input("unload-duration")
        .and_then(|i| i.value().trim().parse::<f64>().ok())
        .filter(|d| d.is_finite())
        .unwrap_or(DEFAULT_UNLOAD_S);
    session::run(app, "unload", async move {
        api::command(path::UNLOAD_START, &UnloadStart { duration_s }).await
    });
}

fn release(app: &AppRc, step: Step, source: Option<HoldSource>) {
    let stopped = {
        let mut a = app.borrow_mut();
        let hold = step.hold(&mut a);
        match source {
            Some(s) => hold.release(s),
            None => hold.cancel(),
        }
        .is_some()
    };
    if stopped {
        if let Some(b) = dom::by_id(step.button_id()) {
            dom::set_class(&b, "held", false);
        }
        session::heartbeat(app);
    }
}

fn release_all(app: &AppRc, source: Option<HoldSource>) {
    let held = app.borrow().enabling();
    for step in Step::ALL {
        release(app, step, source);
    }
    // No source: the page let go (blur, hidden): counted like a lapse.
    if source.is_none() && held && !app.borrow().enabling() {
        app.borrow_mut().count_hold_let_go();
    }
}

/// Attaches the hold buttons, the space bar and the focus/visibility releases.
pub fn wire(app: &AppRc) {
    for step in Step::ALL {
        let Some(button) = dom::by_id(step.button_id()) else {
            continue;
        };
        let (a, b) = (app.clone(), button.clone());
        dom::listen(&button, "pointerdown", move |e: PointerEvent| {
            e.prevent_default();
            let _ = b.set_pointer_capture(e.pointer_id());
            press(&a, step, HoldSource::Pointer(e.pointer_id()));
        });
        for ev in ["pointerup", "pointercancel", "lostpointercapture"] {
            let a = app.clone();
            dom::listen(&button, ev, move |e: PointerEvent| {
                release(&a, step, Some(HoldSource::Pointer(e.pointer_id())))
            });
        }
        dom::listen(&button, "contextmenu", |e: Event| e.prevent_default());
    }
    let Some(window) = web_sys::window() else {
        return;
    };
    let a = app.clone();
    dom::listen(&window, "keydown", move |e: KeyboardEvent| {
        if e.code() != "Space" || e.repeat() || typing(&e) {
            return;
        }
        // Not a click on the focused control (a checkbox would toggle, a button would fire).
        e.prevent_default();
        let card = a.borrow().card;
        if let Some(step) = Step::ALL.into_iter().find(|s| s.card() == card) {
            press(&a, step, HoldSource::SpaceBar);
        }
    });
    let a = app.clone();
    dom::listen(&window, "keyup", move |e: KeyboardEvent| {
        if e.code() == "Space" {
            if !typing(&e) {
                e.prevent_default();
            }
            release_all(&a, Some(HoldSource::SpaceBar));
        }
    });
    for ev in ["blur", "pagehide"] {
        let a = app.clone();
        dom::listen(&window, ev, move |_: Event| release_all(&a, None));
    }
    let a = app.clone();
    dom::listen(&dom::document(), "visibilitychange", move |_: Event| {
        if dom::document().hidden() {
            release_all(&a, None);
        }
    });
}

/// True when the key goes into a text field (there the space bar types a space); a checkbox,
/// radio button or slider takes no text, so the space bar holds to run there too.
fn typing(e: &KeyboardEvent) -> bool {
    let Some(el) = e
        .target()
        .and_then(|t| t.dyn_into::<web_sys::Element>().ok())
    else {
        return false;
    };
    match el.tag_name().as_str() {
        "TEXTAREA" | "SELECT" => true,
        "INPUT" => !matches!(
            el.get_attribute("type").as_deref(),
            Some("checkbox" | "radio" | "range" | "button")
        ),
        _ => false,
    }
}
