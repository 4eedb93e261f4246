//! The maths crate's integration tests in one binary (one build and one link, not one per file):
//! kinematics of the KR 300, calibration and inertial fits against known truth, planning,
//! refusals and properties. The allocation-counting test is a binary of its own, since the
//! counting allocator is global to its process.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failure fails the test"
)]

#[path = "../common/mod.rs"]
mod common;

mod calibration_truth;
mod chain;
mod inertial_truth;
mod kinematics_kr300;
mod planning;
mod planning_kr300;
mod properties;
mod refusals;
mod serde_round_trip;
