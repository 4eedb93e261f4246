//! One cycle of the cell, as the robot clocks it:
//!
//! ```text
//!  wait_state ─▶ poll sensor (every new sample) ─▶ answer queued commands ─▶ controller.step
//!     ─▶ send_command (exactly once per state) ─▶ publish snapshot + recording sample
//! ```
//! Nothing here allocates after warm-up, takes a lock, logs or waits on anything but the robot:
//! commands are `try_recv`ed, answers `try_send`ed into their one-slot reply channels, the
//! snapshot goes through a triple buffer and the recording ring drops (and counts) when full.
//!
//! [`CellLoop`] is public so that tests and benches can run cycles on their own thread (for the
//! allocation counter, or as fast as the simulated robot allows); [`super::spawn_cell`] runs the
//! same loop on the dedicated cell thread.

use super::api::{COMMAND_QUEUE_CAPACITY, CellHandle, Envelope, Request, SpawnError};
use super::config::CellConfig;
use super::controller::Controller;
use super::snapshot::{CellSnapshot, FaultCause, RecordSample};
use super::tape::{CycleView, StepEntry, TapeEntry, TapeOut};
use crate::driver::{LinkError, RobotCommand, RobotLink, WrenchSensor};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How a call to [`CellLoop::cycle`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleOutcome {
    /// A robot state came and was answered.
    Answered,
    /// No robot state within the wait (a gap; commands were still answered).
    NoState,
    /// The robot link is closed or broken; the cell is in Fault.
    LinkDown,
    /// The handle asked the thread to stop; standstill was commanded.
    ShutDown,
}

/// The wait for the robot: the configured `robot_wait_ms`, but never longer than the stop gap
/// (`robot_stop_gap_ms`, rounded up to whole ms), so that the gap rule fires when the gap
/// passes the stop time and not only when a long wait times out.
pub(crate) fn robot_wait(timing: &super::config::TimingLimits) -> Duration {
    let stop_gap_ms = timing.robot_stop_gap_ms.ceil();
    let wait_ms = if stop_gap_ms.is_finite() && stop_gap_ms >= 1.0 {
        timing.robot_wait_ms.min(stop_gap_ms as u64)
    } else {
        timing.robot_wait_ms
    };
    Duration::from_millis(wait_ms.max(1))
}

/// At most this many commands are taken per cycle (the rest wait for the next one).
const COMMANDS_PER_CYCLE: usize = 8;

/// The cell's loop state: the drivers, the controller and the publishing ends.
pub struct CellLoop {
    link: Box<dyn RobotLink>,
    sensor: Box<dyn WrenchSensor>,
    controller: Controller,
    commands: Receiver<Envelope>,
    snapshots: triple_buffer::Input<CellSnapshot>,
    recording: SyncSender<RecordSample>,
    /// The controller's tape, when the cell records one.
    tape: Option<TapeOut>,
    robot_wait: Duration,
    /// When the last robot state arrived (wall clock), for the true length of a gap.
    last_state_at: Option<Instant>,
    shutting_down: bool,
}

impl std::fmt::Debug for CellLoop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CellLoop")
            .field("mode", &self.controller.mode())
            .finish_non_exhaustive()
    }
}

impl CellLoop {
    /// Builds the loop and its handle without starting a thread (the caller runs
    /// [`CellLoop::cycle`]). The handle's `shutdown` then only asks for standstill.
    pub fn new(
        link: Box<dyn RobotLink>,
        sensor: Box<dyn WrenchSensor>,
        config: CellConfig,
    ) -> Result<(CellLoop, CellHandle), SpawnError> {
        let cycle = link.cycle();
        let controller = Controller::new(&config, cycle)?;
        let (command_tx, commands) = std::sync::mpsc::sync_channel(COMMAND_QUEUE_CAPACITY);
        let (snapshots, snapshot_out) = triple_buffer::triple_buffer(&controller.snapshot());
        let (recording, recording_rx) =
            std::sync::mpsc::sync_channel(config.recording_capacity.max(1));
        let (tape, tape_in) = super::tape::tape(config.tape_capacity).unzip();
        let reply_timeout = (cycle * 8).max(Duration::from_millis(50))
            + Duration::from_millis(config.timing.robot_wait_ms);
        let handle = CellHandle {
            commands: command_tx,
            snapshots: Arc::new(Mutex::new(snapshot_out)),
            recording: Arc::new(Mutex::new(recording_rx)),
            tape: Arc::new(Mutex::new(tape_in)),
            cycle,
            thread: Arc::new(Mutex::new(None)),
            calibration: controller.calibration_record(),
            realtime: Arc::new(std::sync::OnceLock::new()),
            reply_timeout,
        };
        let robot_wait = robot_wait(&config.timing);
        let cell = CellLoop {
            link,
            sensor,
            controller,
            commands,
            snapshots,
            recording,
            tape,
            robot_wait,
            last_state_at: None,
            shutting_down: false,
        };
        Ok((cell, handle))
    }

