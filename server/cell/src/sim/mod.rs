//! The simulated assembly cell: a KR 300-class arm carrying fixture and part through an Omega191
//! F/T sensor, a satellite structure with mounting face and locating pins, and a virtual hand.
//!
//! It is the product's embedded default and the ground truth of every test. It implements the
//! same driver traits as the hardware, so the cell thread cannot tell it from the real cell:
//! ```text
//!   SimCell::new(SimConfig, seed) ─▶ SimParts { link, sensor, control, clock }
//!   link.wait_state()   ── advances one robot cycle (4 ms): 28 physics/sensor samples at 7 kHz
//!                          (engine: arm servo → FK → contact/fastening/hand → sensor electronics)
//!   sensor.poll()       ── hands over the samples of the cycles since the last poll
//!   link.send_command() ── the joint target the arm follows from the next cycle on
//!   control (any thread, Clone) ── virtual hand, loads, fastening; reads the ground truth
//! ```
//! Deterministic for a seed ([`Pacing::AsFastAsPossible`]); [`Pacing::Realtime`] paces
//! `wait_state` against the wall clock for the running product.

mod arm;
pub mod config;
pub mod control;
mod dynamics;
mod engine;
pub mod files;
pub mod ft;
mod hand;
pub mod load;
mod validate;
mod world;

pub use config::{
    ContactConfig, DriftConfig, FasteningConfig, LocatingPin, MAX_CROSS_TALK, MAX_DELAY_CYCLES,
    Pacing, SensorConfig, ServoPlant, ServoResponse, SimConfig, StructureConfig,
};
pub use control::{HandAction, LoadSlot, SimControl, SimControlError, SimTruth};
pub use files::{
    DescriptionError, load_load_spec, load_robot_model, load_spec_from_toml_str,
    robot_model_from_toml_str,
};
pub use load::{LoadError, LoadKind, LoadSpec, MountedLoad, PinHole};

use crate::driver::{
    CellClock, LinkError, RobotCommand, RobotLink, RobotState, SensorError, WrenchSample,
    WrenchSensor,
};
use control::Shared;
use engine::Engine;
use featherlift_core::kinematics::{RobotModel, RobotModelError};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Samples kept for a sensor that is not polled (about 0.6 s at 7 kHz); older ones are dropped,
/// as a UDP receive buffer would.
pub const SAMPLE_BUFFER_CAPACITY: usize = 4096;

/// In realtime pacing, a caller more than this many cycles behind the wall clock is not caught up
/// with a burst of cycles: the pacing restarts from now.
pub const REALTIME_CATCH_UP_CYCLES: u32 = 10;

/// Why a simulated cell could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The robot model is invalid.
    #[error(transparent)]
    Robot(#[from] RobotModelError),
    /// A load is invalid.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Another configuration value is invalid.
    #[error("simulation config: {field} = {value} is invalid ({allowed})")]
    Invalid {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// The simulated cell's clock: simulated time, ns (shared by link and sensor timestamps).
#[derive(Debug, Default)]
pub struct SimClock {
    now_ns: AtomicU64,
}

impl CellClock for SimClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::Acquire)
    }
}

/// Builds simulated cells.
#[derive(Debug)]
pub struct SimCell;

/// The pieces of one simulated cell: hand `link` and `sensor` to the cell thread, keep `control`.
#[derive(Debug)]
pub struct SimParts {
    /// The robot side ([`RobotLink`]).
    pub link: SimLink,
    /// The F/T sensor side ([`WrenchSensor`]).
    pub sensor: SimSensor,
    /// Virtual hand, loads, fastening, ground truth.
    pub control: SimControl,
    /// Simulated time.
    pub clock: Arc<SimClock>,
}

impl SimCell {
    /// Validates `config` and builds a cell whose noise and drift follow `seed`.
    #[expect(
        clippy::new_ret_no_self,
        reason = "a cell is its parts: link and sensor go to the cell thread, control stays"
    )]
    pub fn new(config: SimConfig, seed: u64) -> Result<SimParts, SimError> {
        validate::validate(&config)?;
        let engine = Engine::new(&config, seed);
        let shared = Arc::new(Mutex::new(Shared::default()));
        let samples = Arc::new(Mutex::new(SampleRing {
            samples: VecDeque::with_capacity(SAMPLE_BUFFER_CAPACITY),
            dropped: 0,
        }));
        let clock = Arc::new(SimClock::default());
        let control = SimControl {
            shared: shared.clone(),
        };
        {
            let mut shared = control.lock();
            shared.truth = *engine.truth();
            shared.loads = engine.loads().clone();
        }
        let per_cycle =
            (config.sensor.sample_rate_hz * config.cycle.as_secs_f64()).ceil() as usize + 1;
        Ok(SimParts {
            link: SimLink {
                engine,
                cycle: config.cycle,
                pacing: config.pacing,
                shared,
                samples: samples.clone(),
                scratch: Vec::with_capacity(per_cycle),
                clock: clock.clone(),
                wall_start: None,
                anchor_cycle: 0,
                awaiting_answer: false,
                late_replies: 0,
                late_commands: 0,
            },
            sensor: SimSensor { samples },
            control,
            clock,
        })
    }
}

