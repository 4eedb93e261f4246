//! The command controls: protective stop, lease, sign-in (the hold-to-run buttons are in
//! [`super::holds`]), calibration decisions, guiding options, re-arm, unload, and the virtual hand
//! (the settings card is [`super::settings`]).
//!
//! Nothing here commands the arm on a supervisor's page: the buttons are hidden by the page
//! (`body[data-role=supervisor] .command`) and [`may_command`] refuses again before any request;
//! the server refuses a third time. The protective stop is the one exception, for everyone.

use super::api::{self, path};
use super::app::App;
use super::dom;
use super::session::{self, AppRc};
use featherlift_protocol::auth::Role;
use featherlift_protocol::calibration::{CalibrationDecision, CalibrationResult};
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::motion::{GuidingStart, GuidingSubMode, VirtualHand};
use featherlift_protocol::settings::{LockFrameWire, WireAxisLocks};
use featherlift_protocol::telemetry::Mode;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::spawn_local;
use web_sys::{Event, HtmlInputElement, KeyboardEvent, PointerEvent};

/// False on a supervisor's page, or with no session.
pub fn may_command(app: &App) -> bool {
    app.cell
        .session
        .as_ref()
        .is_some_and(|s| s.role != Role::Supervisor)
}

/// Attaches every command listener once.
pub fn wire(app: &AppRc) {
    let a = app.clone();
    // pointerdown, not click: the stop acts on touch, before the finger lifts.
    dom::on("estop", "pointerdown", move |_: PointerEvent| {
        session::protective_stop(&a)
    });
    let a = app.clone();
    dom::on("estop", "keydown", move |e: KeyboardEvent| {
        if e.key() == "Enter" || e.key() == " " {
            session::protective_stop(&a);
        }
    });
    let a = app.clone();
    dom::on("lease-take", "click", move |_: Event| {
        session::take_lease(&a)
    });
    let a = app.clone();
    dom::on("lease-release", "click", move |_: Event| {
        session::release_lease(&a)
    });
    let a = app.clone();
    dom::on("signin-form", "submit", move |e: Event| {
        e.prevent_default();
        let user = input("signin-user").map(|i| i.value()).unwrap_or_default();
        let pass = input("signin-pass").map(|i| i.value()).unwrap_or_default();
        session::sign_in(&a, user, pass);
    });
    let a = app.clone();
    dom::on("signout", "click", move |_: Event| session::sign_out(&a));
    super::holds::wire(app);
    wire_calibration(app);
    wire_guiding(app);
    wire_unload(app);
    super::settings::wire(app);
    super::hand::wire(app);
    wire_sim_acts(app);
}

/// The technician's physical acts on the simulated cell (the server refuses them on real
/// drivers, and unless the arm stands still).
fn wire_sim_acts(app: &AppRc) {
    for (id, p, what) in [
        (
            "sim-fixture-remove",
            path::SIM_FIXTURE_REMOVE,
            "fixture taken off",
        ),
        (
            "sim-fixture-mount",
            path::SIM_FIXTURE_MOUNT,
            "fixture mounted",
        ),
        (
            "sim-payload-remove",
            path::SIM_PAYLOAD_REMOVE,
            "part taken off",
        ),
        (
            "sim-payload-clamp",
            path::SIM_PAYLOAD_CLAMP,
            "part clamped on",
        ),
        ("sim-fasten", path::SIM_FASTEN, "part fastened"),
        ("sim-clamps-open", path::SIM_CLAMPS_OPEN, "clamps opened"),
    ] {
        let a = app.clone();
        dom::on(id, "click", move |_: Event| {
            if !may_command(&a.borrow()) {
                return;
            }
            let app = a.clone();
            spawn_local(async move {
                match api::command(p, &serde_json::json!({})).await {
                    Ok(()) => {
                        let mut a = app.borrow_mut();
                        a.card_status("hand", "");
                        a.log_event(&format!("simulation: {what}"));
                    }
                    Err(e) => app.borrow_mut().refused("hand", &e),
                }
            });
        });
    }
}

/// The `<input>` with `id`.
pub fn input(id: &str) -> Option<HtmlInputElement> {
    dom::by_id(id)?.dyn_into().ok()
}

