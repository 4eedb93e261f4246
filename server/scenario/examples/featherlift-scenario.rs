//! `featherlift-scenario <cabin-panel|onboard-unit|all> [--results DIR]`: starts the server on
//! the simulated cell in this process (127.0.0.1, free port, fresh store), runs the paper's
//! experiment over its HTTP API and writes the report into `results/` (git-ignored).
//!
//!     cargo run -p featherlift-scenario --example featherlift-scenario -- cabin-panel

#[path = "../support/launch.rs"]
mod launch;

use anyhow::{Context, bail};
use featherlift_scenario::ScenarioName;
use std::path::PathBuf;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut names = Vec::new();
    let mut results = launch::repo_root().join("results");
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--results" => {
                results = PathBuf::from(args.next().context("--results needs a folder")?)
            }
            "all" => names.extend(ScenarioName::ALL),
            other => names.push(other.parse::<ScenarioName>().map_err(anyhow::Error::msg)?),
        }
    }
    if names.is_empty() {
        bail!("usage: featherlift-scenario <cabin-panel|onboard-unit|all> [--results DIR]");
    }
    for name in names {
        let launched = launch::launch(name, &results, &[])
            .await
            .map_err(anyhow::Error::msg)?;
        let outcome =
            featherlift_scenario::run(name, &launched.options, &launched.technician).await;
        if outcome.is_err()
            && let Some(sim) = launched.running.state.cell.sim.as_ref()
        {
            let t = sim.truth();
            eprintln!(
                "simulated cell at the failure: in contact {}, contact on the part {:?} N / {:?} N·m, sensor saturated {}, payload pose {:?}",
                t.in_contact,
                t.contact_on_part_in_base.force,
                t.contact_on_part_in_base.torque,
                t.saturated,
                t.base_from_payload.map(|p| p.translation.vector)
            );
        }
        launched.stop().await;
        let report = outcome.with_context(|| format!("scenario {}", name.slug()))?;
        println!(
            "{}: assembly record {} ({:?}), {} telemetry frames, peak guiding force {:.1} N, report {}",
            name.slug(),
            report.record.id,
            report.record.result,
            report.sample_count,
            report.peak_guiding_force_n,
            report.html_path.display()
        );
    }
    Ok(())
}
