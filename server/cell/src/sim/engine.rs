//! The physics of one simulated cell, stepped at the sensor rate (7 kHz): per sample the axes
//! advance ([`super::arm`]), forward kinematics places sensor and loads, the structure
//! ([`super::world`]) and the virtual hand push on the part, and the sensor reads the balance of
//! forces on everything it carries (gravity + contact + fastening + hand − inertia), through its
//! electronics ([`super::ft`]). Deterministic for a seed; no allocation in a cycle.

use super::arm::ArmAxes;
use super::config::SimConfig;
use super::control::{HandAction, Requests, SimTruth};
use super::ft::{FtElectronics, SampleDelay};
use super::load::MountedLoad;
use super::world::{StructureForces, World};
use super::{dynamics, hand};
use crate::driver::{RobotCommand, WrenchSample};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::{Kinematics, Wrench};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const FIXTURE: usize = 0;
const PAYLOAD: usize = 1;

#[derive(Debug)]
pub(crate) struct Engine {
    model: RobotModel,
    arm: ArmAxes,
    ft: FtElectronics,
    ft_latency: SampleDelay,
    world: Option<World>,
    flange_from_sensor: Isometry3<f64>,
    gravity: Vector3<f64>,
    loads: [Option<MountedLoad>; 2],
    payload_on_arm: bool,
    /// The payload's pose while the structure holds it (released from the fixture).
    payload_parked: Option<Isometry3<f64>>,
    hand: HandAction,
    hand_until_ns: Option<u64>,
    rng: ChaCha8Rng,
    sample_rate_hz: f64,
    cycle_ns: u64,
    time_ns: u64,
    samples_done: u64,
    cycle: u64,
    ft_sequence: u32,
    /// Sensor poses at the last three samples (oldest first), for velocities and accelerations.
    sensor_history: [Isometry3<f64>; 3],
    payload_before: Isometry3<f64>,
    structure_present: bool,
    /// Bumped whenever loads are mounted, moved or removed.
    load_generation: u64,
    stopped: bool,
    clamped_targets: u64,
    truth: SimTruth,
}

/// The sensor's latency in samples: whole robot cycles at the sample rate.
fn latency_samples(config: &SimConfig) -> usize {
    let per_cycle = config.sensor.sample_rate_hz * config.cycle.as_secs_f64();
    (f64::from(config.sensor.latency_cycles) * per_cycle).round() as usize
}

impl Engine {
    pub fn new(config: &SimConfig, seed: u64) -> Self {
        let arm = ArmAxes::new(
            &config.robot,
            config.initial_joints_rad,
            config.servo,
            config.cycle.as_secs_f64(),
        );
        let max_points = [&config.fixture, &config.payload]
            .iter()
            .filter_map(|l| l.as_ref().map(|m| m.load.contact_points_in_load_m.len()))
            .max()
            .unwrap_or(0);
        let mut world = config.structure.clone().map(|s| World::new(s, max_points));
        if let Some(w) = world.as_mut() {
            w.reset_for(config.payload.as_ref().map(|m| &m.load));
        }
        let base_from_sensor = config.robot.base_from_flange(&arm.q) * config.flange_from_sensor;
        let mut engine = Self {
            model: config.robot.clone(),
            arm,
            ft: FtElectronics::new(config.sensor.clone()),
            ft_latency: SampleDelay::new(latency_samples(config)),
            world,
            flange_from_sensor: config.flange_from_sensor,
            gravity: config.gravity_in_base_m_per_s2,
            loads: [config.fixture.clone(), config.payload.clone()],
            payload_on_arm: config.payload.is_some(),
            payload_parked: None,
            hand: HandAction::LetGo,
            hand_until_ns: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
            sample_rate_hz: config.sensor.sample_rate_hz,
            cycle_ns: config.cycle.as_nanos() as u64,
            time_ns: 0,
            samples_done: 0,
            cycle: 0,
            ft_sequence: 0,
            sensor_history: [base_from_sensor; 3],
            payload_before: Isometry3::identity(),
            structure_present: true,
            load_generation: 0,
            stopped: false,
            clamped_targets: 0,
            truth: SimTruth::default(),
        };
        engine.payload_before = engine.payload_pose().unwrap_or_else(Isometry3::identity);
        // Publish a truth for time 0 without advancing.
        engine.evaluate(&base_from_sensor, 1.0 / engine.sample_rate_hz);
        engine
    }

    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    pub fn truth(&self) -> &SimTruth {
        &self.truth
    }

    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    pub fn joints(&self) -> ([f64; 6], [f64; 6]) {
        (self.arm.q, self.arm.target)
    }

