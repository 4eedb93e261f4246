//! What happens before streaming: validating the config, reading the counts-per-unit from
//! the configured source and sizing the socket's receive buffer; and the errors of starting a
//! sensor.

use super::calibration::{CalibrationError, read_calinfo, read_netftapi2};
use super::types::{BiasMode, CountsPerUnit, CountsSource, NetFtConfig};
use std::io;
use std::net::{SocketAddr, UdpSocket};

/// Kernel receive-buffer bytes one small RDT datagram costs: Linux charges the packet buffer's
/// true size (832 bytes for a 36-byte datagram on loopback, measured on Linux 6), not the
/// payload; rounded up for other drivers and kernels.
const KERNEL_BYTES_PER_DATAGRAM: u64 = 1024;
/// Longest receive buffer that may be asked for, ms of stream.
const MAX_RECEIVE_BUFFER_MS: u32 = 2000;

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

/// Asks the kernel for a receive buffer holding `receive_buffer_ms` of real-time stream (one
/// record per datagram, the worst case), forcing it past `net.core.rmem_max` when the process
/// may, and returns the size granted. Logs the outcome once; warns when the buffer holds less
/// than asked, since a cell-thread stall longer than that loses records in the kernel.
pub(super) fn size_receive_buffer(socket: &UdpSocket, config: &NetFtConfig) -> Option<u64> {
    use rustix::net::sockopt;
    let read_back = || {
        sockopt::socket_recv_buffer_size(socket)
            .ok()
            .map(|b| b as u64)
    };
    if config.receive_buffer_ms == 0 {
        return read_back();
    }
    let datagrams =
        (u64::from(config.rate_hz) * u64::from(config.receive_buffer_ms)).div_ceil(1000);
    let requested = datagrams * KERNEL_BYTES_PER_DATAGRAM;
    let request = usize::try_from(requested).unwrap_or(usize::MAX);
    // Capped at net.core.rmem_max; Linux grants twice the (capped) request.
    let _ = sockopt::set_socket_recv_buffer_size(socket, request);
    if read_back().is_some_and(|granted| granted < requested) {
        // Needs CAP_NET_ADMIN; without it the capped size stays.
        let _ = sockopt::set_socket_recv_buffer_size_force(socket, request);
    }
    let granted = read_back();
    let holds_ms =
        granted.map(|g| g / KERNEL_BYTES_PER_DATAGRAM * 1000 / u64::from(config.rate_hz));
    if granted.is_some_and(|g| g >= requested) {
        tracing::info!(
            requested_bytes = requested,
            granted_bytes = granted,
            holds_ms,
            "Net F/T receive buffer sized"
        );
    } else {
        tracing::warn!(
            requested_bytes = requested,
            granted_bytes = granted,
            holds_ms,
            wanted_ms = config.receive_buffer_ms,
            "Net F/T receive buffer smaller than asked (raise net.core.rmem_max or grant \
             CAP_NET_ADMIN): a longer stall of the cell thread loses records in the kernel"
        );
    }
    granted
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
    if config.receive_buffer_ms > MAX_RECEIVE_BUFFER_MS {
        return invalid(
            "receive_buffer_ms",
            config.receive_buffer_ms.to_string(),
            "0 (OS default) ..= 2000",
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

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> NetFtConfig {
        NetFtConfig::new("127.0.0.1:49152".parse().unwrap())
    }

    #[test]
    fn a_receive_buffer_beyond_two_seconds_is_refused() {
        let mut c = config();
        c.receive_buffer_ms = MAX_RECEIVE_BUFFER_MS + 1;
        let err = validate(&c).unwrap_err();
        assert!(
            err.to_string().contains("receive_buffer_ms = 2001"),
            "{err}"
        );
        c.receive_buffer_ms = MAX_RECEIVE_BUFFER_MS;
        assert!(validate(&c).is_ok());
    }

    #[test]
    fn the_buffer_granted_holds_the_stream_asked_for_or_the_system_cap() {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let os_default = size_receive_buffer(
            &socket,
            &NetFtConfig {
                receive_buffer_ms: 0,
                ..config()
            },
        )
        .unwrap();
        let granted = size_receive_buffer(&socket, &config()).unwrap();
        // 250 ms at 7 kHz, 1 KiB a datagram.
        let requested = 1750 * KERNEL_BYTES_PER_DATAGRAM;
        let rmem_max: u64 = std::fs::read_to_string("/proc/sys/net/core/rmem_max")
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!(
            granted >= requested || granted == 2 * rmem_max,
            "granted {granted} B (OS default {os_default} B, rmem_max {rmem_max} B)"
        );
        assert!(granted > os_default);
    }
}
