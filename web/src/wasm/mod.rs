//! The browser layer: DOM panels, the three-d renderer, REST and WebSocket to the server.
//!
//! Start-up ([`start`]): install the panic hook, label the page in the stored language, open the
//! WebGL2 renderer on `#scene`, wire the controls, then run one closure per animation frame
//! ([`app::App::frame`]) that updates the DOM from the latest telemetry, draws the scene and the
//! charts; the lease heartbeat runs on a worker ([`lease_worker`]). The session (sign-in, telemetry socket, commands)
//! lives in [`session`].

mod api;
mod app;
mod charts;
mod commands;
mod controls;
mod dom;
mod hand;
mod holds;
mod lease_worker;
mod panels;
mod render;
mod seat_panel;
mod session;
mod settings;
mod step_cards;

use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::prelude::*;

/// Entry point, run by `init()` in index.html.
#[wasm_bindgen(start)]
pub fn start() -> Result<(), JsValue> {
    console_error_panic_hook::set_once();
    // The wasm is fetched, compiled and instantiated: start-up's first milestone.
    dom::set_body_data("wasmStartMs", &format!("{:.0}", dom::now_ms()));
    let app = Rc::new(RefCell::new(app::App::new()?));
    controls::wire(&app);
    commands::wire(&app);
    session::start_lease_worker(&app);
    session::boot(&app);
    app::run_frames(app);
    Ok(())
}
