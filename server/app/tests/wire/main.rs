//! The server's tests that keep the robot's cycle on the wall clock, in one binary: the fault
//! tests (a killed or stalled server, a lapsed heartbeat) and the server over the wire to the
//! emulated devices. The test runner schedules them apart from the CPU-bound tests
//! (.config/nextest.toml).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../common/mod.rs"]
mod common;

mod faults;
mod over_the_wire;
