//! Acceptance on the simulated cell: the paper's two experiments (Liu et al. 2020) end to end
//! through the headless HTTP API of the real server (127.0.0.1, free port, fresh store), judged
//! against the simulation's ground truth: the calibrated masses and centres of mass and the
//! paper's validity rule (R >= 0.95, sigma <= k * Fmin), the part seated on its pins and
//! fastened, the structure carrying the part's weight after the unload without a stress jump,
//! the clamps open, and the results folder with the assembly record and the report's plots.
//!
//! (a) runs with the in-process technician (`SimTechnician`), (b) with the HTTP-only one
//! (`HttpTechnician`: the server's `/api/sim/...` acts), so both paths are proven. The
//! simulation is paced in real time (its enabling and lease watchdogs then mean what they mean
//! on the cell): each test takes a few minutes of wall time. With
//! `FEATHERLIFT_ACCEPTANCE_RESULTS=<dir>` each run's results folder (`report.html`,
//! `record.json`) is `<dir>/<scenario>` and is kept.

use crate::support::experiment;
use featherlift_scenario::ScenarioName;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_1_cabin_panel_100_kg() {
    let cell = experiment(ScenarioName::CabinPanel, false, &[]).await;
    assert_eq!(
        cell, None,
        "the default configuration asks for normal scheduling"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_2_onboard_unit_46_kg_from_the_side_tilted_over_http_only() {
    let cell = experiment(ScenarioName::OnboardUnit, true, &[]).await;
    assert_eq!(
        cell, None,
        "the default configuration asks for normal scheduling"
    );
}