    /// Applies a robot command (valid until the next one).
    pub fn command(&mut self, command: &RobotCommand) {
        match command {
            RobotCommand::Hold => {}
            RobotCommand::Stop => {
                self.stopped = true;
                self.arm.hold();
            }
            RobotCommand::JointTarget(target) => {
                if self.stopped {
                    return;
                }
                if !target.iter().all(|v| v.is_finite()) {
                    self.clamped_targets += 1;
                    return;
                }
                if self.arm.set_target(target) {
                    self.clamped_targets += 1;
                }
            }
        }
    }

    /// The loads in the cell `[fixture, payload]`.
    pub fn loads(&self) -> &[Option<MountedLoad>; 2] {
        &self.loads
    }

    /// Takes the control requests (called once per cycle, under the control lock). Returns true
    /// when the loads changed.
    pub fn take_requests(&mut self, r: &mut Requests) -> bool {
        let loads_before = self.load_generation;
        if let Some((action, duration)) = r.hand.take() {
            self.hand = action;
            self.hand_until_ns = duration.map(|d| self.time_ns.saturating_add(d.as_nanos() as u64));
        }
        self.take_load_requests(r);
        self.take_structure_requests(r);
        if std::mem::take(&mut r.resume) {
            self.stopped = false;
        }
        if let Some(per_s) = r.offset_creep.take() {
            self.ft.set_creep(per_s);
        }
        self.load_generation != loads_before
    }

    /// Mounting, unmounting, releasing, gripping and fastening the loads.
    fn take_load_requests(&mut self, r: &mut Requests) {
        for slot in [FIXTURE, PAYLOAD] {
            if let Some(load) = r.mount[slot].take() {
                self.loads[slot] = Some(load);
                self.load_generation += 1;
                if slot == PAYLOAD {
                    self.payload_on_arm = true;
                    self.payload_parked = None;
                    self.reset_world();
                }
            } else if std::mem::take(&mut r.unmount[slot]) {
                self.loads[slot] = None;
                self.load_generation += 1;
                if slot == PAYLOAD {
                    self.payload_parked = None;
                    self.reset_world();
                }
            }
        }
        if std::mem::take(&mut r.release_payload) && self.payload_on_arm {
            let pose_on_arm = self.payload_pose();
            self.payload_on_arm = false;
            if self.world.as_ref().is_some_and(World::fastened) {
                self.payload_parked = pose_on_arm;
            } else {
                self.loads[PAYLOAD] = None;
                self.reset_world();
            }
        }
        if std::mem::take(&mut r.grip_payload)
            && let (Some(parked), Some(payload)) =
                (self.payload_parked, self.loads[PAYLOAD].as_mut())
        {
            payload.sensor_from_load = self.sensor_history[2].inverse() * parked;
            self.payload_parked = None;
            self.payload_on_arm = true;
            self.payload_before = parked;
            self.load_generation += 1;
        }
        if let Some(fasten) = r.fasten.take() {
            let pose = if fasten && self.truth.seated {
                self.payload_pose()
            } else {
                None
            };
            if let Some(w) = self.world.as_mut() {
                w.fasten(pose);
            }
            if !fasten && self.payload_parked.is_some() {
                // Nothing holds the part any more: it is taken out of the cell.
                self.payload_parked = None;
                self.loads[PAYLOAD] = None;
                self.reset_world();
            }
        }
    }

