//! # featherlift-tests
//!
//! System tests of the whole product; see `tests/tests/`. The library holds the harness:
//! [`sim_server`] starts the real server on the simulated cell on loopback, [`browser`] drives
//! headless Chromium through chromedriver.

// Test support only: a harness that cannot set up the world must stop the test with a message,
// so panicking (`expect`) is its way of reporting.
#![allow(clippy::expect_used, clippy::unwrap_used)]

pub mod browser;
pub mod sim_server;
