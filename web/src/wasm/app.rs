//! The HMI's state and its per-frame update.
//!
//! Data flow: the session (telemetry socket, REST answers, see [`super::session`]) writes into
//! [`App::cell`]; [`App::apply_frame`] folds each telemetry frame into the chart envelopes, the
//! event log and the scene input. Once per animation frame [`App::frame`] draws the 3D view, and
//! at most 30 times a second the charts and the panels ([`super::panels`]).

use super::{charts, dom, panels, render::Renderer};
use crate::camera::OrbitCamera;
use crate::hold::HoldToRun;
use crate::i18n::{Lang, T, tr, tr_args};
use crate::pacing::FramePacer;
use crate::plot::Envelope;
use crate::scene::{self, SceneInput, Thresholds};
use crate::shapes::Shape;
use crate::telemetry_scene::MountedShapes;
use featherlift_core::kinematics::model::RobotModel;
use featherlift_protocol::auth::SessionInfo;
use featherlift_protocol::calibration::CalibrationResult;
use featherlift_protocol::loads::LoadList;
use featherlift_protocol::settings::Settings;
use featherlift_protocol::telemetry::{Mode, TelemetryFrame};
use nalgebra::{Isometry3, Vector3};
use std::collections::VecDeque;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

/// Seconds of wrench history on the chart.
pub const WRENCH_WINDOW_S: f64 = 10.0;
/// How often the charts and panels are refreshed, ms (a person reads no faster).
const PANEL_PERIOD_MS: f64 = 100.0;
/// Events kept for the events card.
const EVENTS_KEPT: usize = 40;

/// The telemetry link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Opening.
    Connecting,
    /// Frames arrive.
    Up,
    /// Closed; retrying.
    Lost,
}