    /// Runs one cycle: waits for the robot, reads the sensor, answers commands, computes and sends
    /// the command, publishes. See the module doc.
    pub fn cycle(&mut self) -> CycleOutcome {
        let state = match self.link.wait_state(self.robot_wait) {
            Ok(state) => {
                self.last_state_at = Some(Instant::now());
                state
            }
            Err(LinkError::Timeout { waited_ms }) => {
                let since_last_state = self.since_last_state();
                self.tape(TapeEntry::Gap {
                    waited_ms,
                    since_last_state_ns: since_last_state
                        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)),
                });
                self.controller.on_robot_gap(waited_ms, since_last_state);
                self.answer_commands();
                self.publish();
                return if self.shutting_down {
                    CycleOutcome::ShutDown
                } else {
                    CycleOutcome::NoState
                };
            }
            Err(LinkError::Malformed { .. }) | Err(LinkError::NothingToAnswer) => {
                self.tape(TapeEntry::Malformed);
                self.controller.on_malformed_state();
                self.answer_commands();
                return CycleOutcome::NoState;
            }
            Err(LinkError::Closed { .. }) => {
                self.tape(TapeEntry::RobotLinkClosed);
                self.controller.fault(FaultCause::RobotLinkLost);
                self.answer_commands();
                self.publish();
                return if self.shutting_down {
                    CycleOutcome::ShutDown
                } else {
                    CycleOutcome::LinkDown
                };
            }
        };
        let started = Instant::now();
        self.tape(TapeEntry::State(state));
        self.controller.begin_cycle(&state);
        let controller = &mut self.controller;
        let tape = &mut self.tape;
        let polled = self.sensor.poll(&mut |sample| {
            if let Some(tape) = tape.as_mut() {
                tape.put(TapeEntry::Sample(*sample));
            }
            controller.on_sample(sample)
        });
        if polled.is_err() {
            self.tape(TapeEntry::SensorLinkLost);
            self.controller.fault(FaultCause::SensorLinkLost);
        }
        self.answer_commands();
        let stepped = !self.shutting_down;
        let command = if stepped {
            self.controller.step()
        } else {
            RobotCommand::Hold
        };
        let send_failed = self.link.send_command(&command).is_err();
        if send_failed {
            self.controller.fault(FaultCause::RobotLinkLost);
        }
        let compute = started.elapsed();
        self.controller.end_cycle(compute);
        self.tape_step(StepEntry {
            command,
            stepped,
            fit_taken: stepped && self.controller.fit_taken,
            send_failed,
            compute_ns: u64::try_from(compute.as_nanos()).unwrap_or(u64::MAX),
            view: None,
        });
        self.publish();
        self.record();
        if self.shutting_down {
            CycleOutcome::ShutDown
        } else {
            CycleOutcome::Answered
        }
    }

    /// How long ago the last robot state came: on the link's cell clock where it has one (in
    /// lockstep the wall clock runs on while the cell waits), else on the wall clock.
    fn since_last_state(&self) -> Option<Duration> {
        match (self.link.clock_now_ns(), self.controller.robot) {
            (Some(now_ns), Some(last)) => Some(Duration::from_nanos(
                now_ns.saturating_sub(last.timestamp_ns),
            )),
            _ => self.last_state_at.map(|t| t.elapsed()),
        }
    }

    /// The snapshot right now (for tests and benches running the loop themselves).
    pub fn controller_snapshot(&self) -> CellSnapshot {
        self.controller.snapshot()
    }

    /// The compute time of the last answered cycle (state received → command sent), µs.
    pub fn last_compute_us(&self) -> f64 {
        self.controller.timing.last_us
    }

    fn answer_commands(&mut self) {
        for _ in 0..COMMANDS_PER_CYCLE {
            let Ok(envelope) = self.commands.try_recv() else {
                break;
            };
            match envelope.request {
                Request::Shutdown => self.shutting_down = true,
                Request::Command(command) => {
                    let answer = self.controller.handle(command);
                    if let Some(tape) = self.tape.as_mut() {
                        tape.put_command(&command, answer.is_ok());
                    }
                    // The caller may have given up waiting; its slot is then simply gone.
                    let _ = envelope.reply.try_send(answer);
                }
            }
        }
    }

    fn tape(&mut self, entry: TapeEntry) {
        if let Some(tape) = self.tape.as_mut() {
            tape.put(entry);
        }
    }

    fn tape_step(&mut self, mut step: StepEntry) {
        let Some(tape) = self.tape.as_mut() else {
            return;
        };
        let c = &self.controller;
        step.view = Some(CycleView {
            mode: c.mode(),
            base_from_tool: c.measured_tool,
            external_wrench_in_tool: c.estimates.external_in_tool,
            commanded_twist_in_base: c.twist,
        });
        tape.put(TapeEntry::Step(step));
        self.controller.counters.tape_lost = tape.lost_total;
    }

    fn publish(&mut self) {
        self.snapshots.write(self.controller.snapshot());
    }

    fn record(&mut self) {
        let Some(sample) = self.controller.record_sample() else {
            return;
        };
        if let Err(TrySendError::Full(_)) = self.recording.try_send(sample) {
            self.controller.count_recording_drop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::config::TimingLimits;

    #[test]
    fn the_robot_wait_never_outlasts_the_stop_gap() {
        let wait = |robot_wait_ms, robot_stop_gap_ms| {
            robot_wait(&TimingLimits {
                robot_wait_ms,
                robot_stop_gap_ms,
                ..TimingLimits::default()
            })
        };
        // The defaults: a 100 ms wait is cut to the 20 ms stop gap.
        assert_eq!(
            robot_wait(&TimingLimits::default()),
            Duration::from_millis(20)
        );
        assert_eq!(wait(8, 20.0), Duration::from_millis(8));
        assert_eq!(wait(100, 12.5), Duration::from_millis(13));
        assert_eq!(wait(100, f64::NAN), Duration::from_millis(100));
        assert_eq!(wait(0, 20.0), Duration::from_millis(1));
    }
}
