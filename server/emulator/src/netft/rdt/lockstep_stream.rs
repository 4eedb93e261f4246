//! The RDT stream in lockstep with the controller ([`crate::lockstep`]): one record per reading
//! the source produced in the last plant step, sent as soon as the step is done, and only then
//! the controller's next `<Rob>`. A new stream's first record (the current load) goes out at
//! once, so a client's start handshake completes before the controller's first cycle. Packet
//! fault knobs apply per datagram as on the wall clock; stalls do not (there is no wall
//! schedule to stall).

use super::RdtServer;
use crate::lockstep::Lockstep;
use std::io;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// How long one wait for a step lasts before requests and the shutdown flag are looked at.
const POLL: Duration = Duration::from_millis(1);

impl RdtServer {
    pub(super) fn run_in_lockstep(mut self, lockstep: &Lockstep) -> io::Result<()> {
        while !self.shared.shutdown.load(Ordering::Relaxed) {
            self.receive_requests(Duration::ZERO)?;
            self.apply_requests();
            self.send_first_record()?;
            if let Some(step) = lockstep.step_to_send(POLL) {
                self.send_readings()?;
                lockstep.sent(step);
            }
        }
        Ok(())
    }

    /// A stream that has produced nothing yet gets one record of the current load.
    fn send_first_record(&mut self) -> io::Result<()> {
        let Some(client) = self
            .stream
            .as_ref()
            .filter(|s| s.produced == 0)
            .map(|s| s.client)
        else {
            return Ok(());
        };
        self.first_load = Some(self.raw_load());
        self.build_datagram(1);
        self.transmit(client)
    }

    /// Every reading the source produced since the last step, `per_datagram` to a datagram;
    /// without a stream they are taken and dropped.
    fn send_readings(&mut self) -> io::Result<()> {
        loop {
            let Some((client, n)) = self
                .stream
                .as_ref()
                .filter(|s| s.remaining != Some(0))
                .map(|s| (s.client, s.per_datagram))
            else {
                while let Some(reading) = self.source.next_reading() {
                    self.last_reading = Some(reading);
                }
                return Ok(());
            };
            self.build_datagram(n);
            if self.datagram.is_empty() {
                return Ok(());
            }
            self.transmit(client)?;
            if self.stream.as_ref().is_some_and(|s| s.remaining == Some(0)) {
                self.stream = None;
                self.update(|st| st.streaming = false);
            }
        }
    }
}
