//! # featherlift (the server)
pub mod api;
pub mod auth;
pub mod cellhost;
pub mod config;
pub mod lease;
pub mod metrics;
pub mod state;
pub mod store;
pub mod telemetry;