/// What the server has told this page.
pub struct Cell {
    /// The signed-in session.
    pub session: Option<SessionInfo>,
    /// The cell is simulated (the virtual hand exists).
    pub simulated: bool,
    /// The robot model, to draw the arm.
    pub robot: Option<RobotModel>,
    /// The force-following settings.
    pub settings: Option<Settings>,
    /// The loads library and what is mounted.
    pub loads: Option<LoadList>,
    /// The newest telemetry frame.
    pub frame: Option<TelemetryFrame>,
    /// The telemetry link.
    pub link: Link,
    /// The telemetry socket.
    pub socket: Option<web_sys::WebSocket>,
    /// This page holds the control lease.
    pub holds_lease: bool,
    /// A telemetry frame has shown this page's user as the holder since the lease was taken
    /// (frames built before the grant still show the old holder and must not end it).
    pub lease_seen: bool,
    /// A heartbeat request is on its way.
    pub heartbeat_in_flight: bool,
    /// When the last heartbeat was sent, ms.
    pub heartbeat_last_ms: Option<f64>,
    /// Longest time between two heartbeats sent, ms.
    pub heartbeat_max_gap_ms: f64,
    /// Longest heartbeat round trip, ms.
    pub heartbeat_max_rtt_ms: f64,
    /// Recent events, newest first.
    pub events: VecDeque<String>,
    /// Status line per card (refusals shown in place).
    pub status: Vec<(&'static str, String)>,
    /// The pending calibration's full result (residuals per pose).
    pub cal_result: Option<CalibrationResult>,
    /// Set when a pending fit appeared and its result must be fetched.
    pub need_result: bool,
    /// Live residual |F| during verification, N.
    pub residual: Envelope<1>,
    /// Support force: target and measured, N.
    pub support: Envelope<2>,
    /// Where the satellite structure is drawn: the simulated cell's (`GET /api/sim/structure`), else
    /// a stand-in fixed once the first pose with a part arrives.
    pub structure: Option<(Isometry3<f64>, Vector3<f64>)>,
    /// The simulated structure as served (its pins and the part's seated pose, for the seating
    /// readout).
    pub sim_structure: Option<featherlift_protocol::telemetry::SimStructure>,
    /// Lapses of a held enabling the server reported (each needs a release and a new press).
    pub enabling_lapses: u32,
    /// Holds the page let go by itself while held (link or lease lost, STOP, the window lost
    /// focus or was hidden): each needs a release and a new press.
    pub holds_cancelled: u32,
    /// The settings change waiting for confirmation, as last read.
    pub settings_proposal: Option<featherlift_protocol::settings::SettingsProposal>,
    /// performance.now() of the last read of the simulated structure.
    pub structure_fetched_ms: Option<f64>,
    /// A read of the simulated structure is under way.
    pub structure_fetch_in_flight: bool,
    /// The virtual hand's push now, base frame, N.
    pub hand_force_in_base: Option<Vector3<f64>>,
    /// The virtual hand's push being sent.
    pub hand: Option<super::hand::Push>,
    /// When the last push was sent, ms.
    pub hand_sent_ms: f64,
    /// Guiding sub-mode chosen: free, translation, rotation, axis_locks, insertion.
    pub guide_mode: String,
    /// Axis locks chosen (x, y, z, rx, ry, rz).
    pub guide_locks: [bool; 6],
    /// Insertion axis chosen (0, 1, 2 = tool X, Y, Z).
    pub guide_axis: usize,
    /// Speed scale chosen, 0.1..=1.
    pub guide_speed: f64,
}

/// Everything the page shows.
pub struct App {
    /// Display language.
    pub lang: Lang,
    /// The 3D renderer (None if WebGL2 failed; the rest of the HMI still works).
    pub renderer: Option<Renderer>,
    /// The orbit camera.
    pub camera: OrbitCamera,
    /// What the 3D view shows.
    pub scene: SceneInput,
    /// The six wrench channels over the sliding window.
    pub wrench: Envelope<6>,
    /// The server's side of things.
    pub cell: Cell,
    /// The card on screen.
    pub card: &'static str,
    /// Hold-to-run of the calibration poses.
    pub cal_hold: HoldToRun,
    /// Hold-to-run of hand guiding.
    pub guide_hold: HoldToRun,
    /// Hold-to-run of the gravity unload ramp.
    pub unload_hold: HoldToRun,
    /// Frames drawn so far.
    pub frames: u64,
    /// performance.now() at the end of the first drawn 3D frame.
    pub first_frame_ms: Option<f64>,
    /// The 3D frame budget.
    pub pacer: FramePacer,
    /// What the last 3D frame showed: shapes, camera, canvas size (an unchanged view is not
    /// drawn again).
    last_view: (Vec<Shape>, OrbitCamera, (i32, i32)),
    last_panel_ms: f64,
    fps_window: (f64, u64),
}

impl App {
    /// Builds the app on the page: language from the browser's storage, renderer on `#scene`.
    pub fn new() -> Result<App, JsValue> {
        let lang = stored_lang().unwrap_or(Lang::En);
        let renderer = match dom::by_id("scene").and_then(|e| e.dyn_into().ok()) {
            Some(canvas) => match Renderer::new(canvas) {
                Ok(r) => Some(r),
                Err(e) => {
                    notice(&format!(
                        "3D view unavailable: {}",
                        e.as_string().unwrap_or_default()
                    ));
                    None
                }
            },
            None => None,
        };
        // The WebGL2 context and the renderer's meshes and materials exist (start-up's second
        // milestone; the shaders compile at the first draw).
        dom::set_body_data("rendererReadyMs", &format!("{:.0}", dom::now_ms()));
        let app = App {
            lang,
            renderer,
            camera: OrbitCamera::default(),
            scene: SceneInput::default(),
            wrench: Envelope::new(WRENCH_WINDOW_S, 600),
            cell: Cell {
                session: None,
                simulated: false,
                robot: None,
                settings: None,
                loads: None,
                frame: None,
                link: Link::Connecting,
                socket: None,
                holds_lease: false,
                lease_seen: false,
                heartbeat_in_flight: false,
                heartbeat_last_ms: None,
                heartbeat_max_gap_ms: 0.0,
                heartbeat_max_rtt_ms: 0.0,
                events: VecDeque::new(),
                status: Vec::new(),
                cal_result: None,
                need_result: false,
                residual: Envelope::new(20.0, 200),
                support: Envelope::new(60.0, 300),
                structure: None,
                sim_structure: None,
                enabling_lapses: 0,
                holds_cancelled: 0,
                settings_proposal: None,
                structure_fetched_ms: None,
                structure_fetch_in_flight: false,
                hand_force_in_base: None,
                hand: None,
                hand_sent_ms: f64::NEG_INFINITY,
                guide_mode: "free".into(),
                guide_locks: [false; 6],
                guide_axis: 2,
                guide_speed: 0.5,
            },
            card: "cal",
            cal_hold: HoldToRun::new(100.0),
            guide_hold: HoldToRun::new(100.0),
            unload_hold: HoldToRun::new(100.0),
            frames: 0,
            first_frame_ms: None,
            pacer: FramePacer::hmi(),
            last_view: (Vec::new(), OrbitCamera::default(), (0, 0)),
            last_panel_ms: f64::NEG_INFINITY,
            fps_window: (0.0, 0),
        };
        app.relabel();
        app.show_card(app.card);
        Ok(app)
    }

