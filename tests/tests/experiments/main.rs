//! The paper's two experiments end to end, in one binary: on the simulated cell in process
//! (`acceptance`) and over the wire through the emulated devices (`acceptance_wire`). The test
//! runner starts all four together, first (.config/nextest.toml).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../support/experiment.rs"]
mod support;

mod acceptance;
mod acceptance_wire;
