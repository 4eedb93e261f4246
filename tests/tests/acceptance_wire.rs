//! Acceptance over the wire: the paper's two experiments end to end through the headless API
//! with the server's simulated cell behind the KUKA RSI and ATI Net F/T emulators on loopback,
//! driven by the real `kuka-rsi` and `netft` drivers: the same bytes the real devices exchange
//! (`featherlift scenario <name> --over-the-wire`). Judged as in process (`acceptance.rs`),
//! lapses, resends and late holds bounded alike. Its own test binary, the two experiments one
//! after the other, so that the emulators keep the robot's 4 ms cycle in real time.
//!
//! The cell thread and the emulated devices' threads ask for SCHED_FIFO 20
//! (`over_the_wire_overrides`), as the real devices are real-time hardware and the product's
//! cell thread is real-time (`config/kuka-rsi.toml`). What each test requires of scheduling:
//! that the cell thread runs at what this system grants (SCHED_FIFO 20 where the process may,
//! none where it may not: then the run is on normal scheduling, says so, and is judged the
//! same). It does not require SCHED_FIFO.
//! With `FEATHERLIFT_ACCEPTANCE_RESULTS=<dir>` the results folders are kept.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/experiment.rs"]
mod support;

use featherlift::scenario::over_the_wire_overrides;
use featherlift_scenario::ScenarioName;
use support::experiment;

/// One experiment at a time: two sets of real-time emulators would share two cores.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// The SCHED_FIFO priority this system grants the scenarios' threads, tried on a thread of its
/// own (which then ends); says so, with a warning where it refuses.
fn fifo_granted(scenario: &str) -> Option<u8> {
    let setup = std::thread::spawn(|| {
        featherlift_cell::control::thread::configure_realtime(Some(20), false)
    })
    .join()
    .unwrap();
    match setup.fifo_priority {
        Some(p) => eprintln!("{scenario}: SCHED_FIFO {p} granted for the cell and the emulators"),
        None => eprintln!(
            "{scenario}: WARNING: no SCHED_FIFO here ({:?}); the cell and the emulators run on \
             normal scheduling and a late device thread can trip a limit",
            setup.warnings
        ),
    }
    setup.fifo_priority
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_1_cabin_panel_100_kg_over_the_wire() {
    let _alone = ONE_AT_A_TIME.lock().await;
    let granted = fifo_granted("cabin-panel");
    let cell = experiment(ScenarioName::CabinPanel, false, &over_the_wire_overrides()).await;
    assert_eq!(
        cell, granted,
        "the cell thread runs at the SCHED_FIFO priority this system grants (None: refused)"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_2_onboard_unit_46_kg_over_the_wire_over_http_only() {
    let _alone = ONE_AT_A_TIME.lock().await;
    let granted = fifo_granted("onboard-unit");
    let cell = experiment(ScenarioName::OnboardUnit, true, &over_the_wire_overrides()).await;
    assert_eq!(
        cell, granted,
        "the cell thread runs at the SCHED_FIFO priority this system grants (None: refused)"
    );
}