    /// Writes every `data-t` label in the current language.
    pub fn relabel(&self) {
        for el in dom::all("[data-t]") {
            if let Some(key) = el.dataset().get("t").and_then(|n| T::from_name(&n)) {
                dom::set_el_text(&el, tr(self.lang, key));
            }
        }
        if let Some(root) = dom::document().document_element() {
            let _ = root.set_attribute("lang", self.lang.tag());
        }
        dom::set_text(
            "wrench-title",
            &tr_args(
                self.lang,
                T::WrenchTitle,
                &[&format!("{WRENCH_WINDOW_S:.0}")],
            ),
        );
    }

    /// Switches the language now (every label, then the next frame's values).
    pub fn set_lang(&mut self, lang: Lang) {
        self.lang = lang;
        if let Some(storage) = web_sys::window().and_then(|w| w.local_storage().ok().flatten()) {
            let _ = storage.set_item("featherlift.lang", lang.tag());
        }
        self.relabel();
        super::settings::render(self);
        self.last_panel_ms = f64::NEG_INFINITY;
    }

    /// Shows the card `name` (cal, guide, unload, settings, events).
    pub fn show_card(&self, name: &str) {
        for tab in dom::all(".tab") {
            dom::set_class(
                &tab,
                "active",
                tab.dataset().get("card").as_deref() == Some(name),
            );
        }
        for card in dom::all(".card") {
            dom::set_class(&card, "active", card.id() == format!("card-{name}"));
        }
    }

    /// New settings from the server: thresholds for the scene, bands for the charts.
    pub fn set_settings(&mut self, s: Settings) {
        self.scene.thresholds = Thresholds {
            fmin_n: s.force_min_n,
            fmax_n: s.force_max_n,
            mmin_nm: s.torque_min_nm,
            mmax_nm: s.torque_max_nm,
        };
        self.cell.settings = Some(s);
        super::settings::render(self);
        super::hand::show_pad_force(self);
    }

    /// Adds a line to the events card.
    pub fn log_event(&mut self, text: &str) {
        let stamp = js_sys::Date::new_0()
            .to_locale_time_string("en-GB")
            .as_string()
            .unwrap_or_default();
        self.cell
            .events
            .push_front(format!("{stamp}\u{2002}{text}"));
        self.cell.events.truncate(EVENTS_KEPT);
    }

    /// Shows a refusal on `card`'s status line and in the events.
    pub fn refused(&mut self, card: &'static str, e: &super::api::ApiError) {
        let text = tr_args(self.lang, T::Refused, &[&e.text(self.lang)]);
        self.log_event(&text);
        self.card_status(card, &text);
    }

