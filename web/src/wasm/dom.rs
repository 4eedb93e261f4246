//! Small DOM helpers: find elements by id, set text and classes, attach long-lived listeners.
//!
//! The page layout is static (`static/index.html`); the HMI only changes text, classes, `hidden`
//! and a few generated lists. Listeners are attached once at start and live as long as the page,
//! so their closures are handed to the browser with `forget()`.

use wasm_bindgen::JsCast;
use wasm_bindgen::closure::Closure;
use web_sys::{Document, Element, HtmlElement};

/// The document (the HMI only runs in a page).
pub fn document() -> Document {
    web_sys::window()
        .and_then(|w| w.document())
        .unwrap_or_else(|| {
            // Without a document nothing can be shown; a panic here reaches the console hook.
            panic!("featherlift-web must run in a browser page")
        })
}

/// The element with `id`; a missing element is a bug in index.html, reported once on the console.
pub fn by_id(id: &str) -> Option<HtmlElement> {
    let el = document()
        .get_element_by_id(id)
        .and_then(|e| e.dyn_into::<HtmlElement>().ok());
    if el.is_none() {
        web_sys::console::error_1(&format!("index.html has no element #{id}").into());
    }
    el
}

/// Sets the text of `#id` if it changed (avoids needless layout).
pub fn set_text(id: &str, text: &str) {
    if let Some(el) = by_id(id) {
        set_el_text(&el, text);
    }
}

/// Sets an element's text if it changed.
pub fn set_el_text(el: &Element, text: &str) {
    if el.text_content().as_deref() != Some(text) {
        el.set_text_content(Some(text));
    }
}

/// Replaces the inner HTML of `#id` if it differs from what was written last. (Not compared
/// with `inner_html()`: the browser serialises entities its own way, so that comparison fails
/// for ever and the element would be rebuilt on every refresh, losing clicks and selections.)
pub fn set_html(id: &str, html: &str) {
    if let Some(el) = by_id(id)
        && let Ok(el) = el.dyn_into::<HtmlElement>()
    {
        let ds = el.dataset();
        if ds.get("built").as_deref() != Some(html) {
            el.set_inner_html(html);
            let _ = ds.set("built", html);
        }
    }
}

/// Shows or hides `#id`.
pub fn show(id: &str, visible: bool) {
    if let Some(el) = by_id(id)
        && el.hidden() == visible
    {
        el.set_hidden(!visible);
    }
}

/// Adds or removes a class.
pub fn set_class(el: &Element, class: &str, on: bool) {
    let list = el.class_list();
    if list.contains(class) != on {
        let _ = if on {
            list.add_1(class)
        } else {
            list.remove_1(class)
        };
    }
}

/// Sets `data-<key>` on `<body>` (the CSS switches whole groups of controls on it).
pub fn set_body_data(key: &str, value: &str) {
    if let Some(body) = document().body()
        && body.dataset().get(key).as_deref() != Some(value)
    {
        let _ = body.dataset().set(key, value);
    }
}

/// Enables or disables the button `#id`.
pub fn set_enabled(id: &str, enabled: bool) {
    if let Some(el) = by_id(id)
        && el.has_attribute("disabled") == enabled
    {
        let _ = if enabled {
            el.remove_attribute("disabled")
        } else {
            el.set_attribute("disabled", "")
        };
    }
}

/// Attaches `handler` to `event` on `target` for the life of the page.
pub fn listen<E: wasm_bindgen::convert::FromWasmAbi + 'static>(
    target: &web_sys::EventTarget,
    event: &str,
    handler: impl FnMut(E) + 'static,
) {
    let closure = Closure::<dyn FnMut(E)>::new(handler);
    let _ = target.add_event_listener_with_callback(event, closure.as_ref().unchecked_ref());
    closure.forget();
}

/// Attaches `handler` to `event` on `#id`.
pub fn on<E: wasm_bindgen::convert::FromWasmAbi + 'static>(
    id: &str,
    event: &str,
    handler: impl FnMut(E) + 'static,
) {
    if let Some(el) = by_id(id) {
        listen(&el, event, handler);
    }
}

/// Sets or clears `class` on `#id`.
pub fn set_class_id(id: &str, class: &str, on: bool) {
    if let Some(el) = by_id(id) {
        set_class(&el, class, on);
    }
}

/// Every element matching `selector`.
pub fn all(selector: &str) -> Vec<HtmlElement> {
    let Ok(list) = document().query_selector_all(selector) else {
        return Vec::new();
    };
    (0..list.length())
        .filter_map(|i| list.item(i))
        .filter_map(|n| n.dyn_into::<HtmlElement>().ok())
        .collect()
}

/// Escapes text for inclusion in generated HTML.
pub fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// Milliseconds since the page started loading (performance.now()).
pub fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map(|p| p.now())
        .unwrap_or(0.0)
}
