//! Shared rigs of the cell-thread tests.
//!
//! - [`SimRig`]: the simulated cell (the product's ground truth) driven by a [`CellLoop`] on the
//!   test's own thread, as fast as the simulation runs.
//! - [`ScriptedRig`]: a robot link and a sensor whose every datagram the test decides (gaps,
//!   timeouts, late, unhealthy or non-finite samples), for the model-based supervisor test. The
//!   scripted robot follows each joint target exactly.

#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use featherlift_cell::control::{
    CellCommand, CellConfig, CellHandle, CellLoop, CellSnapshot, CommandAck, CycleOutcome, Refusal,
};
use featherlift_cell::driver::{
    LinkError, RobotCommand, RobotLink, RobotState, SensorError, WrenchSample, WrenchSensor,
};
use featherlift_cell::sim::{
    SimCell, SimConfig, SimControl, SimParts, load_load_spec, load_robot_model,
};
use featherlift_core::kinematics::RobotModel;

/// The declaration of a simulated load: library id `id`, the load's own mass.
pub fn declared(
    load: &Option<featherlift_cell::sim::MountedLoad>,
    id: u32,
) -> Option<featherlift_cell::control::DeclaredLoad> {
    load.as_ref()
        .map(|l| featherlift_cell::control::DeclaredLoad {
            id,
            mass_kg: l.load.mass_kg,
        })
}
use featherlift_core::{JointPositions, Wrench};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The repository's config folder.
pub fn config_path(relative: &str) -> String {
    format!("{}/../../config/{relative}", env!("CARGO_MANIFEST_DIR"))
}

/// The KR 300 R2500 ultra from its description file.
pub fn kr300() -> RobotModel {
    load_robot_model(config_path("robots/kr300_r2500_ultra.toml")).expect("robot description loads")
}

/// The cell configuration matching a simulated cell (same sensor mounting, tool at the sensor).
pub fn cell_config_for(sim: &SimConfig) -> CellConfig {
    let mut config = CellConfig::for_model("test-cell", Arc::new(sim.robot.clone()));
    config.flange_from_sensor = sim.flange_from_sensor;
    config.realtime_priority = None;
    config.lock_memory = false;
    config.timing.robot_wait_ms = 50;
    config
}

/// Answers a command by running cycles until the cell has taken it.
pub fn send(
    cell: &mut CellLoop,
    handle: &CellHandle,
    command: CellCommand,
) -> Result<CommandAck, Refusal> {
    let pending = handle.submit(command)?;
    for _ in 0..10 {
        cell.cycle();
        if let Some(answer) = pending.try_answer() {
            return answer;
        }
    }
    panic!("the cell did not answer within 10 cycles");
}

/// A simulated cell run by a `CellLoop` on the test thread.
pub struct SimRig {
    pub cell: CellLoop,
    pub handle: CellHandle,
    pub sim: SimControl,
    pub config: SimConfig,
}

impl SimRig {
    /// The paper's cell with the fixture frame and `payload` (a file under config/loads/), the
    /// structure `standoff_m` below the part, noise as configured in `sim`.
    pub fn new(payload: Option<&str>, standoff_m: f64, noiseless: bool, seed: u64) -> SimRig {
        Self::with_rate(payload, standoff_m, noiseless, seed, 2000.0)
    }

    /// As [`SimRig::new`] with the sensor at `sample_rate_hz` (the Omega191 streams 7000 Hz).
    pub fn with_rate(
        payload: Option<&str>,
        standoff_m: f64,
        noiseless: bool,
        seed: u64,
        sample_rate_hz: f64,
    ) -> SimRig {
        Self::adjusted(
            payload,
            standoff_m,
            noiseless,
            seed,
            sample_rate_hz,
            fast_settings,
        )
    }

