//! # featherlift (the server)
//!
//! The axum backend of the Featherlift cell: REST + WebSocket API, authentication, roles and
//! the control lease, the SQLite store, configuration, OpenAPI and `/metrics`, hosting the cell
//! thread (simulated or real drivers) and the HMI's static files.
//!
//! ```text
//!   main ─▶ config::Config::load ─▶ server::start ─▶ store, users, cellhost (cell thread),
//!           telemetry sampler, router (routes::table) on a TCP listener ─▶ Running
//! ```
//! Tests (and the browser tests in `tests/`) call [`server::start`] with `http.listen =
//! 127.0.0.1:0` and talk to [`server::Running::addr`], or drive [`server::router`] directly.

pub mod api;
pub mod auth;
pub mod cellhost;
pub mod config;
#[cfg(feature = "harness")]
pub mod emulated;
#[cfg(not(feature = "harness"))]
#[path = "emulated_off.rs"]
pub mod emulated;
pub mod lease;
pub mod metrics;
pub mod routes;
#[cfg(feature = "harness")]
pub mod scenario;
pub mod server;
pub mod state;
pub mod store;
pub mod telemetry;

pub use server::{Running, StartError, router, start};
