//! # featherlift-web
//!
//! The operator HMI, compiled to WebAssembly and served by the Featherlift server.
//!
//! Two layers:
//! - a **pure** layer, built and unit-tested natively (`cargo test -p featherlift-web`): the
//!   string table ([`i18n`]) and the causes in it ([`causes`]), number formatting ([`format`]), the settings form's rules ([`settings_form`]), the decimating chart buffers
//!   ([`plot`]), the 3D frame budget ([`pacing`]), the scene model ([`scene`], [`shapes`]), the seating readout ([`seating`]) and the orbit camera ([`camera`]);
//! - a **browser** layer (`wasm` module, only on `wasm32`): DOM panels, the three-d renderer,
//!   REST and WebSocket to the server. It turns telemetry into the pure layer's inputs and draws
//!   what comes out.

pub mod camera;
pub mod cause_texts;
pub mod causes;
pub mod format;
pub mod hold;
pub mod i18n;
pub mod pacing;
pub mod plot;
pub mod scene;
pub mod seating;
pub mod settings_form;
pub mod shapes;
pub mod telemetry_scene;
pub mod view;

#[cfg(target_arch = "wasm32")]
mod wasm;