    /// Replacing, removing or bringing back the structure.
    fn take_structure_requests(&mut self, r: &mut Requests) {
        if let Some(structure) = r.structure.take()
            && !self.world.as_ref().is_some_and(World::fastened)
        {
            let points = self.loads.iter().flatten();
            let max_points = points.map(|m| m.load.contact_points_in_load_m.len()).max();
            self.world = Some(World::new(structure, max_points.unwrap_or(0)));
            self.reset_world();
        }
        if let Some(present) = r.structure_present.take()
            && present != self.structure_present
            && (present || !self.world.as_ref().is_some_and(World::fastened))
        {
            self.structure_present = present;
            self.reset_world();
        }
    }

    fn reset_world(&mut self) {
        self.load_generation += 1;
        let payload = self.loads[PAYLOAD].as_ref().map(|m| &m.load);
        if let Some(w) = self.world.as_mut() {
            w.reset_for(payload);
        }
        self.payload_before = self.payload_pose().unwrap_or_else(Isometry3::identity);
    }

    /// Where the payload is: on the arm, parked on the structure, or nowhere.
    fn payload_pose(&self) -> Option<Isometry3<f64>> {
        let payload = self.loads[PAYLOAD].as_ref()?;
        if self.payload_on_arm {
            Some(self.sensor_history[2] * payload.sensor_from_load)
        } else {
            self.payload_parked
        }
    }

    /// Advances one robot cycle, appending its sensor samples to `out`.
    pub fn step_cycle(&mut self, out: &mut Vec<WrenchSample>) {
        let end_ns = self.time_ns + self.cycle_ns;
        let total_samples = ((end_ns as f64) * 1e-9 * self.sample_rate_hz + 1e-9).floor() as u64;
        let dt = 1.0 / self.sample_rate_hz;
        let mut saturated = false;
        while self.samples_done < total_samples {
            self.samples_done += 1;
            let t_ns = ((self.samples_done as f64) * 1e9 / self.sample_rate_hz).round() as u64;
            saturated |= self.step_sample(dt, t_ns, out);
        }
        self.ft.drift(self.cycle_ns as f64 * 1e-9, &mut self.rng);
        self.time_ns = end_ns;
        self.cycle += 1;
        self.truth.saturated = saturated;
        self.truth.time_ns = self.time_ns;
        self.truth.cycle = self.cycle;
    }

    /// One sensor sample: returns true when the sensor saturated.
    fn step_sample(&mut self, dt: f64, t_ns: u64, out: &mut Vec<WrenchSample>) -> bool {
        if self.hand_until_ns.is_some_and(|until| t_ns >= until) {
            self.hand = HandAction::LetGo;
            self.hand_until_ns = None;
        }
        self.arm.step(dt);
        let base_from_sensor = self.model.base_from_flange(&self.arm.q) * self.flange_from_sensor;
        self.sensor_history = [
            self.sensor_history[1],
            self.sensor_history[2],
            base_from_sensor,
        ];
        let true_in_sensor = self.evaluate(&base_from_sensor, dt);
        let measured = self.ft.read(&true_in_sensor, &mut self.rng);
        let (reading, status) = self.ft_latency.pass(measured);
        let saturated_now = measured.1 != 0;
        self.ft_sequence = self.ft_sequence.wrapping_add(1);
        out.push(WrenchSample {
            sequence: self.ft_sequence,
            timestamp_ns: t_ns,
            wrench_in_sensor: reading,
            status,
        });
        saturated_now
    }

    /// The true wrench the sensor carries at `base_from_sensor` (sensor frame); records the truth.
    fn evaluate(&mut self, base_from_sensor: &Isometry3<f64>, dt: f64) -> Wrench {
        let forces = self.structure_forces(base_from_sensor, dt);
        let hand = self.hand_wrench();
        let (gravity, inertia) = self.gravity_and_inertia(dt);
        let on_arm_external = if self.payload_on_arm {
            forces.contact_in_base + forces.fastening_in_base + hand
        } else {
            hand
        };
        let true_in_base = gravity + on_arm_external - inertia;
        let true_in_sensor = true_in_base.transformed(&base_from_sensor.inverse());
        self.truth.true_wrench_in_sensor = true_in_sensor;
        self.record(&forces, hand, gravity);
        true_in_sensor
    }

