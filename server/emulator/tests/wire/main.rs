//! The emulated devices' tests in one binary (one build and one link, not one per file): the
//! KUKA RSI and ATI Net F/T emulators over real loopback sockets, the lockstep clock, the fault
//! matrix and the guided scenarios over the wire, and the emulator's command line.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../support/mod.rs"]
mod support;

mod cli;
mod fault_matrix;
mod lockstep_loopback;
mod netft_loopback;
mod rsi_loopback;
mod sim_loopback;
mod wire_scenarios;
