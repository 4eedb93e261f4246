//! Wiring of the page's controls that need no server: language and card tabs.

use super::app::App;
use super::dom;
use std::cell::RefCell;
use std::rc::Rc;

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
            drop(app);
            if name == "settings" {
                super::settings::refresh_proposal(&a);
            }
        });
    }
}
