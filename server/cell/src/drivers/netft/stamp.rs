//! When each RDT datagram reached this host: the kernel's receive timestamp (SO_TIMESTAMPNS),
//! on the cell clock.
//!
//! The cell thread reads the socket once per robot cycle, after the robot's state. Stamping a
//! sample with that read's time would put every sample of the cycle after the state it belongs
//! to; the kernel's stamp is when the datagram arrived. The kernel stamps on CLOCK_REALTIME; the
//! offset to the cell clock is taken at each read (both clocks read back to back), so a step of
//! the wall clock between two reads moves no stamp by more than that read's own error. Without a
//! stamp (the option refused, a message without one) the read's time is used, and counted.

use nix::sys::socket::{
    ControlMessageOwned, MsgFlags, SockaddrStorage, recvmsg, setsockopt, sockopt,
};
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, clock_gettime};
use std::io::{self, IoSliceMut};
use std::net::UdpSocket;
use std::os::fd::AsRawFd;

/// Receives datagrams with their kernel receive time.
#[derive(Debug)]
pub(super) struct StampedReceiver {
    /// Ancillary data space for one timestamp (allocated once).
    control: Vec<u8>,
    /// The kernel agreed to stamp datagrams.
    enabled: bool,
}

impl StampedReceiver {
    /// Asks the kernel to stamp every datagram on `socket`.
    pub(super) fn new(socket: &UdpSocket) -> Self {
        let enabled = setsockopt(socket, sockopt::ReceiveTimestampns, &true).is_ok();
        Self {
            control: nix::cmsg_space!(TimeSpec),
            enabled,
        }
    }

    /// True when the kernel stamps datagrams.
    pub(super) fn enabled(&self) -> bool {
        self.enabled
    }

    /// The offset from CLOCK_REALTIME to the cell clock now (`cell_now_ns` read just before).
    pub(super) fn offset_ns(cell_now_ns: u64) -> Option<i128> {
        let real = clock_gettime(ClockId::CLOCK_REALTIME).ok()?;
        Some(i128::from(cell_now_ns) - timespec_ns(&real))
    }

    /// One datagram into `buffer`, without blocking: its length and its kernel receive time on
    /// the cell clock (None without a stamp). `offset_ns` is [`Self::offset_ns`] of this read.
    pub(super) fn recv(
        &mut self,
        socket: &UdpSocket,
        buffer: &mut [u8],
        offset_ns: Option<i128>,
    ) -> io::Result<(usize, Option<u64>)> {
        let mut iov = [IoSliceMut::new(buffer)];
        let control = self.enabled.then_some(self.control.as_mut_slice());
        let msg = recvmsg::<SockaddrStorage>(
            socket.as_raw_fd(),
            &mut iov,
            control,
            MsgFlags::MSG_DONTWAIT,
        )
        .map_err(io::Error::from)?;
        let mut stamp = None;
        if let (Ok(cmsgs), Some(offset)) = (msg.cmsgs(), offset_ns) {
            for cmsg in cmsgs {
                if let ControlMessageOwned::ScmTimestampns(ts) = cmsg {
                    let ns = timespec_ns(&ts) + offset;
                    stamp = u64::try_from(ns).ok();
                }
            }
        }
        Ok((msg.bytes, stamp))
    }
}

fn timespec_ns(ts: &TimeSpec) -> i128 {
    i128::from(ts.tv_sec()) * 1_000_000_000 + i128::from(ts.tv_nsec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn a_loopback_datagram_is_stamped_between_its_send_and_its_read() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        tx.connect(rx.local_addr().unwrap()).unwrap();
        let mut receiver = StampedReceiver::new(&rx);
        assert!(receiver.enabled(), "Linux stamps UDP datagrams");
        let origin = Instant::now();
        let cell_ns = |t: Instant| t.duration_since(origin).as_nanos() as u64;
        std::thread::sleep(Duration::from_millis(2));
        let sent = cell_ns(Instant::now());
        tx.send(&[1, 2, 3]).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let read = cell_ns(Instant::now());
        let offset = StampedReceiver::offset_ns(read);
        let mut buffer = [0u8; 16];
        let (len, stamp) = receiver.recv(&rx, &mut buffer, offset).unwrap();
        assert_eq!(len, 3);
        let stamp = stamp.expect("a kernel stamp");
        // Stamped when it arrived, about 20 ms before the read (1 ms allowed for the clocks).
        assert!(
            stamp + 1_000_000 >= sent && stamp < read - 10_000_000,
            "{sent} {stamp} {read}"
        );
        let empty = receiver.recv(&rx, &mut buffer, offset).unwrap_err();
        assert_eq!(empty.kind(), io::ErrorKind::WouldBlock);
    }
}