    /// As [`SimRig::with_rate`], the cell configuration adjusted by `adjust` instead of
    /// [`fast_settings`].
    pub fn adjusted(
        payload: Option<&str>,
        standoff_m: f64,
        noiseless: bool,
        seed: u64,
        sample_rate_hz: f64,
        adjust: impl FnOnce(&mut CellConfig),
    ) -> SimRig {
        let fixture =
            load_load_spec(config_path("loads/fixture_frame.toml")).expect("fixture loads");
        let payload = payload
            .map(|p| load_load_spec(config_path(&format!("loads/{p}"))).expect("payload loads"));
        let mut sim = SimConfig::new(kr300(), Some(fixture), payload, standoff_m);
        if noiseless {
            sim.sensor = sim.sensor.noiseless();
        }
        // The tests use 2 kHz instead of 7 kHz to keep the debug-build suite fast; every cycle
        // still gets eight fresh samples, as the freshness rules need.
        sim.sensor.sample_rate_hz = sample_rate_hz;
        Self::from_sim(sim, seed, adjust)
    }

    /// A rig from any simulated cell, with a chance to adjust the cell configuration.
    pub fn from_sim(sim: SimConfig, seed: u64, adjust: impl FnOnce(&mut CellConfig)) -> SimRig {
        let mut config = cell_config_for(&sim);
        adjust(&mut config);
        let SimParts {
            link,
            sensor,
            control,
            ..
        } = SimCell::new(sim.clone(), seed).expect("sim builds");
        let (cell, handle) =
            CellLoop::new(Box::new(link), Box::new(sensor), config).expect("cell builds");
        SimRig {
            cell,
            handle,
            sim: control,
            config: sim,
        }
    }

    /// Runs `n` cycles.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            assert_eq!(self.cell.cycle(), CycleOutcome::Answered);
        }
    }

    /// Sends a command (and keeps the enabling alive meanwhile if `holder` is given).
    pub fn send(&mut self, command: CellCommand) -> Result<CommandAck, Refusal> {
        send(&mut self.cell, &self.handle.clone(), command)
    }

    /// Runs cycles while sending the enabling heartbeat every 25 cycles (100 ms), until `done`
    /// says so or `max_cycles` passed; returns the cycles run.
    pub fn run_enabled(
        &mut self,
        holder: u64,
        max_cycles: usize,
        mut done: impl FnMut(&CellSnapshot) -> bool,
    ) -> usize {
        for i in 0..max_cycles {
            if i % 25 == 0 {
                let _ = self
                    .handle
                    .submit(CellCommand::EnablingHeartbeat { holder_id: holder });
            }
            self.cell.cycle();
            if done(&self.handle.snapshot()) {
                return i + 1;
            }
        }
        max_cycles
    }

    pub fn snapshot(&self) -> CellSnapshot {
        self.handle.snapshot()
    }

    /// The joint target the simulated arm was last given.
    pub fn cell_last_command(&self) -> Option<RobotCommand> {
        Some(RobotCommand::JointTarget(
            self.sim.truth().target_joints_rad,
        ))
    }
}

/// Quicker automatic motion and settling than the product's defaults (still reduced speed).
pub fn fast_settings(c: &mut CellConfig) {
    c.supervision.automatic_speed_scale = 0.5;
    c.supervision.calibration_settle_s = 0.3;
    c.supervision.averaging_s = 0.3;
}

/// What the scripted robot does next.
#[derive(Debug, Default)]
pub struct RobotScript {
    pub now_ns: u64,
    pub cycle_ns: u64,
    pub sequence: u64,
    pub joints: JointPositions,
    /// Skip this many cycles before the next state (an RSI gap).
    pub skip_cycles: u32,
    /// The next wait times out instead of delivering a state.
    pub time_out: bool,
    /// How long a timed-out wait lasted, ms.
    pub wait_ms: u64,
    pub last_command: Option<RobotCommand>,
    /// The robot's late-reply count, if it reports one (RSI `Delay`).
    pub late_reply_count: Option<u64>,
    /// The next this many replies arrive late: the robot drops them (HOLDON: it keeps the
    /// last on-time target) and counts each in `late_reply_count`.
    pub late_replies: u32,
    /// The flange pose the robot reports (RSI RIst, converted to the model's frame), if any.
    pub reported_pose: Option<nalgebra::Isometry3<f64>>,
}