fn wire_calibration(app: &AppRc) {
    let a = app.clone();
    dom::on("mount-apply", "click", move |_: Event| {
        let pick = |id: &str| {
            dom::by_id(id)
                .and_then(|e| e.dyn_into::<web_sys::HtmlSelectElement>().ok())
                .and_then(|s| s.value().parse::<u32>().ok())
        };
        let body = MountedLoads {
            fixture: pick("mount-fixture"),
            payload: pick("mount-payload"),
        };
        if !may_command(&a.borrow()) {
            return;
        }
        let app = a.clone();
        spawn_local(async move {
            match api::put::<_, serde_json::Value>(path::LOADS_MOUNTED, &body).await {
                Ok(_) => {
                    let mut a = app.borrow_mut();
                    a.card_status("cal", "");
                    let name = |id: Option<u32>| {
                        a.cell
                            .loads
                            .as_ref()
                            .and_then(|l| l.loads.iter().find(|l| Some(l.id) == id))
                            .map_or_else(|| "—".to_string(), |l| l.spec.name.clone())
                    };
                    let text = format!(
                        "loads declared: {} / {}",
                        name(body.fixture),
                        name(body.payload)
                    );
                    a.log_event(&text);
                }
                Err(e) => app.borrow_mut().refused("cal", &e),
            }
        });
    });
    let a = app.clone();
    dom::on("cal-accept", "click", move |_: Event| {
        if may_command(&a.borrow()) {
            decide_calibration(&a, path::CAL_ACCEPT);
        }
    });
    let a = app.clone();
    dom::on("cal-verify-start", "click", move |_: Event| {
        if may_command(&a.borrow()) {
            session::run(&a, "cal", async {
                api::command(path::CAL_VERIFY, &serde_json::json!({})).await
            });
        }
    });
    // After a verification at rest: the residual it measured taken into the offset (the
    // sensor's drift since the calibration), so a light push is followed along its own line.
    let a = app.clone();
    dom::on("cal-retare", "click", move |_: Event| {
        if !may_command(&a.borrow()) {
            return;
        }
        let app = a.clone();
        spawn_local(async move {
            match api::command(path::RETARE, &serde_json::json!({})).await {
                Ok(()) => {
                    let mut a = app.borrow_mut();
                    a.card_status("cal", "");
                    a.log_event("re-tared at rest");
                }
                Err(e) => app.borrow_mut().refused("cal", &e),
            }
        });
    });
    let a = app.clone();
    dom::on("cal-redo", "click", move |_: Event| {
        if may_command(&a.borrow()) {
            decide_calibration(&a, path::CAL_REJECT);
        }
    });
}

/// Accepts or rejects (`path`) the pending fit shown, named by the stored id its telemetry
/// frame carries: the server refuses any other (`stale_calibration`), so a decision never
/// lands on a fit the engineer did not see.
fn decide_calibration(app: &AppRc, path: &'static str) {
    let id = app
        .borrow()
        .cell
        .frame
        .as_ref()
        .and_then(|f| f.pending_calibration_id);
    session::run(app, "cal", async move {
        let Some(calibration_id) = id else {
            return Err(api::ApiError {
                status: 0,
                code: "not_stored".into(),
                message: "the fit is still being stored; decide again in a moment".into(),
                ..Default::default()
            });
        };
        api::command(path, &CalibrationDecision { calibration_id }).await
    });
}

/// The guiding sub-mode the operator chose.
fn sub_mode(app: &App) -> GuidingSubMode {
    let c = &app.cell;
    match c.guide_mode.as_str() {
        "translation" => GuidingSubMode::TranslationOnly,
        "rotation" => GuidingSubMode::RotationOnly,
        "axis_locks" => GuidingSubMode::Locks {
            locks: WireAxisLocks {
                frame: LockFrameWire::Tool,
                linear: [c.guide_locks[0], c.guide_locks[1], c.guide_locks[2]],
                angular: [c.guide_locks[3], c.guide_locks[4], c.guide_locks[5]],
            },
        },
        "insertion" => {
            let mut axis = [0.0; 3];
            axis[c.guide_axis.min(2)] = 1.0;
            GuidingSubMode::Insertion { axis_in_tool: axis }
        }
        _ => GuidingSubMode::Free,
    }
}

pub(super) fn start_guiding(app: &AppRc) {
    let body = {
        let a = app.borrow();
        GuidingStart {
            sub_mode: sub_mode(&a),
            speed_scale: Some(a.cell.guide_speed),
        }
    };
    session::run(app, "guide", async move {
        api::command(path::GUIDE_START, &body).await
    });
}

fn guiding_now(app: &AppRc) -> bool {
    matches!(
        app.borrow().cell.frame.as_ref().map(|f| &f.mode),
        Some(Mode::HandGuiding { .. })
    )
}

