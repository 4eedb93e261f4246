//! The controller's cycles in lockstep with the cell ([`crate::lockstep`]): the same `<Rob>`,
//! `<Sen>`, HOLDON and monitoring as on the wall clock, with three differences.
//!
//! - A cycle starts only when the Net F/T box has sent the samples of the last plant step, so
//!   the state the cell reads comes with exactly the samples of the motion it reports.
//! - Cell time is the cycle count times the cycle; the wall clock only paces it (a stall of the
//!   host delays the cycle and is never caught up in a burst).
//! - The reply is awaited without a wall deadline. A cycle is late only when its `<Rob>` did
//!   not go out fresh (an injected loss, reordering or stale IPOC) or went out at or past the
//!   cycle's end (an injected delay, which is cell time): then no reply can come in time and the
//!   plant moves at once with the held correction; a reply that comes later is stale.

use super::Controller;
use crate::kuka::stats::BreakOff;
use crate::lockstep::Lockstep;
use std::io;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often a wait looks at the shutdown flag.
const POLL: Duration = Duration::from_millis(2);

impl Controller {
    /// Runs until break-off, stop, `max_cycles` or shutdown, on `lockstep`'s clock.
    pub(super) fn cycles_in_lockstep(&mut self, lockstep: &Lockstep) -> BreakOff {
        if let Some(outcome) = self.open() {
            return outcome;
        }
        let cycle = Duration::from_millis(self.config.cycle_ms);
        let cycle_ns = u64::try_from(cycle.as_nanos()).unwrap_or(u64::MAX);
        let mut origin = Instant::now();
        let mut count = 0u64;
        loop {
            if let Some(outcome) = self.before_cycle(count) {
                return outcome;
            }
            while !lockstep.wait_sent(POLL) {
                if self.shared.shutdown.load(Ordering::Relaxed) {
                    return BreakOff::Shutdown;
                }
            }
            let cell_ns = count.saturating_mul(cycle_ns);
            count += 1;
            let prepared = match self.prepare_cycle() {
                Ok(p) => p,
                Err(e) => return socket_broke(&e),
            };
            // An injected delay is cell time: the <Rob> goes out that much later on the clock.
            let delay_ns = u64::try_from(prepared.delay.as_nanos()).unwrap_or(u64::MAX);
            let send_ns = cell_ns.saturating_add(delay_ns);
            origin = pace(lockstep, origin, send_ns);
            lockstep.advance_to(send_ns);
            let (sent_at, fresh) = match self.transmit_cycle(&prepared) {
                Ok(sent) => sent,
                Err(e) => return socket_broke(&e),
            };
            // Sent at or past its cycle's end, its reply cannot be on time.
            let in_time = delay_ns < cycle_ns;
            match self.await_reply_in_lockstep(sent_at, fresh && in_time, cycle.as_secs_f64()) {
                Ok(Some(outcome)) => return outcome,
                Ok(None) => {}
                Err(e) => return socket_broke(&e),
            }
            lockstep.stepped(count);
            if let Some(outcome) = self.check_timeout() {
                return outcome;
            }
            self.ipoc += self.config.step();
        }
    }

    /// Waits for the reply to this cycle's `<Rob>` if one can come in time (`expected`: sent
    /// fresh before the cycle's end), then moves the plant with the held correction. `Some` ends
    /// the session.
    fn await_reply_in_lockstep(
        &mut self,
        sent_at: Instant,
        expected: bool,
        dt_s: f64,
    ) -> io::Result<Option<BreakOff>> {
        let mut answered = false;
        while expected && !answered {
            if self.shared.shutdown.load(Ordering::Relaxed) {
                return Ok(Some(BreakOff::Shutdown));
            }
            if !crate::wait::readable(&self.socket, POLL)? {
                continue;
            }
            match self.take_reply(false, sent_at)? {
                None => {}
                Some(true) => return Ok(Some(BreakOff::Stopped)),
                Some(false) => answered = true,
            }
        }
        if let Err(outcome) = self.apply_correction(dt_s) {
            return Ok(Some(outcome));
        }
        self.count_late(!answered);
        Ok(None)
    }
}

/// Sleeps until cell time `cell_ns` is due on the wall; returns the origin to count from next,
/// moved on by however long the host held this cycle back.
fn pace(lockstep: &Lockstep, origin: Instant, cell_ns: u64) -> Instant {
    if !lockstep.paced() {
        return origin;
    }
    let due = lockstep.wall_due(origin, cell_ns);
    let now = Instant::now();
    match due.checked_duration_since(now) {
        Some(wait) => {
            std::thread::sleep(wait);
            origin
        }
        None => origin + now.duration_since(due),
    }
}

fn socket_broke(e: &io::Error) -> BreakOff {
    BreakOff::Socket {
        reason: e.to_string(),
    }
}