/// A robot link following a [`RobotScript`].
pub struct ScriptedLink {
    pub script: Arc<Mutex<RobotScript>>,
}

impl RobotLink for ScriptedLink {
    fn wait_state(&mut self, _timeout: Duration) -> Result<RobotState, LinkError> {
        let mut s = self.script.lock().expect("script lock");
        if s.time_out {
            s.time_out = false;
            s.now_ns += s.wait_ms * 1_000_000;
            return Err(LinkError::Timeout {
                waited_ms: s.wait_ms,
            });
        }
        s.now_ns += s.cycle_ns * (1 + u64::from(s.skip_cycles));
        s.skip_cycles = 0;
        s.sequence += 1;
        Ok(RobotState {
            sequence: s.sequence,
            timestamp_ns: s.now_ns,
            joints_rad: s.joints,
            setpoint_joints_rad: None,
            base_from_flange: s.reported_pose,
            late_reply_count: s.late_reply_count,
        })
    }

    fn send_command(&mut self, command: &RobotCommand) -> Result<(), LinkError> {
        let mut s = self.script.lock().expect("script lock");
        if s.late_replies > 0 {
            s.late_replies -= 1;
            s.late_reply_count = s.late_reply_count.map(|n| n + 1);
            s.last_command = Some(*command);
            return Ok(());
        }
        if let RobotCommand::JointTarget(q) = command {
            s.joints = *q;
        }
        s.last_command = Some(*command);
        Ok(())
    }

    fn cycle(&self) -> Duration {
        Duration::from_millis(4)
    }
}

/// Samples the scripted sensor hands over at the next poll (fixed capacity: no allocation).
#[derive(Debug, Default)]
pub struct SensorScript {
    pub queue: [Option<WrenchSample>; 4],
    pub sequence: u32,
    /// Each poll takes at least this long (a slow receive path: makes the cycle late).
    pub poll_delay: Duration,
}

impl SensorScript {
    /// Queues a sample taken `age_ns` before `now_ns`.
    pub fn push(&mut self, now_ns: u64, age_ns: u64, wrench: Wrench, status: u32) {
        self.sequence = self.sequence.wrapping_add(1);
        let sample = WrenchSample {
            sequence: self.sequence,
            timestamp_ns: now_ns.saturating_sub(age_ns),
            wrench_in_sensor: wrench,
            status,
        };
        if let Some(slot) = self.queue.iter_mut().find(|s| s.is_none()) {
            *slot = Some(sample);
        }
    }
}

/// A sensor handing over what its [`SensorScript`] holds.
pub struct ScriptedSensor {
    pub script: Arc<Mutex<SensorScript>>,
}

impl WrenchSensor for ScriptedSensor {
    fn poll(&mut self, sink: &mut dyn FnMut(&WrenchSample)) -> Result<usize, SensorError> {
        let delay = self.script.lock().expect("script lock").poll_delay;
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
        let mut s = self.script.lock().expect("script lock");
        let mut n = 0;
        for slot in s.queue.iter_mut() {
            if let Some(sample) = slot.take() {
                sink(&sample);
                n += 1;
            }
        }
        Ok(n)
    }
}

/// A cell on the scripted robot and sensor.
pub struct ScriptedRig {
    pub cell: CellLoop,
    pub handle: CellHandle,
    pub robot: Arc<Mutex<RobotScript>>,
    pub sensor: Arc<Mutex<SensorScript>>,
    pub model: Arc<RobotModel>,
    /// The sensor frame in the flange frame and gravity's direction, as the cell is configured.
    pub flange_from_sensor: nalgebra::Isometry3<f64>,
    pub down_in_base: nalgebra::Vector3<f64>,
}

