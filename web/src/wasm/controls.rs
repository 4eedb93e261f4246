//! Wiring of the page's controls that need no server: language, card tabs, the orbit camera.

use super::app::App;
use super::dom;
use std::cell::RefCell;
use std::rc::Rc;
use web_sys::{PointerEvent, WheelEvent};

/// Attaches every listener once at start.
pub fn wire(app: &Rc<RefCell<App>>) {
    let a = app.clone();
    dom::on("lang", "click", move |_: web_sys::Event| {
        let mut app = a.borrow_mut();
        let other = app.lang.other();
        app.set_lang(other);
    });
    for tab in dom::all(".tab") {
        let a = app.clone();
        let name = tab.dataset().get("card").unwrap_or_default();
        dom::listen(&tab, "click", move |_: web_sys::Event| {
            let mut app = a.borrow_mut();
            let name: &'static str = match name.as_str() {
                "guide" => "guide",
                "unload" => "unload",
                "settings" => "settings",
                "events" => "events",
                _ => "cal",
            };
            app.card = name;
            app.show_card(name);
        });
    }
    wire_camera(app);
}

fn wire_camera(app: &Rc<RefCell<App>>) {
    let Some(canvas) = dom::by_id("scene") else {
        return;
    };
    let drag: Rc<RefCell<Option<(f64, f64)>>> = Rc::new(RefCell::new(None));
    let d = drag.clone();
    let c = canvas.clone();
    dom::listen(&canvas, "pointerdown", move |e: PointerEvent| {
        let _ = c.set_pointer_capture(e.pointer_id());
        *d.borrow_mut() = Some((f64::from(e.client_x()), f64::from(e.client_y())));
    });
    let (d, a) = (drag.clone(), app.clone());
    dom::listen(&canvas, "pointermove", move |e: PointerEvent| {
        let mut last = d.borrow_mut();
        if let Some((x0, y0)) = *last {
            let (x, y) = (f64::from(e.client_x()), f64::from(e.client_y()));
            a.borrow_mut().camera.orbit(x - x0, y - y0);
            *last = Some((x, y));
        }
    });
    for ev in ["pointerup", "pointercancel"] {
        let d = drag.clone();
        dom::listen(&canvas, ev, move |_: PointerEvent| {
            *d.borrow_mut() = None;
        });
    }
    let a = app.clone();
    dom::listen(&canvas, "wheel", move |e: WheelEvent| {
        e.prevent_default();
        a.borrow_mut().camera.zoom(e.delta_y());
    });
}
