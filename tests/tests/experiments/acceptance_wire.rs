//! Acceptance over the wire: the paper's two experiments end to end through the headless API
//! with the server's simulated cell behind the KUKA RSI and ATI Net F/T emulators on loopback,
//! driven by the real `kuka-rsi` and `netft` drivers: the same bytes the real devices exchange
//! (`featherlift scenario <name> --over-the-wire`). The devices step in lockstep with the cell
//! on one virtual clock paced in real time (`[sim] lockstep`), so the host's scheduling cannot
//! make a reply late or a sample stale: judged as in process (`acceptance.rs`), on the
//! product's thresholds, with lapses, resends and late holds bounded alike, on normal
//! scheduling, both experiments at once. Each prints the cell time it simulated and the wall
//! time it took. With `FEATHERLIFT_ACCEPTANCE_RESULTS=<dir>` the results folders are kept.

use crate::support::experiment;
use featherlift::scenario::over_the_wire_overrides;
use featherlift_scenario::ScenarioName;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_1_cabin_panel_100_kg_over_the_wire() {
    let cell = experiment(ScenarioName::CabinPanel, false, &over_the_wire_overrides()).await;
    assert_eq!(cell, None, "the cell thread on normal scheduling");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_2_onboard_unit_46_kg_over_the_wire_over_http_only() {
    let cell = experiment(ScenarioName::OnboardUnit, true, &over_the_wire_overrides()).await;
    assert_eq!(cell, None, "the cell thread on normal scheduling");
}
