//! The paper's two experiments end to end, in one binary: on the simulated cell in process
//! (`acceptance`) and over the wire through the emulated devices (`acceptance_wire`). The test
//! runner starts all four together, first (.config/nextest.toml).

#[path = "../support/experiment.rs"]
mod support;

mod acceptance;
mod acceptance_wire;
