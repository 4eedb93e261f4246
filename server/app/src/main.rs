//! `featherlift [--config PATH]`: the server binary. Loads the configuration (default
//! `config/default.toml`, overridable from the environment), starts the server, logs the address
//! to open, and on Ctrl-C or SIGTERM commands standstill before it stops.

use anyhow::Context;
use featherlift::config::Config;
use std::path::PathBuf;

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
                    "featherlift [--config PATH]   (default config/default.toml; keys overridable as FEATHERLIFT_<SECTION>_<KEY>)"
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

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("FEATHERLIFT_LOG")
                .unwrap_or_else(|_| "info,tower_http=warn".into()),
        )
        .init();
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
    if let Some(password) = &running.generated_admin_password {
        println!("First start: created engineer account `admin` with password {password}");
        println!(
            "(shown once; set FEATHERLIFT_ADMIN_PASSWORD before the first start to choose it)"
        );
    }
    tracing::info!(url = %running.url(), simulated, "Featherlift is running: open {}/", running.url());
    shutdown_signal().await;
    tracing::info!("shutting down: commanding standstill first");
    running.shutdown().await;
    tracing::info!("stopped");
    Ok(())
}
