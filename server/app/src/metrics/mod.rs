//! `/metrics` through `prometheus-client`: a registry built per scrape from collectors that read
//! what is already published (the cell's lock-free snapshot, the drivers' published counters,
//! the server's atomics), so a scrape never calls into the cell thread, plus the live HTTP
//! request metrics.
//!
//! Served as OpenMetrics text when the scraper asks for it (`Accept:
//! application/openmetrics-text`, as Prometheus does), else as the Prometheus text format 0.0.4.
//! Counters are named `*_total` in both. Datagrams from a foreign address on the RSI socket are
//! also logged, rate-limited, from the published counter ([`watch_foreign_datagrams`]).

mod cell;
mod drivers;
mod encode;
mod http;
mod server;
mod watch;

pub use drivers::DriverStats;
pub use http::{HttpMetrics, track_http};
pub use watch::{FOREIGN_LOG_PERIOD, watch_foreign_datagrams};

use crate::state::AppState;
use prometheus_client::encoding::{prometheus_text, text as openmetrics_text};
use prometheus_client::metrics::info::Info;
use prometheus_client::registry::Registry;
use std::sync::atomic::{AtomicU64, Ordering};

/// Server-side counters.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Telemetry clients connected now.
    pub clients: AtomicU64,
    /// Telemetry frames sent.
    pub frames_sent: AtomicU64,
    /// Telemetry clients dropped (send timeout, protocol violation, session end).
    pub clients_dropped: AtomicU64,
    /// Commands accepted by the cell.
    pub commands_ok: AtomicU64,
    /// Commands refused by the cell.
    pub commands_refused: AtomicU64,
    /// Logins refused.
    pub logins_failed: AtomicU64,
    /// HTTP requests by route.
    pub http: HttpMetrics,
}

impl Metrics {
    /// Counts a command.
    pub fn command(&self, ok: bool) {
        let c = if ok {
            &self.commands_ok
        } else {
            &self.commands_refused
        };
        c.fetch_add(1, Ordering::Relaxed);
    }
}

/// The `Content-Type` of the OpenMetrics text format.
pub const OPENMETRICS_CONTENT_TYPE: &str =
    "application/openmetrics-text; version=1.0.0; charset=utf-8";
/// The `Content-Type` of the Prometheus text format 0.0.4.
pub const PROMETHEUS_CONTENT_TYPE: &str = prometheus_text::CONTENT_TYPE;

/// The build: crate version and, when the build set `FEATHERLIFT_GIT_COMMIT`, the commit.
fn build_info() -> Info<Vec<(&'static str, &'static str)>> {
    Info::new(vec![
        ("version", env!("CARGO_PKG_VERSION")),
        (
            "commit",
            option_env!("FEATHERLIFT_GIT_COMMIT").unwrap_or("unknown"),
        ),
    ])
}

/// Every metric, read now.
fn registry(state: &AppState) -> Registry {
    let mut registry = Registry::default();
    registry.register("featherlift_build", "The server's build", build_info());
    registry.register_collector(Box::new(cell::CellCollector::read(state)));
    if let Some(stats) = &state.cell.drivers {
        registry.register_collector(Box::new(drivers::DriverCollector::read(stats)));
    }
    registry.register_collector(Box::new(server::ServerCollector::read(state)));
    state.metrics.http.register(&mut registry);
    registry
}

/// Renders every metric: OpenMetrics text (with `# EOF`) or Prometheus text 0.0.4.
pub fn render(state: &AppState, openmetrics: bool) -> String {
    let registry = registry(state);
    let mut out = String::with_capacity(16 * 1024);
    let encoded = if openmetrics {
        openmetrics_text::encode(&mut out, &registry)
    } else {
        prometheus_text::encode(&mut out, &registry)
    };
    if let Err(e) = encoded {
        tracing::error!(error = %e, "metrics encoding failed");
    }
    out
}
