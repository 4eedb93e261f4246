//! The simulated cell behind the emulators: the arm of `featherlift_cell::sim` plays the robot
//! the KUKA controller moves, and its F/T sensor feeds the Net F/T box, so the product talks the
//! real protocols to a physically simulated cell (loads, gravity, contact, virtual hand).
//!
//! ```text
//!  KukaEmulator ── RobotPlant::step(commanded A1..A6) ──▶ SimRobot: send_command → wait_state
//!                                                          (advances the simulation one cycle)
//!  NetFtEmulator ── WrenchSource::wrench_in_sensor ──▶ SimWrench: the sim's samples, in order,
//!                                                          each when its time has come
//! ```
//! The controller computes a cycle's motion, and with it the cycle's force/torque samples, as soon
//! as the reply arrives; the box sends each sample when the wall clock reaches its time in that
//! cycle (the newest sample the cell reads with a state is then from the end of the cycle, as
//! from a real box, not from wherever the two emulators' free-running clocks have drifted).
//! In lockstep ([`crate::lockstep`]) the box sends every reading of a cycle as soon as the
//! cycle is stepped ([`WrenchSource::next_reading`]), and the controller's next `<Rob>` follows.
//! The simulation runs as fast as possible ([`Pacing::AsFastAsPossible`]); the emulated
//! controller's cycle is the clock. Keep the [`SimControl`] to move the virtual hand.

use crate::kuka::RobotPlant;
use crate::netft::WrenchSource;
use featherlift_cell::driver::{LinkError, RobotCommand, RobotLink, WrenchSensor};
use featherlift_cell::drivers::rsi::AxisMapping;
use featherlift_cell::sim::{
    Pacing, SimCell, SimConfig, SimControl, SimError, SimLink, SimSensor, SimTruth,
};
use featherlift_core::Wrench;
use featherlift_core::frames::KukaFrame;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The arm of a simulated cell, in KUKA units at its edge.
#[derive(Debug)]
pub struct SimRobot {
    link: SimLink,
    mapping: AxisMapping,
    setpoint_deg: [f64; 6],
    measured_deg: [f64; 6],
}

/// The F/T sensor of a simulated cell, sample by sample.
#[derive(Debug)]
pub struct SimWrench {
    sensor: SimSensor,
    /// (simulated time ns, reading), oldest first.
    queue: VecDeque<(u64, Wrench)>,
    last: Wrench,
    /// When the newest cycle's samples arrived, and the simulated time its cycle began.
    anchor: Option<(Instant, u64)>,
    /// The robot cycle, ns.
    cycle_ns: u64,
}

/// How far the oldest reading the emulated box still holds may lag the newest one the
/// simulation produced, ns: one robot cycle.
const MAX_BACKLOG_NS: u64 = 4_000_000;

/// Why the simulated cell could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SimPlantError {
    /// The simulation refused its config.
    #[error("simulated cell: {0}")]
    Sim(#[from] SimError),
    /// The simulated link did not deliver its first state.
    #[error("simulated cell: {0}")]
    Link(#[from] LinkError),
}

/// Builds a simulated cell (paced by the emulators) and splits it into the two emulator
/// backends and its control handle.
pub fn sim_backends(
    mut config: SimConfig,
    seed: u64,
) -> Result<(SimRobot, SimWrench, SimControl), SimPlantError> {
    config.pacing = Pacing::AsFastAsPossible;
    let cycle_ns = u64::try_from(config.cycle.as_nanos()).unwrap_or(u64::MAX);
    let parts = SimCell::new(config, seed)?;
    let mapping = AxisMapping::from_model(parts.link.model());
    let mut link = parts.link;
    let first = link.wait_state(Duration::from_secs(1))?;
    let setpoint_deg = mapping.kuka_deg_from_model_rad(&first.joints_rad);
    let robot = SimRobot {
        link,
        mapping,
        setpoint_deg,
        measured_deg: setpoint_deg,
    };
    let wrench = SimWrench {
        sensor: parts.sensor,
        queue: VecDeque::with_capacity(64),
        last: Wrench::ZERO,
        anchor: None,
        cycle_ns,
    };
    Ok((robot, wrench, parts.control))
}

impl SimRobot {
    /// The simulation's ground truth at the end of the last step (contact, hand and fastening
    /// forces, poses), read on the emulator's thread without the control handle's lock.
    pub fn truth(&self) -> &SimTruth {
        self.link.truth()
    }
}

impl RobotPlant for SimRobot {
    fn setpoint_axes_deg(&self) -> [f64; 6] {
        self.setpoint_deg
    }

    fn step(&mut self, commanded_axes_deg: &[f64; 6], _dt_s: f64) -> [f64; 6] {
        let target = self.mapping.model_rad_from_kuka_deg(commanded_axes_deg);
        // One answer per state, then the next cycle; on a simulation error the arm stays put.
        if self
            .link
            .send_command(&RobotCommand::JointTarget(target))
            .is_ok()
            && let Ok(state) = self.link.wait_state(Duration::from_secs(1))
        {
            self.measured_deg = self.mapping.kuka_deg_from_model_rad(&state.joints_rad);
        }
        self.measured_deg
    }

    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame> {
        Some(crate::kuka::plant::kuka_pose(
            self.link.model(),
            &self.mapping,
            axes_deg,
        ))
    }

    fn axes_of(&self, pose: &KukaFrame, near_deg: &[f64; 6]) -> Option<[f64; 6]> {
        crate::kuka::plant::kuka_axes(self.link.model(), &self.mapping, pose, near_deg)
    }
}

impl WrenchSource for SimWrench {
    fn next_reading(&mut self) -> Option<Wrench> {
        let queue = &mut self.queue;
        let _ = self.sensor.poll(&mut |s| {
            if queue.len() == queue.capacity() {
                queue.pop_front();
            }
            queue.push_back((s.timestamp_ns, s.wrench_in_sensor));
        });
        let (_, reading) = self.queue.pop_front()?;
        self.last = reading;
        Some(reading)
    }

    fn wrench_in_sensor(&mut self, _t_s: f64) -> Wrench {
        // Take every sample the simulation produced since the last record. A new cycle's samples
        // restart the clock: its first sample is due now, the rest as the wall clock reaches
        // their time; the newest due sample is sent (repeated or skipped as the box's rate and
        // the robot's cycle drift apart). A backlog beyond one robot cycle is dropped.
        let queue = &mut self.queue;
        let newest_before = queue.back().map(|&(t, _)| t);
        let _ = self.sensor.poll(&mut |s| {
            if queue.len() == queue.capacity() {
                queue.pop_front();
            }
            queue.push_back((s.timestamp_ns, s.wrench_in_sensor));
        });
        let now = Instant::now();
        if let Some(&(newest_ns, _)) = queue.back()
            && Some(newest_ns) != newest_before
        {
            self.anchor = Some((now, newest_ns.saturating_sub(self.cycle_ns)));
            while queue
                .front()
                .is_some_and(|&(t, _)| newest_ns.saturating_sub(t) > MAX_BACKLOG_NS)
            {
                queue.pop_front();
            }
        }
        let due_ns = self.anchor.map_or(u64::MAX, |(at, start_ns)| {
            let elapsed = u64::try_from(now.duration_since(at).as_nanos()).unwrap_or(u64::MAX);
            start_ns.saturating_add(elapsed)
        });
        while let Some(&(t, w)) = self.queue.front() {
            if t > due_ns && self.queue.len() < self.queue.capacity() {
                break;
            }
            self.last = w;
            self.queue.pop_front();
        }
        self.last
    }
}