impl ScriptedRig {
    pub fn new(start: JointPositions, adjust: impl FnOnce(&mut CellConfig)) -> ScriptedRig {
        let model = Arc::new(kr300());
        let mut config = CellConfig::for_model("scripted", model.clone());
        config.realtime_priority = None;
        config.lock_memory = false;
        config.timing.robot_wait_ms = 8;
        adjust(&mut config);
        let (flange_from_sensor, down_in_base) = (
            config.flange_from_sensor,
            config.gravity_direction_in_base.normalize(),
        );
        let robot = Arc::new(Mutex::new(RobotScript {
            cycle_ns: 4_000_000,
            joints: start,
            wait_ms: 8,
            now_ns: 1_000_000_000,
            ..RobotScript::default()
        }));
        let sensor = Arc::new(Mutex::new(SensorScript::default()));
        let link = ScriptedLink {
            script: robot.clone(),
        };
        let ft = ScriptedSensor {
            script: sensor.clone(),
        };
        let (cell, handle) =
            CellLoop::new(Box::new(link), Box::new(ft), config).expect("cell builds");
        ScriptedRig {
            cell,
            handle,
            robot,
            sensor,
            model,
            flange_from_sensor,
            down_in_base,
        }
    }

    /// What the sensor reads at the scripted joints carrying `mass_kg` (its gravity force alone,
    /// a zero offset).
    pub fn load_reading(&self, mass_kg: f64) -> Wrench {
        use featherlift_core::Kinematics;
        let joints = self.robot.lock().expect("script lock").joints;
        let base_from_sensor = self.model.base_from_flange(&joints) * self.flange_from_sensor;
        let down_in_sensor = base_from_sensor.rotation.inverse() * self.down_in_base;
        Wrench::new(
            down_in_sensor * mass_kg * featherlift_core::STANDARD_GRAVITY_M_PER_S2,
            nalgebra::Vector3::zeros(),
        )
    }

    /// The time the next state will carry, ns (if no gap is scripted).
    pub fn next_state_ns(&self) -> u64 {
        let r = self.robot.lock().expect("script lock");
        r.now_ns + r.cycle_ns * (1 + u64::from(r.skip_cycles))
    }
}

/// The enabling holder the scenario tests use.
pub const HOLDER: u64 = 7;

/// Planner poses for a calibration stage from the arm's current joints.
pub fn planned_poses(rig: &SimRig, n: usize) -> Vec<JointPositions> {
    poses_from(
        &rig.config,
        rig.snapshot().joints_rad.expect("connected"),
        n,
    )
}

/// The planner's `n` poses (30-40 deg tilts) for the cell `config` from the joints `start`, then
/// back to the start, so that the next step begins where the operator left it. Shared with the
/// emulator crate's over-the-wire tests.
pub fn poses_from(config: &SimConfig, start: JointPositions, n: usize) -> Vec<JointPositions> {
    use featherlift_core::planning::{CalibrationPlanner, PlannerSettings};
    let down = nalgebra::Unit::new_normalize(config.gravity_in_base_m_per_s2);
    let settings = PlannerSettings {
        min_tilt_deg: 30.0,
        max_tilt_deg: 40.0,
        tilt_steps: 2,
        ..PlannerSettings::default()
    };
    let planner = CalibrationPlanner::new(&config.robot, config.flange_from_sensor, down, settings)
        .expect("planner");
    let mut poses: Vec<JointPositions> = planner
        .propose(&start, n)
        .expect("poses")
        .into_iter()
        .map(|p| p.joints)
        .collect();
    poses.push(start);
    poses
}

