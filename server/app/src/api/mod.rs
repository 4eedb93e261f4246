//! The REST API: extractors, refusals and the handlers, grouped by area; the OpenAPI document.

pub mod assembly;
pub mod calibration;
pub mod collision;
pub mod control;
pub mod enabling;
pub mod error;
pub mod extract;
pub mod library;
pub mod openapi;
pub mod password;
pub mod recording;
pub mod refusal_params;
pub mod session;
pub mod settings;
pub mod sim;
pub mod status;
