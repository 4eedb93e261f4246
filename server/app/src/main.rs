//! `featherlift [--config PATH]`: the server binary. Loads the configuration (default
//! `config/default.toml`, overridable from the environment), starts the server, logs the address
//! to open, and on Ctrl-C or SIGTERM commands standstill before it stops.
//!
//! `featherlift scenario <cabin-panel|onboard-unit> [--results DIR] [--url URL] [--config PATH]
//! [--over-the-wire]`: runs one of the paper's experiments end to end on the simulated cell (in
//! this process by default, `--over-the-wire` behind the KUKA RSI and Net F/T emulators with the
//! real drivers; `--url` drives a separately started simulated server over HTTP, loopback only) and
//! leaves `record.json` + `report.html` in DIR (default `results/<scenario>`). Exits 1 naming
//! the failing step when the scenario fails.

use anyhow::Context;
use featherlift::config::Config;
use featherlift_scenario::ScenarioName;
use std::path::PathBuf;

const SCENARIO_USAGE: &str = "featherlift scenario <cabin-panel|onboard-unit> [--results DIR] [--url http://127.0.0.1:PORT] [--config PATH] [--over-the-wire]";

fn config_path() -> anyhow::Result<PathBuf> {
    let mut args = std::env::args().skip(1);
    let mut path = PathBuf::from("config/default.toml");
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--config" | "-c" => {
                path = PathBuf::from(args.next().context("--config needs a path")?)
            }
            "--help" | "-h" => {
                println!(
                    "featherlift [--config PATH]   (default config/default.toml; keys overridable as FEATHERLIFT_<SECTION>_<KEY>)\n{SCENARIO_USAGE}"
                );
                std::process::exit(0);
            }
            other => {
                anyhow::bail!("unknown argument {other:?}; usage: featherlift [--config PATH]")
            }
        }
    }
    Ok(path)
}

async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(_) => {
                    let _ = ctrl_c.await;
                    return;
                }
            };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = ctrl_c.await;
}

/// `featherlift scenario ...` arguments.
struct ScenarioArgs {
    name: ScenarioName,
    results: PathBuf,
    url: Option<String>,
    config: PathBuf,
    over_the_wire: bool,
}

fn scenario_args(mut args: impl Iterator<Item = String>) -> anyhow::Result<ScenarioArgs> {
    let name: ScenarioName = args
        .next()
        .with_context(|| format!("usage: {SCENARIO_USAGE}"))?
        .parse()
        .map_err(anyhow::Error::msg)?;
    let mut parsed = ScenarioArgs {
        name,
        results: PathBuf::from("results").join(name.slug()),
        url: None,
        config: PathBuf::from("config/default.toml"),
        over_the_wire: false,
    };
    while let Some(arg) = args.next() {
        let mut value = || args.next().with_context(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--results" => parsed.results = PathBuf::from(value()?),
            "--url" => parsed.url = Some(value()?),
            "--config" | "-c" => parsed.config = PathBuf::from(value()?),
            "--over-the-wire" => parsed.over_the_wire = true,
            other => anyhow::bail!("unknown argument {other:?}; usage: {SCENARIO_USAGE}"),
        }
    }
    Ok(parsed)
}

/// Runs a scenario; prints the outcome; the error names the failing step.
async fn scenario(args: ScenarioArgs) -> anyhow::Result<()> {
    let name = args.name;
    let report = match &args.url {
        Some(url) => featherlift::scenario::run_over_http(name, url, &args.results).await,
        None => {
            let root = std::env::current_dir().context("current directory")?;
            let extra = if args.over_the_wire {
                featherlift::scenario::over_the_wire_overrides()
            } else {
                Vec::new()
            };
            let launched =
                featherlift::scenario::launch(name, &args.config, &root, &args.results, &extra)
                    .await?;
            let outcome = launched.run(name).await;
            launched.stop().await;
            outcome
        }
    }
    .with_context(|| {
        format!(
            "scenario {} failed (report and record in {})",
            name.slug(),
            args.results.display()
        )
    })?;
    print!("{}", report.summary());
    Ok(())
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("FEATHERLIFT_LOG")
                .unwrap_or_else(|_| "info,tower_http=warn".into()),
        )
        .init();
    let mut args = std::env::args().skip(1).peekable();
    if args.peek().map(String::as_str) == Some("scenario") {
        args.next();
        return scenario(scenario_args(args)?).await;
    }
    let path = config_path()?;
    let (config, overridden) =
        Config::load(&path).with_context(|| format!("configuration {}", path.display()))?;
    if !overridden.is_empty() {
        tracing::info!(keys = ?overridden, "configuration overridden from the environment");
    }
    let simulated = config.is_simulated();
    let running = featherlift::start(config)
        .await
        .context("start-up failed")?;
    if let Some(path) = &running.admin_password_file {
        println!(
            "First start: created engineer account `admin`; its password is in {} (mode 0600, \
             readable by this user only: read it, sign in, then delete the file)",
            path.display()
        );
        println!("(set FEATHERLIFT_ADMIN_PASSWORD before the first start to choose it instead)");
    }
    tracing::info!(url = %running.url(), simulated, "Featherlift is running: open {}/", running.url());
    shutdown_signal().await;
    tracing::info!("shutting down: commanding standstill first");
    running.shutdown().await;
    tracing::info!("stopped");
    Ok(())
}