#[derive(Debug)]
struct SampleRing {
    samples: VecDeque<WrenchSample>,
    dropped: u64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // The protected data are plain values; a panic elsewhere cannot leave them half-written.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The robot side of a simulated cell. Owns the physics: each `wait_state` advances one cycle.
#[derive(Debug)]
pub struct SimLink {
    engine: Engine,
    cycle: Duration,
    pacing: Pacing,
    shared: Arc<Mutex<Shared>>,
    samples: Arc<Mutex<SampleRing>>,
    scratch: Vec<WrenchSample>,
    clock: Arc<SimClock>,
    wall_start: Option<Instant>,
    /// The simulated cycle at `wall_start`.
    anchor_cycle: u64,
    awaiting_answer: bool,
    late_replies: u64,
    /// Commands still to drop as too late.
    late_commands: u32,
}

impl SimLink {
    /// The robot model the simulation uses.
    pub fn model(&self) -> &RobotModel {
        self.engine.model()
    }

    /// The ground truth now (the same as `SimControl::truth`, without the lock).
    pub fn truth(&self) -> &SimTruth {
        self.engine.truth()
    }

    fn cycle_index_since_anchor(&self) -> u32 {
        u32::try_from(self.engine.cycle() - self.anchor_cycle).unwrap_or(u32::MAX)
    }

    fn pace(&mut self, timeout: Duration) -> Result<(), LinkError> {
        if self.pacing != Pacing::Realtime {
            return Ok(());
        }
        let now = Instant::now();
        let mut start = *self.wall_start.get_or_insert(now);
        let mut due = start + self.cycle * (self.cycle_index_since_anchor() + 1);
        if now > due + self.cycle * REALTIME_CATCH_UP_CYCLES {
            // Far behind (the caller paused): re-anchor instead of bursting to catch up.
            start = now;
            self.wall_start = Some(start);
            self.anchor_cycle = self.engine.cycle();
            due = start + self.cycle;
        }
        if due > now {
            let wait = due - now;
            if wait > timeout {
                std::thread::sleep(timeout);
                return Err(LinkError::Timeout {
                    waited_ms: timeout.as_millis() as u64,
                });
            }
            std::thread::sleep(wait);
        }
        Ok(())
    }
}

impl RobotLink for SimLink {
    fn wait_state(&mut self, timeout: Duration) -> Result<RobotState, LinkError> {
        self.pace(timeout)?;
        if self.awaiting_answer {
            // Like the robot: an unanswered cycle counts as late and the last command stands.
            self.late_replies += 1;
        }
        let lost;
        {
            let mut shared = lock(&self.shared);
            if self.engine.take_requests(&mut shared.requests) {
                // Not steady state: a load was mounted, moved or removed.
                shared.loads = self.engine.loads().clone();
            }
            self.late_commands += std::mem::take(&mut shared.late_commands);
            lost = std::mem::take(&mut shared.lost_states);
        }
        self.scratch.clear();
        self.engine.step_cycle(&mut self.scratch);
        for _ in 0..lost {
            // A lost state is an unanswered cycle: late, and the last command stands.
            self.late_replies += 1;
            self.engine.step_cycle(&mut self.scratch);
        }
        {
            let mut ring = lock(&self.samples);
            for s in &self.scratch {
                if ring.samples.len() == SAMPLE_BUFFER_CAPACITY {
                    ring.samples.pop_front();
                    ring.dropped += 1;
                }
                ring.samples.push_back(*s);
            }
        }
        lock(&self.shared).truth = *self.engine.truth();
        self.clock
            .now_ns
            .store(self.engine.time_ns(), Ordering::Release);
        self.awaiting_answer = true;
        let (joints, target) = self.engine.joints();
        Ok(RobotState {
            sequence: self.engine.cycle(),
            timestamp_ns: self.engine.time_ns(),
            joints_rad: joints,
            setpoint_joints_rad: Some(target),
            base_from_flange: Some(self.engine.truth().base_from_flange),
            late_reply_count: Some(self.late_replies),
        })
    }

    fn send_command(&mut self, command: &RobotCommand) -> Result<(), LinkError> {
        if !self.awaiting_answer {
            return Err(LinkError::NothingToAnswer);
        }
        self.late_commands += std::mem::take(&mut lock(&self.shared).late_commands);
        if self.late_commands > 0 {
            // Too late for this cycle (SimControl::delay_next_commands): dropped, and counted
            // at the next state.
            self.late_commands -= 1;
            return Ok(());
        }
        self.awaiting_answer = false;
        self.engine.command(command);
        Ok(())
    }

    fn cycle(&self) -> Duration {
        self.cycle
    }
}

/// The F/T sensor side of a simulated cell.
#[derive(Debug)]
pub struct SimSensor {
    samples: Arc<Mutex<SampleRing>>,
}

impl SimSensor {
    /// Samples dropped because nobody polled for longer than the buffer holds.
    pub fn dropped_samples(&self) -> u64 {
        lock(&self.samples).dropped
    }
}

impl WrenchSensor for SimSensor {
    fn poll(&mut self, sink: &mut dyn FnMut(&WrenchSample)) -> Result<usize, SensorError> {
        let mut ring = lock(&self.samples);
        let n = ring.samples.len();
        for s in ring.samples.drain(..) {
            sink(&s);
        }
        Ok(n)
    }
}