    /// Sets `card`'s status line.
    pub fn card_status(&mut self, card: &'static str, text: &str) {
        self.cell.status.retain(|(c, _)| *c != card);
        if !text.is_empty() {
            self.cell.status.push((card, text.to_string()));
        }
    }

    /// The status line of `card`.
    pub fn status_of(&self, card: &str) -> &str {
        self.cell
            .status
            .iter()
            .find(|(c, _)| *c == card)
            .map(|(_, t)| t.as_str())
            .unwrap_or("")
    }

    /// True while a hold-to-run control is held.
    pub fn enabling(&self) -> bool {
        self.cal_hold.is_held() || self.guide_hold.is_held() || self.unload_hold.is_held()
    }

    /// Counts a hold the page let go by itself (`data-holds-cancelled`): tests and tooling see
    /// each one; the technician releases and presses again.
    pub fn count_hold_let_go(&mut self) {
        self.cell.holds_cancelled += 1;
        dom::set_body_data("holdsCancelled", &self.cell.holds_cancelled.to_string());
    }

    /// Releases every hold (link lost, focus lost, stop).
    pub fn cancel_holds(&mut self) {
        let cancelled = [
            self.cal_hold.cancel(),
            self.guide_hold.cancel(),
            self.unload_hold.cancel(),
        ];
        if cancelled.iter().any(Option::is_some) {
            self.count_hold_let_go();
        }
        for id in ["cal-hold", "guide-hold", "unload-hold"] {
            if let Some(b) = dom::by_id(id) {
                dom::set_class(&b, "held", false);
            }
        }
    }

    /// Folds one telemetry frame into the charts, the events and the scene.
    pub fn apply_frame(&mut self, frame: TelemetryFrame) {
        self.cell.link = Link::Up;
        let t_s = frame.server_time_unix_ms as f64 / 1e3;
        if let Some(w) = &frame.external_wrench_in_tool {
            let [fx, fy, fz] = w.force_n;
            let [mx, my, mz] = w.torque_nm;
            self.wrench.push(t_s, [fx, fy, fz, mx, my, mz]);
        }
        if matches!(frame.mode, Mode::Verifying | Mode::HandGuiding { .. })
            && let Some(r) = crate::view::force_magnitude(frame.external_wrench_in_tool.as_ref())
        {
            self.cell.residual.push(t_s, [r]);
        }
        if let Some(u) = &frame.unload {
            // A missing measurement is a gap in the chart, never a made-up value.
            if let Some(measured) = u.measured_support_n {
                self.cell.support.push(t_s, [u.target_support_n, measured]);
            }
        }
        self.note_changes(&frame);
        if frame.pending_calibration.is_some()
            && self
                .cell
                .cal_result
                .as_ref()
                .is_none_or(|r| r.decision != featherlift_protocol::calibration::Decision::Pending)
        {
            self.cell.need_result = true;
        }
        if frame.pending_calibration.is_none() {
            self.cell.cal_result = None;
        }
        let me = self.cell.session.as_ref().map(|s| s.username.as_str());
        if self.cell.holds_lease {
            if frame.lease_holder.as_deref() == me {
                self.cell.lease_seen = true;
            } else if self.cell.lease_seen {
                // Lost (taken over, expired, revoked). Until a frame has shown the grant, an older
                // frame says nothing: a refused heartbeat ends a lease that never took.
                self.cell.holds_lease = false;
                super::api::set_lease_id(None);
                self.cancel_holds();
            }
        }
        let spec = |id: Option<u32>| {
            let id = id?;
            self.cell
                .loads
                .as_ref()?
                .loads
                .iter()
                .find(|l| l.id == id)
                .map(|l| &l.spec)
        };
        let (fixture, payload) = (spec(frame.mounted.fixture), spec(frame.mounted.payload));
        let shapes = MountedShapes {
            fixture_envelope_m: MountedShapes::envelope_m(fixture.and_then(|s| s.envelope_mm)),
            payload_envelope_m: MountedShapes::envelope_m(payload.and_then(|s| s.envelope_mm)),
            payload_mass_kg: payload.map(|s| s.mass_kg),
        };
        crate::telemetry_scene::update(
            &mut self.scene,
            &frame,
            self.cell.robot.as_ref(),
            &shapes,
            &mut self.cell.structure,
        );
        self.cell.frame = Some(frame);
    }

