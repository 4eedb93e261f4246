//! `featherlift [--config PATH]`: the server binary. Loads the configuration (default
//! `config/default.toml`, overridable from the environment), starts the server, logs the address
//! to open, and on Ctrl-C or SIGTERM commands standstill before it stops.
//!
//! `featherlift scenario <cabin-panel|onboard-unit> [--results DIR] [--url URL] [--config PATH]
//! [--over-the-wire [--wall-clock]]`: runs one of the paper's experiments end to end on the
//! simulated cell (in this process by default, `--over-the-wire` behind the KUKA RSI and Net F/T
//! emulators with the real drivers, in lockstep or with `--wall-clock` on their own time; `--url` drives a separately started simulated server over HTTP, loopback only) and
//! leaves `record.json` + `report.html` in DIR (default `results/<scenario>`). Exits 1 naming
//! the failing step when the scenario fails.

use anyhow::Context;
use clap::Parser;
use featherlift::config::Config;
use std::path::PathBuf;

/// The Featherlift server: REST + WebSocket API, HMI and the cell thread.
///
/// Every configuration key can also be set from the environment as FEATHERLIFT_<SECTION>_<KEY>
/// (e.g. FEATHERLIFT_HTTP_LISTEN=127.0.0.1:8080); log filter in FEATHERLIFT_LOG.
#[derive(Debug, Parser)]
#[command(name = "featherlift", version)]
struct Cli {
    /// Configuration file.
    #[arg(
        short,
        long,
        value_name = "PATH",
        default_value = "config/default.toml"
    )]
    config: PathBuf,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Runs one of the paper's experiments end to end on the simulated cell and leaves
    /// record.json and report.html in the results folder; exits 1 naming the failing step.
    #[cfg(feature = "harness")]
    Scenario(ScenarioArgs),
    /// Feeds a recording (a run file, or a session's recording.mcap) through this build's
    /// controller and reports where its decisions differ; exits 1 when any does. Run it from the
    /// folder the server ran in (the configuration's paths are relative to it).
    Replay(ReplayArgs),
}

/// `featherlift replay ...` arguments.
#[derive(Debug, clap::Args)]
struct ReplayArgs {
    /// The MCAP file.
    file: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// Replays a recording; prints the report; fails when a decision differs.
fn replay(args: &ReplayArgs) -> anyhow::Result<()> {
    let report = featherlift::replay::replay_file(&args.file)
        .with_context(|| format!("replay of {}", args.file.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.summary());
    }
    if report.differences > 0 || report.stopped.is_some() {
        anyhow::bail!(
            "{} decisions differ{}",
            report.differences,
            report
                .stopped
                .as_deref()
                .map_or(String::new(), |s| format!("; {s}"))
        );
    }
    Ok(())
}

/// `featherlift scenario ...` arguments.
#[cfg(feature = "harness")]
#[derive(Debug, clap::Args)]
struct ScenarioArgs {
    /// cabin-panel or onboard-unit.
    name: featherlift_scenario::ScenarioName,
    /// Where record.json and report.html go [default: results/<scenario>].
    #[arg(long, value_name = "DIR")]
    results: Option<PathBuf>,
    /// Drive a separately started simulated server over HTTP (loopback only) instead of one in
    /// this process.
    #[arg(long, value_name = "http://127.0.0.1:PORT")]
    url: Option<String>,
    /// Configuration of the in-process server.
    #[arg(
        short,
        long,
        value_name = "PATH",
        default_value = "config/default.toml"
    )]
    config: PathBuf,
    /// Run the in-process cell behind the KUKA RSI and Net F/T emulators, with the real drivers.
    #[arg(long)]
    over_the_wire: bool,
    /// With --over-the-wire: the emulators keep their own time on the wall clock, as real
    /// devices do (by default they step in lockstep with the cell on one virtual clock).
    #[arg(long, requires = "over_the_wire")]
    wall_clock: bool,
}

/// The shutdown signals (SIGTERM, Ctrl-C), registered before the server announces itself: a
/// signal that arrives right after "Featherlift is running" still gets the standstill first.
struct ShutdownSignals {
    #[cfg(unix)]
    unix: Option<(tokio::signal::unix::Signal, tokio::signal::unix::Signal)>,
}

impl ShutdownSignals {
    fn register() -> Self {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{SignalKind, signal};
            let unix = signal(SignalKind::terminate())
                .and_then(|term| Ok((term, signal(SignalKind::interrupt())?)))
                .ok();
            Self { unix }
        }
        #[cfg(not(unix))]
        Self {}
    }

    /// Waits for one of them.
    async fn wait(self) {
        #[cfg(unix)]
        if let Some((mut term, mut interrupt)) = self.unix {
            tokio::select! {
                _ = term.recv() => {}
                _ = interrupt.recv() => {}
            }
            return;
        }
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Runs a scenario; prints the outcome; the error names the failing step.
#[cfg(feature = "harness")]
async fn scenario(args: ScenarioArgs) -> anyhow::Result<()> {
    let name = args.name;
    let results = args
        .results
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(name.slug()));
    let mut pace = None;
    let report = match &args.url {
        Some(url) => featherlift::scenario::run_over_http(name, url, &results).await,
        None => {
            let root = std::env::current_dir().context("current directory")?;
            let extra = match (args.over_the_wire, args.wall_clock) {
                (true, true) => featherlift::scenario::wall_clock_overrides(),
                (true, false) => featherlift::scenario::over_the_wire_overrides(),
                _ => Vec::new(),
            };
            let launched =
                featherlift::scenario::launch(name, &args.config, &root, &results, &extra).await?;
            let cell_ns = || launched.running.state.cell.handle.snapshot().timestamp_ns;
            let (wall, cell_start_ns) = (std::time::Instant::now(), cell_ns());
            let outcome = launched.run(name).await;
            pace = Some((cell_ns().saturating_sub(cell_start_ns), wall.elapsed()));
            launched.stop().await;
            outcome
        }
    }
    .with_context(|| {
        format!(
            "scenario {} failed (report and record in {})",
            name.slug(),
            results.display()
        )
    })?;
    print!("{}", report.summary());
    if let Some((cell_ns, wall)) = pace {
        println!(
            "simulated {:.1} s of cell time in {:.1} s wall",
            cell_ns as f64 * 1e-9,
            wall.as_secs_f64()
        );
    }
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
    let cli = Cli::parse();
    match cli.command {
        #[cfg(feature = "harness")]
        Some(Command::Scenario(args)) => return scenario(args).await,
        Some(Command::Replay(args)) => return replay(&args),
        None => {}
    }
    let path = cli.config;
    let (config, overridden) =
        Config::load(&path).with_context(|| format!("configuration {}", path.display()))?;
    if !overridden.is_empty() {
        tracing::info!(keys = ?overridden, "configuration overridden from the environment");
    }
    let simulated = config.is_simulated();
    let signals = ShutdownSignals::register();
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
    signals.wait().await;
    tracing::info!("shutting down: commanding standstill first");
    running.shutdown().await;
    tracing::info!("stopped");
    Ok(())
}