/// Runs one calibration stage on the planner's poses under the enabling and returns the pending
/// fit (left waiting for the decision).
pub fn run_calibration(
    rig: &mut SimRig,
    stage: featherlift_cell::control::CalibrationStage,
    n: usize,
) -> featherlift_cell::control::CalibrationSummary {
    use featherlift_cell::control::{CalibrationPhase, CellMode};
    let poses = planned_poses(rig, n);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    rig.send(CellCommand::StartCalibration { stage, poses })
        .expect("calibration starts");
    let awaiting = |s: &featherlift_cell::control::CellSnapshot| {
        matches!(
            s.mode,
            CellMode::Calibrating {
                phase: CalibrationPhase::AwaitingDecision,
                ..
            }
        )
    };
    let mut cycles = rig.run_enabled(HOLDER, 60_000, |s| {
        s.pending_calibration.is_some()
            || awaiting(s)
            || matches!(s.mode, CellMode::Idle | CellMode::ProtectiveStop { .. })
    });
    // The fit runs on the cell's worker thread: wait for it on the wall clock, then take it in
    // one cycle, so the cycle it lands in (and every simulated cycle after) does not depend on
    // how fast the host computed it.
    for _ in 0..100 {
        if rig.snapshot().pending_calibration.is_some() || !awaiting(&rig.snapshot()) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        cycles += rig.run_enabled(HOLDER, 1, |_| true);
    }
    let s = rig.snapshot();
    assert!(
        matches!(
            s.mode,
            CellMode::Calibrating {
                phase: CalibrationPhase::AwaitingDecision,
                ..
            }
        ),
        "after {cycles} cycles: {:?}, failure {:?}",
        s.mode,
        s.calibration_failure
    );
    s.pending_calibration.expect("a pending fit")
}

/// A cell with the fixture calibrated and accepted, then the payload mounted, calibrated,
/// accepted and verified at rest: ready for guiding.
pub fn calibrated_rig(payload_file: &str, standoff_m: f64, seed: u64) -> SimRig {
    calibrate(SimRig::new(Some(payload_file), standoff_m, false, seed))
}

/// Calibrates fixture and payload of `rig` and verifies at rest (see [`calibrated_rig`]).
pub fn calibrate(mut rig: SimRig) -> SimRig {
    fit_payload(&mut rig);
    rig.send(CellCommand::AcceptCalibration)
        .expect("accept payload");
    rig.send(CellCommand::StartVerification)
        .expect("verification");
    rig.run_enabled(HOLDER, 2_000, |s| s.residual_at_rest_in_tool.is_some());
    rig
}

/// The part off, the fixture declared, calibrated and accepted; the part declared, clamped on
/// and its stage run: the part's fit pending the decision.
pub fn fit_payload(rig: &mut SimRig) -> featherlift_cell::control::CalibrationSummary {
    use featherlift_cell::control::CalibrationStage;
    use featherlift_cell::sim::LoadSlot;
    let payload = rig.config.payload.clone().expect("payload configured");
    rig.sim.unmount(LoadSlot::Payload);
    rig.run(5);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .expect("loads");
    run_calibration(rig, CalibrationStage::Fixture, 4);
    rig.send(CellCommand::AcceptCalibration)
        .expect("accept fixture");
    // Declare the payload before hanging it on: with the fixture-only model active, its weight
    // would read as a push far above Fmax (and trip the stop, as it should).
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: declared(&rig.config.payload, 2),
    })
    .expect("loads");
    rig.sim.mount(LoadSlot::Payload, payload);
    rig.run(5);
    run_calibration(rig, CalibrationStage::Payload, 4)
}