    fn note_changes(&mut self, frame: &TelemetryFrame) {
        let (old_mode, old_holder) = match &self.cell.frame {
            Some(f) => (Some(crate::view::mode_key(&f.mode)), f.lease_holder.clone()),
            None => (None, None),
        };
        let mode = crate::view::mode_key(&frame.mode);
        if old_mode != Some(mode) {
            let mut text = tr(self.lang, mode).to_string();
            if let Some(cause) = crate::view::latched_cause(frame) {
                text = format!("{text}: {}", crate::causes::text(self.lang, cause));
            }
            self.log_event(&text);
        }
        if old_holder != frame.lease_holder {
            let who = frame
                .lease_holder
                .clone()
                .unwrap_or_else(|| tr(self.lang, T::LeaseFree).to_string());
            self.log_event(&format!("{}: {who}", tr(self.lang, T::Lease)));
        }
    }

    /// One animation frame: the 3D view when the frame budget allows, the charts and panels
    /// ten times a second.
    pub fn frame(&mut self, now_ms: f64) {
        self.draw_scene(now_ms);
        if now_ms - self.last_panel_ms >= PANEL_PERIOD_MS {
            self.last_panel_ms = now_ms;
            let th = self.scene.thresholds;
            charts::wrench(
                &self.wrench,
                (th.fmin_n, th.fmax_n),
                (th.mmin_nm, th.mmax_nm),
            );
            panels::update(self);
        }
    }

