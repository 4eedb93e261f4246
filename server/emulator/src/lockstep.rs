//! Lockstep: the emulated devices and the cell on one virtual clock, so that over real loopback
//! sockets and the real drivers a run does not depend on how the host schedules its threads.
//!
//! ```text
//!  KUKA emulator, cycle k:  wait until the box has sent step k-1's samples
//!                           ─▶ pace (sleep to the wall deadline; never catch up after a stall)
//!                           ─▶ clock := k · cycle ─▶ <Rob> k ─▶ wait for its <Sen> (no wall
//!                              deadline: only a lost or stale <Rob> makes a cycle late)
//!                           ─▶ plant step k (the simulation produces the cycle's samples)
//!                           ─▶ stepped := k
//!  Net F/T emulator:        stepped > sent ─▶ one RDT record per produced sample ─▶ sent := k
//! ```
//! The cell stamps states and samples with the same clock ([`VirtualClock`]), so a sample's age
//! and the gap between two states are cell time: a host stall slows the whole cell down instead
//! of reading as a late robot or a stale sensor. Real-time behaviour (reply latency, late
//! replies under load) is measured in the benches and the soak with the wall clock.

use featherlift_cell::driver::CellClock;
use featherlift_cell::drivers::VirtualClock;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// The shared clock and the two devices' progress.
#[derive(Debug)]
pub struct Lockstep {
    clock: Arc<VirtualClock>,
    progress: Mutex<Progress>,
    changed: Condvar,
    /// Wall time per cell-time second: 1.0 paces the run in real time, 0.0 runs it as fast as
    /// the host allows.
    wall_per_cell_s: f64,
}

#[derive(Debug, Default, Clone, Copy)]
struct Progress {
    /// Plant steps the controller completed.
    stepped: u64,
    /// Steps whose samples the box has sent.
    sent: u64,
}

impl Lockstep {
    /// A lockstep at cell time 0; `wall_per_cell_s` as in [`Lockstep::pace`].
    pub fn new(wall_per_cell_s: f64) -> Arc<Self> {
        Arc::new(Self {
            clock: Arc::new(VirtualClock::new()),
            progress: Mutex::new(Progress::default()),
            changed: Condvar::new(),
            wall_per_cell_s: if wall_per_cell_s.is_finite() {
                wall_per_cell_s.max(0.0)
            } else {
                1.0
            },
        })
    }

    /// The clock the cell's drivers stamp with.
    pub fn clock(&self) -> Arc<VirtualClock> {
        Arc::clone(&self.clock)
    }

    /// Cell time now, ns.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// Moves cell time to `ns` (never back).
    pub fn advance_to(&self, ns: u64) {
        self.clock.advance_to(ns);
    }

    /// The wall instant by which cell time `cell_ns` (counted from `origin`, the wall instant of
    /// cell time 0) is due.
    pub fn wall_due(&self, origin: Instant, cell_ns: u64) -> Instant {
        origin + Duration::from_secs_f64(cell_ns as f64 * 1e-9 * self.wall_per_cell_s)
    }

    /// Whether runs are paced against the wall clock at all.
    pub fn paced(&self) -> bool {
        self.wall_per_cell_s > 0.0
    }

    /// The controller finished plant step `step`: its samples may go out.
    pub fn stepped(&self, step: u64) {
        self.update(|p| p.stepped = p.stepped.max(step));
    }

    /// The box sent the samples of every step up to `step`.
    pub fn sent(&self, step: u64) {
        self.update(|p| p.sent = p.sent.max(step));
    }

    /// The newest step whose samples are still to be sent, waiting up to `wait` for one.
    pub fn step_to_send(&self, wait: Duration) -> Option<u64> {
        let pending = |p: &Progress| (p.stepped > p.sent).then_some(p.stepped);
        let guard = self.progress.lock().ok()?;
        if let Some(step) = pending(&guard) {
            return Some(step);
        }
        let (guard, _) = self
            .changed
            .wait_timeout_while(guard, wait, |p| pending(p).is_none())
            .ok()?;
        pending(&guard)
    }

    /// Waits up to `wait` until the box has sent every stepped sample; true when it has.
    pub fn wait_sent(&self, wait: Duration) -> bool {
        let Ok(guard) = self.progress.lock() else {
            return false;
        };
        self.changed
            .wait_timeout_while(guard, wait, |p| p.sent < p.stepped)
            .is_ok_and(|(p, _)| p.sent >= p.stepped)
    }

    fn update(&self, f: impl FnOnce(&mut Progress)) {
        if let Ok(mut p) = self.progress.lock() {
            f(&mut p);
        }
        self.changed.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_sent_once_and_the_controller_waits_for_it() {
        let lockstep = Lockstep::new(0.0);
        assert_eq!(lockstep.step_to_send(Duration::from_millis(1)), None);
        assert!(lockstep.wait_sent(Duration::ZERO), "nothing stepped yet");
        lockstep.stepped(1);
        assert!(!lockstep.wait_sent(Duration::from_millis(1)));
        let box_side = {
            let l = Arc::clone(&lockstep);
            std::thread::spawn(move || {
                let step = l.step_to_send(Duration::from_secs(5));
                l.sent(step.unwrap_or(0));
                step
            })
        };
        assert!(lockstep.wait_sent(Duration::from_secs(5)));
        assert_eq!(box_side.join().ok().flatten(), Some(1));
        assert_eq!(lockstep.step_to_send(Duration::from_millis(1)), None);
    }

    #[test]
    fn cell_time_is_paced_against_the_wall_only_when_asked() {
        let origin = Instant::now();
        let paced = Lockstep::new(1.0);
        assert_eq!(
            paced.wall_due(origin, 4_000_000),
            origin + Duration::from_millis(4)
        );
        let free = Lockstep::new(0.0);
        assert!(!free.paced());
        assert_eq!(free.wall_due(origin, 4_000_000), origin);
        assert_eq!(Lockstep::new(f64::NAN).wall_due(origin, 1_000_000_000), origin + Duration::from_secs(1));
    }
}