/// Declares the rotational inertia of the mounted fixture and payload (from their specs) so that
/// the inertial wrench of accelerating them is compensated.
pub fn declare_inertia(rig: &mut SimRig) {
    use featherlift_core::inertial::RigidBodyInertia;
    let body = |m: &featherlift_cell::sim::MountedLoad| {
        let rotation = m.sensor_from_load.rotation.to_rotation_matrix();
        RigidBodyInertia {
            mass_kg: m.load.mass_kg,
            com_in_sensor: (m.sensor_from_load * nalgebra::Point3::from(m.load.com_in_load_m))
                .coords,
            inertia_at_com_in_sensor: rotation.matrix()
                * m.load.inertia_about_com_kg_m2
                * rotation.matrix().transpose(),
        }
    };
    let mut total = RigidBodyInertia::none();
    for m in [&rig.config.fixture, &rig.config.payload]
        .into_iter()
        .flatten()
    {
        total = total.combined(&body(m));
    }
    rig.send(CellCommand::SetLoadInertia {
        inertia_at_com_in_sensor: total.inertia_at_com_in_sensor,
    })
    .expect("inertia");
}

/// Takes the enabling and starts guiding in `sub_mode` at full speed scale.
pub fn start_guiding(rig: &mut SimRig, sub_mode: featherlift_cell::control::GuidingSubMode) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    rig.send(CellCommand::StartGuiding {
        sub_mode,
        speed_scale: 1.0,
    })
    .expect("guiding starts");
}

/// The point of the payload (load frame) that sits at the tool origin (the sensor origin here).
/// Takes the enabling and starts guiding along the insertion axis straight down (gravity, in
/// tool axes), at full speed scale: the pin-locating mode of the unload scenarios.
pub fn start_insertion_down(rig: &mut SimRig) {
    let tool = rig.snapshot().base_from_tool.expect("a measured tool pose");
    let axis_in_tool = tool.rotation.inverse() * -nalgebra::Vector3::z();
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    rig.send(CellCommand::StartGuiding {
        sub_mode: featherlift_cell::control::GuidingSubMode::Insertion { axis_in_tool },
        speed_scale: 1.0,
    })
    .expect("guiding starts");
}

pub fn tool_origin_in_payload(rig: &SimRig) -> nalgebra::Vector3<f64> {
    let payload = rig.config.payload.as_ref().expect("payload");
    payload.sensor_from_load.inverse().translation.vector
}

/// The 100 kg cabin panel on its fixture (~140 kg on the sensor) on the KR 300, F/T at 2 kHz,
/// calibrated, its rotational inertia declared, the structure out of the way: the rig of the
/// guiding tests with the panel. `sim_adjust` tunes the simulation, `adjust` the cell.
pub fn panel_rig(
    seed: u64,
    sim_adjust: impl FnOnce(&mut SimConfig),
    adjust: impl FnOnce(&mut CellConfig),
) -> SimRig {
    let fixture = load_load_spec(config_path("loads/fixture_frame.toml")).unwrap();
    let payload = load_load_spec(config_path("loads/cabin_panel_100kg.toml")).unwrap();
    let mut sim = SimConfig::new(kr300(), Some(fixture), Some(payload), 2.0);
    sim.sensor.sample_rate_hz = 2000.0;
    sim_adjust(&mut sim);
    let rig = SimRig::from_sim(sim, seed, adjust);
    let mut rig = calibrate(rig);
    declare_inertia(&mut rig);
    rig.sim.set_structure_present(false).unwrap();
    rig
}

/// The hand pushes `force_in_base_n` (base frame) at the tool origin, with no torque, for 60 s.
pub fn push_at_tool(rig: &SimRig, force_in_base_n: nalgebra::Vector3<f64>) {
    let action = featherlift_cell::sim::HandAction::Wrench {
        point_in_load_m: tool_origin_in_payload(rig),
        force_in_base_n,
        torque_in_base_n_m: nalgebra::Vector3::zeros(),
    };
    rig.sim
        .set_hand(action, Some(Duration::from_secs(60)))
        .unwrap();
}

/// The commanded TCP speed, m/s.
pub fn speed(s: &CellSnapshot) -> f64 {
    s.commanded_twist_in_base.linear.norm()
}

/// The external force on the tool, N (0 before the first estimate).
pub fn external_n(s: &CellSnapshot) -> f64 {
    s.external_wrench_in_tool.map_or(0.0, |w| w.force.norm())
}