fn wire_guiding(app: &AppRc) {
    for button in dom::all("#guide-modes .mode") {
        let a = app.clone();
        let mode = button.dataset().get("mode").unwrap_or_default();
        dom::listen(&button, "click", move |_: Event| {
            a.borrow_mut().cell.guide_mode = mode.clone();
            for b in dom::all("#guide-modes .mode") {
                dom::set_class(
                    &b,
                    "active",
                    b.dataset().get("mode").as_deref() == Some(mode.as_str()),
                );
            }
            dom::show("guide-locks", mode == "axis_locks");
            dom::show("guide-insertion", mode == "insertion");
            if guiding_now(&a) {
                start_guiding(&a);
            }
        });
    }
    if let Some(first) = dom::all("#guide-modes .mode").first() {
        dom::set_class(first, "active", true);
    }
    for (i, cb) in dom::all("#guide-locks input").into_iter().enumerate() {
        let a = app.clone();
        dom::listen(&cb, "change", move |e: Event| {
            let checked = e
                .target()
                .and_then(|t| t.dyn_into::<HtmlInputElement>().ok())
                .is_some_and(|i| i.checked());
            a.borrow_mut().cell.guide_locks[i.min(5)] = checked;
            if guiding_now(&a) {
                start_guiding(&a);
            }
        });
    }
    for (i, radio) in dom::all("#guide-insertion input").into_iter().enumerate() {
        let a = app.clone();
        dom::listen(&radio, "change", move |_: Event| {
            a.borrow_mut().cell.guide_axis = i;
            if guiding_now(&a) {
                start_guiding(&a);
            }
        });
    }
    let a = app.clone();
    dom::on("guide-speed", "input", move |_: Event| {
        let pct = input("guide-speed")
            .and_then(|i| i.value().parse::<f64>().ok())
            .unwrap_or(50.0);
        a.borrow_mut().cell.guide_speed = (pct / 100.0).clamp(0.1, 1.0);
        dom::set_text("guide-speed-v", &format!("{pct:.0} %"));
    });
    let a = app.clone();
    dom::on("guide-speed", "change", move |_: Event| {
        if guiding_now(&a) {
            start_guiding(&a);
        }
    });
    let a = app.clone();
    dom::on("guide-stop", "click", move |_: Event| {
        if may_command(&a.borrow()) {
            session::run(&a, "guide", async {
                api::command(path::GUIDE_STOP, &serde_json::json!({})).await
            });
        }
    });
    for id in ["guide-rearm", "stop-rearm"] {
        let a = app.clone();
        dom::on(id, "click", move |_: Event| {
            if may_command(&a.borrow()) {
                session::run(&a, "guide", async {
                    api::command(path::RESET, &serde_json::json!({})).await
                });
            }
        });
    }
}

fn wire_unload(app: &AppRc) {
    let a = app.clone();
    dom::on("unload-fastened", "change", move |_: Event| {
        let fastened = input("unload-fastened").is_some_and(|i| i.checked());
        if may_command(&a.borrow()) {
            session::run(&a, "unload", async move {
                api::command(
                    path::UNLOAD_FASTENED,
                    &serde_json::json!({ "fastened": fastened }),
                )
                .await
            });
        }
    });
    for (id, p) in [
        ("unload-pause", path::UNLOAD_PAUSE),
        ("unload-resume", path::UNLOAD_RESUME),
        ("unload-abort", path::UNLOAD_ABORT),
    ] {
        let a = app.clone();
        dom::on(id, "click", move |_: Event| {
            if may_command(&a.borrow()) {
                session::run(&a, "unload", async move {
                    api::command(p, &serde_json::json!({})).await
                });
            }
        });
    }
}

/// Work after each animation frame: fetch a pending fit's residuals, and read the simulated
/// structure again when it is due.
pub fn after_frame(app: &AppRc, now_ms: f64) {
    session::refresh_structure(app, now_ms);
    let need = std::mem::take(&mut app.borrow_mut().cell.need_result);
    if need {
        let a = app.clone();
        spawn_local(async move {
            if let Ok(result) = api::get::<CalibrationResult>(path::CAL_RESULT).await {
                a.borrow_mut().cell.cal_result = Some(result);
            }
        });
    }
}

/// Sends the virtual hand's push (every 100 ms while it pushes). Called from the 100 ms timer,
/// not from the animation frames: those slow down with the 3D view's frame budget.
pub fn send_hand_push(app: &AppRc) {
    let now_ms = dom::now_ms();
    let push = {
        let mut a = app.borrow_mut();
        match a.cell.hand {
            Some(h) if now_ms - a.cell.hand_sent_ms >= 90.0 => {
                a.cell.hand_sent_ms = now_ms;
                Some(h)
            }
            _ => None,
        }
    };
    if let Some(p) = push {
        let body = VirtualHand {
            force_in_base_n: p.force_in_base_n,
            torque_in_base_nm: p.torque_in_base_nm,
            point_in_load_mm: p.point_in_load_mm,
            duration_ms: 250,
        };
        session::run(app, "hand", async move {
            api::command(path::SIM_HAND, &body).await
        });
    }
}
