//! # featherlift (the server)
//!
//! The axum backend of the Featherlift cell: REST + WebSocket API, authentication, roles and
//! the control lease, the SQLite store, configuration, OpenAPI and `/metrics`, hosting the cell
//! thread (simulated or real drivers) and the HMI's static files.
//!
//! ```text
//!   main ─▶ config::Config::load ─▶ server::start ─▶ store, users, cellhost (cell thread),
//!           telemetry sampler, router (routes::table) on a TCP listener, the read-only OPC UA
//!           server when `[opcua] enabled` (opcua) ─▶ Running
//! ```
//! Tests (and the browser tests in `tests/`) call [`server::start`] with `http.listen =
//! 127.0.0.1:0` and talk to [`server::Running::addr`], or drive [`server::router`] directly.
//!
//! The cargo feature `harness` (on by default) adds the test harness: [`emulated`] (the simulated
//! cell behind the KUKA RSI and Net F/T protocol emulators, `[sim] over_the_wire`) and
//! [`scenario`] (the `featherlift scenario` subcommand). Without it (`--no-default-features`,
//! the release build for the real cell) the binary links neither `featherlift-emulator` nor
//! `featherlift-scenario`, and `over_the_wire = true` is refused at start.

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
pub mod opcua;
pub mod recording;
pub mod replay;
pub mod routes;
pub mod safety_bounds;
#[cfg(feature = "harness")]
pub mod scenario;
pub mod server;
pub mod state;
pub mod store;
pub mod telemetry;

pub use server::{Running, StartError, router, start};
