//! What happens before streaming: validating the config and reading the counts-per-unit from
//! the configured source; and the errors of starting a sensor.

use super::calibration::{CalibrationError, read_calinfo, read_netftapi2};
use super::types::{BiasMode, CountsPerUnit, CountsSource, NetFtConfig};
use std::io;
use std::net::SocketAddr;

/// Why the sensor could not be started.
#[derive(Debug, thiserror::Error)]
pub enum NetFtError {
    /// A configuration value is outside what the driver supports.
    #[error("invalid Net F/T config: {field} = {value}: {allowed}")]
    InvalidConfig {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The counts-per-unit could not be read.
    #[error("cannot read the sensor's calibration: {0}")]
    Calibration(#[from] CalibrationError),
    /// A socket operation failed.
    #[error("Net F/T socket ({what}): {source}")]
    Socket {
        /// What was being done.
        what: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// No record arrived after every start attempt.
    #[error("no RDT record from {address} after {attempts} start requests, {wait_ms} ms apart")]
    NoData {
        /// The sensor.
        address: SocketAddr,
        /// Attempts made.
        attempts: u32,
        /// Wait per attempt, ms.
        wait_ms: u64,
    },
}

pub(super) fn socket_error(what: &'static str) -> impl Fn(io::Error) -> NetFtError {
    move |source| NetFtError::Socket { what, source }
}

/// Reads the counts-per-unit from the configured source.
pub fn counts_per_unit(config: &NetFtConfig) -> Result<CountsPerUnit, NetFtError> {
    let host = config.address.ip();
    let scale = match config.counts {
        CountsSource::Readcalinfo { port } => read_calinfo(SocketAddr::new(host, port))?,
        CountsSource::Http { port } => read_netftapi2(SocketAddr::new(host, port))?,
        CountsSource::Config {
            counts_per_newton,
            counts_per_newton_metre,
        } => CountsPerUnit {
            counts_per_newton,
            counts_per_newton_metre,
        },
    };
    if !scale.is_valid() {
        return Err(NetFtError::InvalidConfig {
            field: "counts",
            value: format!("{scale:?}"),
            allowed: "finite, positive counts per N and per N·m",
        });
    }
    Ok(scale)
}

pub(super) fn validate(config: &NetFtConfig) -> Result<(), NetFtError> {
    let invalid = |field, value: String, allowed| {
        Err(NetFtError::InvalidConfig {
            field,
            value,
            allowed,
        })
    };
    if !(1..=7912).contains(&config.rate_hz) {
        return invalid(
            "rate_hz",
            config.rate_hz.to_string(),
            "1..=7000 (Net F/T), ..=7912 (Axia)",
        );
    }
    if config.start_attempts == 0 {
        return invalid("start_attempts", "0".to_owned(), "at least 1");
    }
    if config.bias == BiasMode::OnStart && config.bias_samples == 0 {
        return invalid(
            "bias_samples",
            "0".to_owned(),
            "at least 1 with bias = on_start",
        );
    }
    Ok(())
}
