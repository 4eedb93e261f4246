//! The server's API tests in one binary (one build and one link, not one per file), each against a
//! server on the simulated cell. The fault tests and the over-the-wire test, which keep the
//! robot's cycle on the wall clock, are binaries of their own so the test runner can schedule
//! them apart (.config/nextest.toml).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../common/mod.rs"]
mod common;

mod api_roles;
mod audit_chain;
mod binary;
mod calibration_decision;
mod collision_wizard;
mod crash;
mod flow;
mod headers;
mod loads_inertia;
mod metrics;
mod openapi;
mod passwords;
mod recording;
mod records;
mod refusal_data;
mod safety_bounds;
mod settings_confirm;
mod signin;
mod stations;
mod tls;
