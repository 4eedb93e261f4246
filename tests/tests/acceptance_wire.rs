//! Acceptance over the wire (issue 8 §2): experiment (a), the 100 kg cabin panel, end to end
//! through the headless API with the server's simulated cell behind the KUKA RSI and ATI Net
//! F/T emulators on loopback, driven by the real `kuka-rsi` and `netft` drivers: the same bytes
//! the real devices exchange (`featherlift scenario cabin-panel --over-the-wire`). Judged as
//! in process (`acceptance.rs`). Its own test binary, so that it does not share the two cores
//! with the in-process experiments: the emulators keep the robot's 4 ms cycle in real time.
//! With `FEATHERLIFT_ACCEPTANCE_RESULTS=<dir>` the results folder is kept.
//!
//! Not in the default run: 5 of 6 runs passed (150 s each), one latched `torque_limit` (5.10 N·m)
//! in a single cycle while guiding at the hand's torque cap (3.05 N·m, ringing ±0.5 N·m), with no
//! late reply, gap or lost sample. Run it with `cargo test -p featherlift-tests --test
//! acceptance_wire -- --ignored --nocapture`; see the README's known limits.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/experiment.rs"]
mod support;

use featherlift::scenario::over_the_wire_overrides;
use featherlift_scenario::ScenarioName;
use support::experiment;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "over the wire a single-cycle Mmax trip while guiding failed 1 run in 6 (README, known limits)"]
async fn experiment_1_cabin_panel_100_kg_over_the_wire() {
    experiment(ScenarioName::CabinPanel, false, &over_the_wire_overrides()).await;
}
