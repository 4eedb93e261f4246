//! The RSI UDP server socket: bound to the configured address, it receives one `<Rob>` per robot
//! cycle into a preallocated 64 KiB buffer and replies to the *source* address and port of that
//! datagram (the controller sends from an ephemeral port, not the configured one).
//!
//! No `SO_REUSEADDR`: a stale process holding the port makes `bind` fail loudly.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

/// Largest datagram accepted (large ETHERNET configs exceed 1 KiB).
pub const MAX_DATAGRAM_BYTES: usize = 65_536;

/// What one receive produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// A datagram of `len` bytes (in [`RsiTransport::datagram`]) from `from`.
    Datagram {
        /// Its length.
        len: usize,
        /// Its source address and port.
        from: SocketAddr,
    },
    /// Nothing arrived before the timeout.
    TimedOut,
}

/// The bound socket and its receive buffer.
#[derive(Debug)]
pub struct RsiTransport {
    socket: UdpSocket,
    buffer: Box<[u8]>,
    timeout: Option<Duration>,
}

impl RsiTransport {
    /// Binds `address` (port 0 picks a free port; see [`RsiTransport::local_addr`]).
    pub fn bind(address: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(address)?;
        Ok(Self {
            socket,
            buffer: vec![0u8; MAX_DATAGRAM_BYTES].into_boxed_slice(),
            timeout: None,
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Waits up to `timeout` (at least 1 µs) for one datagram.
    pub fn receive(&mut self, timeout: Duration) -> io::Result<Received> {
        let timeout = timeout.max(Duration::from_micros(1));
        if self.timeout != Some(timeout) {
            self.socket.set_read_timeout(Some(timeout))?;
            self.timeout = Some(timeout);
        }
        match self.socket.recv_from(&mut self.buffer) {
            Ok((len, from)) => Ok(Received::Datagram { len, from }),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Ok(Received::TimedOut)
            }
            Err(e) => Err(e),
        }
    }

    /// The bytes of the last datagram received.
    pub fn datagram(&self, len: usize) -> &[u8] {
        &self.buffer[..len.min(self.buffer.len())]
    }

    /// Sends `bytes` to `to`.
    pub fn send(&self, bytes: &[u8], to: SocketAddr) -> io::Result<()> {
        let sent = self.socket.send_to(bytes, to)?;
        if sent == bytes.len() {
            Ok(())
        } else {
            Err(io::Error::new(
                io::ErrorKind::WriteZero,
                "reply datagram truncated",
            ))
        }
    }
}