    fn structure_forces(&mut self, base_from_sensor: &Isometry3<f64>, dt: f64) -> StructureForces {
        let Some(payload) = self.loads[PAYLOAD].as_ref() else {
            return StructureForces::default();
        };
        if !self.payload_on_arm {
            return StructureForces {
                pins_engaged: true,
                in_contact: true,
                seated: true,
                ..StructureForces::default()
            };
        }
        let now = base_from_sensor * payload.sensor_from_load;
        let before = std::mem::replace(&mut self.payload_before, now);
        match self.world.as_mut() {
            Some(world) if self.structure_present => world.forces(&payload.load, &now, &before, dt),
            _ => StructureForces::default(),
        }
    }

    /// The loads the hand can hold: the payload on the arm, else the fixture.
    fn hand_load(&self) -> Option<&MountedLoad> {
        if self.payload_on_arm {
            self.loads[PAYLOAD].as_ref()
        } else {
            self.loads[FIXTURE].as_ref()
        }
    }

    fn hand_wrench(&self) -> Wrench {
        match self.hand_load() {
            Some(load) => hand::hand_wrench(
                &self.hand,
                &(self.sensor_history[2] * load.sensor_from_load),
            ),
            None => Wrench::ZERO,
        }
    }

    /// Gravity and inertial wrench of the loads on the arm (base frame, about the base origin).
    fn gravity_and_inertia(&self, dt: f64) -> (Wrench, Wrench) {
        let motion = dynamics::SensorMotion::from_poses(&self.sensor_history, dt);
        let mut gravity = Wrench::ZERO;
        let mut inertia = Wrench::ZERO;
        for (slot, mounted) in self.loads.iter().enumerate() {
            let Some(m) = mounted else { continue };
            if slot == PAYLOAD && !self.payload_on_arm {
                continue;
            }
            let (g, i) = dynamics::load_gravity_and_inertia(&motion, m, &self.gravity);
            gravity = gravity + g;
            inertia = inertia + i;
        }
        (gravity, inertia)
    }

    fn record(&mut self, forces: &StructureForces, hand: Wrench, gravity_in_base: Wrench) {
        let base_from_sensor = self.sensor_history[2];
        let g = self.gravity.norm();
        let down = if g > 0.0 {
            self.gravity / g
        } else {
            Vector3::zeros()
        };
        let base_from_payload = self.payload_pose();
        let t = &mut self.truth;
        t.base_from_payload = base_from_payload;
        t.joints_rad = self.arm.q;
        t.joint_velocities_rad_per_s = self.arm.qd;
        t.target_joints_rad = self.arm.target;
        t.base_from_flange = base_from_sensor * self.flange_from_sensor.inverse();
        t.base_from_sensor = base_from_sensor;
        t.sensor_offset = self.ft.offset();
        t.gravity_in_sensor = gravity_in_base.transformed(&base_from_sensor.inverse());
        t.contact_on_part_in_base = forces.contact_in_base;
        t.fastening_on_part_in_base = forces.fastening_in_base;
        t.hand_on_part_in_base = hand;
        t.total_weight_n = self
            .loads
            .iter()
            .flatten()
            .map(|m| m.load.mass_kg)
            .sum::<f64>()
            * g;
        t.weight_carried_by_arm_n =
            (base_from_sensor.rotation * t.true_wrench_in_sensor.force).dot(&down);
        let parked_weight = match (&self.loads[PAYLOAD], self.payload_on_arm) {
            (Some(m), false) => m.load.mass_kg * g,
            _ => 0.0,
        };
        t.weight_carried_by_structure_n =
            -(forces.contact_in_base.force + forces.fastening_in_base.force).dot(&down)
                + parked_weight;
        t.weight_carried_by_hand_n = -hand.force.dot(&down);
        t.payload_on_arm = self.payload_on_arm && self.loads[PAYLOAD].is_some();
        t.fastened = self.world.as_ref().is_some_and(World::fastened);
        t.structure_present = self.structure_present && self.world.is_some();
        t.pins_engaged = forces.pins_engaged;
        t.seated = forces.seated;
        t.in_contact = forces.in_contact;
        t.stopped = self.stopped;
        t.clamped_targets = self.clamped_targets;
    }
}
