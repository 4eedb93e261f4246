//! Real-time device threads: the emulated devices stand in for real-time hardware, so their
//! threads can take SCHED_FIFO like the cell's ([`RealtimePlant`], [`RealtimeSource`]).
//!
//! ```text
//!  KukaEmulator thread ─▶ RealtimePlant::step ─┐ first call: SCHED_FIFO `priority` (once),
//!  NetFtEmulator thread ─▶ RealtimeSource::… ──┘ the outcome handed to `report`; then the inner
//!                                                 plant or source as it is
//! ```
//! The priority is taken on the device's own thread (the first call comes from it); where the
//! system refuses it (no CAP_SYS_NICE), the thread stays on normal scheduling and `report`
//! says why.

use crate::kuka::RobotPlant;
use crate::netft::WrenchSource;
use featherlift_cell::control::thread::{RealtimeSetup, configure_realtime};
use featherlift_core::Wrench;
use featherlift_core::frames::KukaFrame;

/// Where the outcome of a device thread's real-time set-up goes: the device's name and what
/// the set-up achieved.
pub type Report = fn(&'static str, &RealtimeSetup);

/// Raises the thread that first calls [`RealtimeOnce::raise`] to SCHED_FIFO (once).
#[derive(Debug)]
pub struct RealtimeOnce {
    priority: Option<u8>,
    device: &'static str,
    report: Report,
}

impl RealtimeOnce {
    /// SCHED_FIFO `priority` (none: stay normal, say nothing) for the thread of `device`.
    pub fn new(priority: Option<u8>, device: &'static str, report: Report) -> Self {
        Self {
            priority,
            device,
            report,
        }
    }

    /// Takes the priority on the calling thread, the first time only.
    pub fn raise(&mut self) {
        if let Some(priority) = self.priority.take() {
            (self.report)(self.device, &configure_realtime(Some(priority), false));
        }
    }
}

/// The emulated controller's arm, on a real-time thread.
pub struct RealtimePlant<P: ?Sized> {
    realtime: RealtimeOnce,
    inner: Box<P>,
}

impl<P: ?Sized> std::fmt::Debug for RealtimePlant<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealtimePlant")
            .field("realtime", &self.realtime)
            .finish_non_exhaustive()
    }
}

impl<P: RobotPlant + ?Sized> RealtimePlant<P> {
    /// `inner`, whose thread takes `realtime`'s priority at the first step.
    pub fn new(inner: Box<P>, realtime: RealtimeOnce) -> Self {
        Self { realtime, inner }
    }
}

impl<P: RobotPlant + ?Sized> RobotPlant for RealtimePlant<P> {
    fn setpoint_axes_deg(&self) -> [f64; 6] {
        self.inner.setpoint_axes_deg()
    }

    fn step(&mut self, commanded_axes_deg: &[f64; 6], dt_s: f64) -> [f64; 6] {
        self.realtime.raise();
        self.inner.step(commanded_axes_deg, dt_s)
    }

    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame> {
        self.inner.pose(axes_deg)
    }

    fn axes_of(&self, pose: &KukaFrame, near_deg: &[f64; 6]) -> Option<[f64; 6]> {
        self.inner.axes_of(pose, near_deg)
    }
}

/// The emulated transducer, on a real-time thread.
pub struct RealtimeSource<S: ?Sized> {
    realtime: RealtimeOnce,
    inner: Box<S>,
}

impl<S: ?Sized> std::fmt::Debug for RealtimeSource<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealtimeSource")
            .field("realtime", &self.realtime)
            .finish_non_exhaustive()
    }
}

impl<S: WrenchSource + ?Sized> RealtimeSource<S> {
    /// `inner`, whose thread takes `realtime`'s priority at the first record.
    pub fn new(inner: Box<S>, realtime: RealtimeOnce) -> Self {
        Self { realtime, inner }
    }
}

impl<S: WrenchSource + ?Sized> WrenchSource for RealtimeSource<S> {
    fn wrench_in_sensor(&mut self, t_s: f64) -> Wrench {
        self.realtime.raise();
        self.inner.wrench_in_sensor(t_s)
    }

    fn next_reading(&mut self) -> Option<Wrench> {
        self.realtime.raise();
        self.inner.next_reading()
    }
}
