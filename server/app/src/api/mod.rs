//! The REST API: extractors, refusals and the handlers, grouped by area.

pub mod error;
pub mod extract;