    fn draw_scene(&mut self, now_ms: f64) {
        if self.renderer.is_none() {
            return;
        }
        self.pacer.settled(now_ms);
        self.scene.hand_force_in_base = self.cell.hand_force_in_base;
        let shapes = scene::build(&self.scene);
        let size = dom::by_id("scene")
            .map(|c| (c.client_width(), c.client_height()))
            .unwrap_or((0, 0));
        let changed = self.last_view.0 != shapes
            || self.last_view.1 != self.camera
            || self.last_view.2 != size;
        if !self.pacer.due(now_ms, changed) {
            return;
        }
        let Some(renderer) = self.renderer.as_mut() else {
            return;
        };
        // The wall time the main thread spends here, GPU back-pressure included.
        renderer.adapt(self.pacer.cost_ms());
        // A held hold-to-run is confirmed to the lease worker just before a frame that may block
        // this thread (a software rasteriser on a loaded machine: 100-300 ms), so the enabling's
        // validity (ENABLING_VALID_MS) starts now rather than at the last 100 ms timer tick. A
        // page frozen inside the frame still lets the enabling lapse within that validity.
        if self.cell.holds_lease
            && (self.cal_hold.is_held() || self.guide_hold.is_held() || self.unload_hold.is_held())
            && super::lease_worker::running()
        {
            super::lease_worker::confirm_enabling(true);
        }
        let start = dom::now_ms();
        renderer.draw(&shapes, &self.camera);
        self.pacer.drawn(start, dom::now_ms());
        self.frames += 1;
        if self.first_frame_ms.is_none() {
            // Reading the frame back waits for the GPU: the frame is really on screen now.
            let drawn = renderer.drawn_pixels();
            let t = dom::now_ms();
            self.first_frame_ms = Some(t);
            dom::set_body_data("firstFrameMs", &format!("{t:.0}"));
            dom::set_body_data("drawnPixels", &drawn.to_string());
            web_sys::console::log_1(
                &format!("featherlift: first 3D frame at {t:.0} ms, {drawn} pixels drawn").into(),
            );
        }
        if self.frames == 2 {
            let start = dom::now_ms();
            renderer.warm_up();
            let took = dom::now_ms() - start;
            dom::set_body_data("warmUpMs", &format!("{took:.0}"));
            // Draw the real scene again next time.
            self.last_view.0.clear();
        }
        let count = shapes.len();
        let how = renderer.describe();
        self.last_view = (shapes, self.camera, size);
        self.publish_part_position();
        let (t0, n0) = self.fps_window;
        if now_ms - t0 >= 1000.0 {
            let fps = (self.frames - n0) as f64 * 1000.0 / (now_ms - t0);
            dom::set_text(
                "frame-info",
                &format!(
                    "{fps:.0} fps · {:.0} ms/frame · {count} shapes · {}",
                    self.pacer.cost_ms(),
                    how
                ),
            );
            dom::set_body_data("frameCostMs", &format!("{:.0}", self.pacer.cost_ms()));
            dom::set_body_data("shapes", &count.to_string());
            self.fps_window = (now_ms, self.frames);
        }
    }
}

impl App {
    /// Writes where the part's centre is on the canvas (CSS px from its centre) into the
    /// canvas's `data-part-x/y`, for tests and tooling that must point at the part.
    fn publish_part_position(&self) {
        let Some(canvas) = dom::by_id("scene") else {
            return;
        };
        let (w, h) = (
            f64::from(canvas.client_width()),
            f64::from(canvas.client_height()),
        );
        let centre = match (self.scene.base_from_tool, self.scene.part) {
            (Some(tool), Some(part)) => {
                Some(tool * nalgebra::Point3::from(part.tool_from_box.translation.vector))
            }
            _ => None,
        };
        let Some((x, y)) = centre.and_then(|c| self.camera.project(&c, w / h.max(1.0))) else {
            return;
        };
        let ds = canvas.dataset();
        let _ = ds.set("partX", &format!("{:.0}", x * w / 2.0));
        let _ = ds.set("partY", &format!("{:.0}", -y * h / 2.0));
    }
}

fn stored_lang() -> Option<Lang> {
    let storage = web_sys::window()?.local_storage().ok()??;
    Lang::from_tag(&storage.get_item("featherlift.lang").ok()??)
}

/// Shows `text` across the top while `on`, hides it (only if it shows `text`) otherwise.
pub fn notice_if(on: bool, text: &str) {
    let shown = dom::by_id("notice")
        .and_then(|n| n.text_content())
        .unwrap_or_default();
    if on {
        notice(text);
    } else if shown == text {
        notice("");
    }
}

/// Shows a message across the top of the page (errors in red).
pub fn notice(text: &str) {
    dom::set_text("notice", text);
    dom::show("notice", !text.is_empty());
}

/// Runs [`App::frame`] on every animation frame, for the life of the page, and every 100 ms
/// the hold-to-run confirmation (or heartbeat) and the virtual hand's push.
pub fn run_frames(app: super::session::AppRc) {
    type FrameFn = Closure<dyn FnMut(f64)>;
    let slot: std::rc::Rc<std::cell::RefCell<Option<FrameFn>>> =
        std::rc::Rc::new(std::cell::RefCell::new(None));
    let next = slot.clone();
    let a = app.clone();
    *slot.borrow_mut() = Some(Closure::new(move |now_ms: f64| {
        a.borrow_mut().frame(now_ms);
        super::commands::after_frame(&a, now_ms);
        if let (Some(window), Some(cb)) = (web_sys::window(), next.borrow().as_ref()) {
            let _ = window.request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let (Some(window), Some(cb)) = (web_sys::window(), slot.borrow().as_ref()) {
        let _ = window.request_animation_frame(cb.as_ref().unchecked_ref());
    }
    let beat = Closure::<dyn FnMut()>::new(move || {
        super::session::heartbeat(&app);
        super::commands::send_hand_push(&app);
    });
    if let Some(window) = web_sys::window() {
        let _ = window.set_interval_with_callback_and_timeout_and_arguments_0(
            beat.as_ref().unchecked_ref(),
            100,
        );
    }
    beat.forget();
}
