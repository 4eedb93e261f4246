//! Waiting for a datagram with microsecond precision.
//!
//! `SO_RCVTIMEO` (std's `set_read_timeout`) is kept in kernel jiffies, so a 3.9 ms timeout can
//! last 4–8 ms: useless for a controller that must start the next cycle on time, or for a sensor
//! sending every 143 µs. `ppoll(2)` takes a nanosecond timeout on a high-resolution timer.

use std::io;
use std::net::UdpSocket;
use std::time::Duration;

/// Blocks until `socket` is readable or `timeout` passed; true when readable.
pub(crate) fn readable(socket: &UdpSocket, timeout: Duration) -> io::Result<bool> {
    let timeout = rustix::event::Timespec::try_from(timeout)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "timeout too large"))?;
    let mut fds = [rustix::event::PollFd::new(
        socket,
        rustix::event::PollFlags::IN,
    )];
    loop {
        match rustix::event::poll(&mut fds, Some(&timeout)) {
            Ok(n) => return Ok(n > 0),
            Err(rustix::io::Errno::INTR) => continue,
            Err(e) => return Err(e.into()),
        }
    }
}
