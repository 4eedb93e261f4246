//! `featherlift-scenario <cabin-panel|onboard-unit|all> [--results DIR]`: starts the server on
//! the simulated cell in this process (127.0.0.1, free port, fresh store), runs the paper's
//! experiment over its HTTP API and writes the report into `DIR/<scenario>/` (default
//! `results/`, git-ignored). The same as `featherlift scenario <name>`, for several at once.
//!
//!     cargo run -p featherlift-scenario --example featherlift-scenario -- all

use anyhow::{Context, bail};
use featherlift_scenario::ScenarioName;
use std::path::{Path, PathBuf};

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut args = std::env::args().skip(1);
    let mut names = Vec::new();
    let mut results = root.join("results");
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
    let config = root.join("config/default.toml");
    for name in names {
        let dir = results.join(name.slug());
        let launched = featherlift::scenario::launch(name, &config, &root, &dir, &[]).await?;
        let outcome = launched.run(name).await;
        if outcome.is_err() {
            let t = launched.technician.truth();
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
        print!("{}", report.summary());
    }
    Ok(())
}
