//! The RDT stream in lockstep with the controller ([`crate::lockstep`]): one record per reading
//! the source produced in the last plant step, sent as soon as the step is done, and only then
//! the controller's next `<Rob>`. A new stream's first record (the current load) goes out at
//! once, so a client's start handshake completes before the controller's first cycle. Packet
//! fault knobs apply per datagram as on the wall clock; a stall (ordered, or after
//! `stall_after_records`) lasts its time on the cell clock, its readings dropped unsent.

use super::RdtServer;
use crate::lockstep::Lockstep;
use std::io;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How long one wait for a step lasts before requests and the shutdown flag are looked at.
const POLL: Duration = Duration::from_millis(1);

impl RdtServer {
    pub(super) fn run_in_lockstep(mut self, lockstep: &Lockstep) -> io::Result<()> {
        while !self.shared.shutdown.load(Ordering::Relaxed) {
            self.receive_requests(Duration::ZERO)?;
            self.apply_requests();
            self.stall_in_cell_time(lockstep);
            self.send_first_record()?;
            if let Some(step) = lockstep.step_to_send(POLL) {
                self.send_readings(lockstep)?;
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

    /// A stall the handle ordered (on the wall clock) lasts as long on the cell clock.
    fn stall_in_cell_time(&mut self, lockstep: &Lockstep) {
        let Some(until) = self.stream.as_mut().and_then(|s| s.stall_until.take()) else {
            return;
        };
        let left = until.saturating_duration_since(Instant::now());
        let left_ns = u64::try_from(left.as_nanos()).unwrap_or(u64::MAX);
        self.stall_until_ns = Some(lockstep.now_ns().saturating_add(left_ns));
    }

    /// Whether the stream is stalled at cell time `now_ns` (starting the configured stall
    /// after `stall_after_records` records).
    fn stalled(&mut self, now_ns: u64) -> bool {
        let stall_after = self.config.faults.stall_after_records;
        let stall_ns = self.config.faults.stall_ms.saturating_mul(1_000_000);
        if let Some(s) = self.stream.as_mut()
            && !s.stalled_once
            && stall_after.is_some_and(|k| s.produced >= k)
        {
            s.stalled_once = true;
            self.stall_until_ns = Some(now_ns.saturating_add(stall_ns));
            self.update(|st| st.stalls += 1);
        }
        match self.stall_until_ns {
            Some(until) if now_ns < until => true,
            Some(_) => {
                self.stall_until_ns = None;
                false
            }
            None => false,
        }
    }

    /// Every reading the source produced since the last step, `per_datagram` to a datagram;
    /// without a stream, or while it is stalled, they are taken and dropped.
    fn send_readings(&mut self, lockstep: &Lockstep) -> io::Result<()> {
        let stalled = self.stalled(lockstep.now_ns());
        loop {
            let Some((client, n)) = self
                .stream
                .as_ref()
                .filter(|s| s.remaining != Some(0) && !stalled)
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
