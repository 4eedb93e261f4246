//! The HMI's state and its per-frame update.
//!
//! Data flow: the session (telemetry socket, REST answers) writes into [`App`]; once per
//! animation frame [`App::frame`] reads it, updates the DOM text, rebuilds the scene model,
//! draws the 3D view and (at most 30 times a second) the charts, and lets the hold-to-run
//! controls send their heartbeats.

use super::{charts, dom, render::Renderer};
use crate::camera::OrbitCamera;
use crate::hold::HoldToRun;
use crate::i18n::{Lang, T, tr, tr_args};
use crate::plot::Envelope;
use crate::scene::{self, SceneInput};
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

/// Seconds of wrench history on the chart.
pub const WRENCH_WINDOW_S: f64 = 10.0;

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
    /// The card on screen.
    pub card: &'static str,
    /// Hold-to-run of the calibration poses.
    pub cal_hold: HoldToRun,
    /// Hold-to-run of hand guiding.
    pub guide_hold: HoldToRun,
    /// Frames drawn so far.
    pub frames: u64,
    /// performance.now() at the end of the first drawn 3D frame.
    pub first_frame_ms: Option<f64>,
    last_chart_ms: f64,
    fps_window: (f64, u64),
}

impl std::fmt::Debug for App {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("App")
            .field("lang", &self.lang)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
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
        let app = App {
            lang,
            renderer,
            camera: OrbitCamera::default(),
            scene: SceneInput::default(),
            wrench: Envelope::new(WRENCH_WINDOW_S, 600),
            card: "cal",
            cal_hold: HoldToRun::new(100.0),
            guide_hold: HoldToRun::new(100.0),
            frames: 0,
            first_frame_ms: None,
            last_chart_ms: f64::NEG_INFINITY,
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

    /// One animation frame.
    pub fn frame(&mut self, now_ms: f64) {
        self.draw_scene(now_ms);
        if now_ms - self.last_chart_ms >= 33.0 {
            self.last_chart_ms = now_ms;
            let th = self.scene.thresholds;
            charts::wrench(
                &self.wrench,
                (th.fmin_n, th.fmax_n),
                (th.mmin_nm, th.mmax_nm),
            );
        }
    }

    fn draw_scene(&mut self, now_ms: f64) {
        let Some(renderer) = self.renderer.as_mut() else {
            return;
        };
        let shapes = scene::build(&self.scene);
        renderer.draw(&shapes, &self.camera);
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
        let (t0, n0) = self.fps_window;
        if now_ms - t0 >= 1000.0 {
            let fps = (self.frames - n0) as f64 * 1000.0 / (now_ms - t0);
            dom::set_text(
                "frame-info",
                &format!("{fps:.0} fps · {} shapes", shapes.len()),
            );
            self.fps_window = (now_ms, self.frames);
        }
    }
}

fn stored_lang() -> Option<Lang> {
    let storage = web_sys::window()?.local_storage().ok()??;
    Lang::from_tag(&storage.get_item("featherlift.lang").ok()??)
}

/// Shows a message across the top of the page (errors in red).
pub fn notice(text: &str) {
    dom::set_text("notice", text);
    dom::show("notice", !text.is_empty());
}

/// Runs [`App::frame`] on every animation frame, for the life of the page.
pub fn run_frames(app: Rc<RefCell<App>>) {
    type FrameFn = Closure<dyn FnMut(f64)>;
    let slot: Rc<RefCell<Option<FrameFn>>> = Rc::new(RefCell::new(None));
    let next = slot.clone();
    *slot.borrow_mut() = Some(Closure::new(move |now_ms: f64| {
        app.borrow_mut().frame(now_ms);
        if let (Some(window), Some(cb)) = (web_sys::window(), next.borrow().as_ref()) {
            let _ = window.request_animation_frame(cb.as_ref().unchecked_ref());
        }
    }));
    if let (Some(window), Some(cb)) = (web_sys::window(), slot.borrow().as_ref()) {
        let _ = window.request_animation_frame(cb.as_ref().unchecked_ref());
    }
}
