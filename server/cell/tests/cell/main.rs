//! The cell's integration tests in one binary (one build and one link, not one per file): the
//! control loop on scripted and simulated links, the simulated cell, and the RSI and Net F/T
//! codecs. The allocation-counting tests are binaries of their own, since the counting allocator
//! is global to its process.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../control_support/mod.rs"]
mod control_support;

mod control_collision;
mod control_cross_check;
mod control_late_replies;
mod control_overrun;
mod control_replay;
mod control_sensor_stream;
mod control_sim_approach;
mod control_sim_calibration;
mod control_sim_enabling_stop;
mod control_sim_guiding;
mod control_sim_limits;
mod control_sim_load_plausibility;
mod control_sim_transient_push;
mod control_sim_unload;
mod control_sim_unload_collision;
mod control_space_limits;
mod control_supervisor_model;
mod control_thread;
mod netft_codec;
mod robustness_sweep;
mod rsi_cartesian;
mod rsi_codec;
mod rsi_config;
mod rsi_kuka_frames;
mod sim_cell;
mod sim_contact;
mod sim_gap_hold;
mod sim_stall;
