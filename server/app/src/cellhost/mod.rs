//! Builds and starts the cell from the configuration: the simulated cell or the real drivers,
//! the robot model, the cell thread.
//!
//! ```text
//!   Config ─▶ robot model (config/robots/*.toml) ─┬─ sim:  SimCell::new ─▶ SimLink, SimSensor, SimControl
//!                                                 └─ real: RsiDriver::bind, NetFtSensor::connect
//!          ─▶ CellConfig (mounting, tool frame, limits, thresholds) ─▶ spawn_cell ─▶ CellHandle
//! ```
//! The cell thread owns the drivers; the server keeps the handle (commands, snapshots,
//! recording) and, in simulation, the virtual hand's control.

mod setup;

pub use setup::replay_cell_config;

use crate::config::{Config, RobotDriver, SensorDriver};
use featherlift_cell::control::{CellHandle, CollisionSettings, spawn_cell};
use featherlift_cell::driver::{CellClock, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::NetFtSensor;
use featherlift_cell::drivers::rsi::RsiDriver;
use featherlift_cell::sim::{LoadSpec, MountedLoad, SimCell, SimControl, StructureConfig};
use featherlift_core::kinematics::RobotModel;
use nalgebra::{Isometry3, Translation3, Unit, Vector3};
use std::sync::Arc;

/// Why the cell could not be started.
#[derive(Debug, thiserror::Error)]
pub enum CellSetupError {
    /// The robot description or a load file was refused.
    #[error("{what}: {message}")]
    File {
        /// Which file.
        what: String,
        /// Why.
        message: String,
    },
    /// A driver could not start.
    #[error("the {driver} driver could not start: {message}")]
    Driver {
        /// Which.
        driver: &'static str,
        /// Why.
        message: String,
    },
    /// The simulation or the cell thread refused its configuration.
    #[error("the cell could not start: {0}")]
    Cell(String),
}

/// The running cell as the server sees it.
#[derive(Debug, Clone)]
pub struct CellHost {
    /// Commands, snapshots, recording.
    pub handle: CellHandle,
    /// The virtual hand and loads of the simulated cell (None on hardware).
    pub sim: Option<SimControl>,
    /// The arm model.
    pub model: Arc<RobotModel>,
    /// The sensor frame in the flange frame.
    pub flange_from_sensor: Isometry3<f64>,
    /// Gravity's direction in the base frame.
    pub down_in_base: Unit<Vector3<f64>>,
    /// The loads mounted at start in simulation (name, spec), for seeding the library.
    pub initial_loads: Vec<LoadSpec>,
    /// The simulated world the technician acts in (None on hardware).
    pub sim_world: Option<SimWorld>,
    /// The cell's enabling (hold-to-run) lapses this long after its last heartbeat.
    pub enabling_timeout: std::time::Duration,
    /// The protocol emulators the simulated cell runs behind (`[sim] over_the_wire`).
    pub emulators: Option<Arc<crate::emulated::Emulators>>,
    /// The wire drivers' published counters (None in the in-process simulation).
    pub drivers: Option<crate::metrics::DriverStats>,
    /// The collision model the cell checks every step against.
    pub collision: CollisionSettings,
    /// The rule for poses the cell drives to by itself (the planner applies it too).
    pub admissibility: featherlift_core::geometry::AdmissibilityRule,
    /// The tool frame on the flange.
    pub flange_from_tool: Isometry3<f64>,
    /// Where the fixture and payload stages end (`[cell] park_joints_deg`), rad.
    pub park_joints_rad: Option<featherlift_core::JointPositions>,
}

/// What the simulated cell was built with, for the technician's acts (`/api/sim/...`).
#[derive(Debug, Clone)]
pub struct SimWorld {
    /// The fixture as it sits on the sensor (None: no fixture configured).
    pub fixture: Option<MountedLoad>,
    /// The payload as it sits clamped on the fixture (None: no payload configured).
    pub clamped_payload: Option<MountedLoad>,
    /// The tool frame in the sensor frame (`[cell] sensor_from_tool_*`).
    pub sensor_from_tool: Isometry3<f64>,
    /// The satellite structure (None: no payload, so no structure).
    pub structure: Option<StructureConfig>,
}

/// The two drivers, the simulation control (if simulated) and the sensor mounting.
type Drivers = (
    Box<dyn RobotLink>,
    Box<dyn WrenchSensor>,
    Option<SimControl>,
    Isometry3<f64>,
);

/// Starts the cell described by `config`.
pub fn start(config: &Config) -> Result<CellHost, CellSetupError> {
    let model = setup::robot_model(config)?;
    let down_in_base = setup::down_in_base(config);
    let mut initial_loads = Vec::new();
    let mut sim_world = None;
    let mut emulators = None;
    let mut drivers = None;
    let (link, sensor, sim, flange_from_sensor): Drivers = match (
        &config.robot.driver,
        &config.sensor,
    ) {
        (RobotDriver::Sim, SensorDriver::Sim) => {
            let (sim_config, world, loads) = setup::sim_setup(config, &model, down_in_base)?;
            initial_loads = loads;
            sim_world = Some(world);
            let flange_from_sensor = sim_config.flange_from_sensor;
            if config.sim.over_the_wire {
                let (link, sensor, control, devices, stats) = crate::emulated::start(
                    sim_config,
                    config.sim.seed,
                    model.clone(),
                    if config.sim.lockstep {
                        crate::emulated::DeviceTiming::Lockstep
                    } else {
                        crate::emulated::DeviceTiming::WallClock {
                            realtime_priority: (config.cell.realtime_priority > 0)
                                .then_some(config.cell.realtime_priority),
                        }
                    },
                )
                .map_err(CellSetupError::Cell)?;
                emulators = Some(Arc::new(devices));
                drivers = Some(stats);
                (link, sensor, Some(control), flange_from_sensor)
            } else {
                let parts = SimCell::new(sim_config, config.sim.seed)
                    .map_err(|e| CellSetupError::Cell(e.to_string()))?;
                (
                    Box::new(parts.link),
                    Box::new(parts.sensor),
                    Some(parts.control),
                    flange_from_sensor,
                )
            }
        }
        (RobotDriver::KukaRsi(rsi), SensorDriver::NetFt(netft)) => {
            let clock: Arc<dyn CellClock> = Arc::new(MonotonicClock::new());
            let kinematics: Arc<dyn featherlift_core::Kinematics + Send + Sync> = model.clone();
            let link =
                RsiDriver::bind((**rsi).clone(), clock.clone(), Some(kinematics)).map_err(|e| {
                    CellSetupError::Driver {
                        driver: "kuka-rsi",
                        message: e.to_string(),
                    }
                })?;
            let sensor = NetFtSensor::connect((**netft).clone(), clock).map_err(|e| {
                CellSetupError::Driver {
                    driver: "netft",
                    message: e.to_string(),
                }
            })?;
            drivers = Some(crate::metrics::DriverStats {
                rsi: link.stats_reader(),
                netft: sensor.stats_reader(),
            });
            let c = &config.cell;
            (
                Box::new(link),
                Box::new(sensor),
                None,
                setup::isometry(c.flange_from_sensor_mm, c.flange_from_sensor_abc_deg),
            )
        }
        _ => {
            return Err(CellSetupError::Cell(
                    "robot.driver and sensor.driver must both be \"sim\" or be \"kuka-rsi\" and \"netft\"".into(),
                ));
        }
    };
    let cell_config = setup::cell_config(
        config,
        model.clone(),
        flange_from_sensor,
        down_in_base,
        sim_world.as_ref(),
    )?;
    let collision = cell_config.collision.clone();
    let admissibility = cell_config.space.admissibility(collision.margins);
    let flange_from_tool = cell_config.flange_from_sensor * cell_config.sensor_from_tool;
    let park_joints_rad =
        park_joints(config, &model, &collision, &admissibility, flange_from_tool)?;
    let enabling_timeout =
        std::time::Duration::try_from_secs_f64(cell_config.timing.enabling_timeout_ms / 1e3)
            .unwrap_or_default();
    let handle =
        spawn_cell(link, sensor, cell_config).map_err(|e| CellSetupError::Cell(e.to_string()))?;
    Ok(CellHost {
        handle,
        sim,
        model,
        flange_from_sensor,
        down_in_base,
        initial_loads,
        sim_world,
        enabling_timeout,
        emulators,
        drivers,
        collision,
        admissibility,
        flange_from_tool,
        park_joints_rad,
    })
}

/// `[cell] park_joints_deg`, admitted by the rule of automatic motion with nothing carried
/// (joint limits with margin, singularity distance, arm links clear of the obstacles).
fn park_joints(
    config: &Config,
    model: &RobotModel,
    collision: &CollisionSettings,
    rule: &featherlift_core::geometry::AdmissibilityRule,
    flange_from_tool: Isometry3<f64>,
) -> Result<Option<featherlift_core::JointPositions>, CellSetupError> {
    let Some(deg) = config.cell.park_joints_deg else {
        return Ok(None);
    };
    let q = deg.map(f64::to_radians);
    let context = featherlift_core::geometry::PoseContext {
        scene: &collision.scene,
        carried: &featherlift_core::geometry::CarriedShapes::EMPTY,
        flange_from_tool,
    };
    rule.check(model, &q, &context).map_err(|why| {
        CellSetupError::Cell(format!(
            "config key cell.park_joints_deg = {deg:?} is not allowed: {why}; expected joints \
             inside the robot model's limits minus cell.joint_margin_deg, below \
             cell.singularity_hold_condition and clear of the obstacles"
        ))
    })?;
    Ok(Some(q))
}

/// A structure whose mounting face is `base_from_face`, with a pin under each of `load`'s holes
/// (the part seated on the face with its frame's z along the face's inward normal).
pub fn structure_at(load: &LoadSpec, base_from_face: &Isometry3<f64>) -> StructureConfig {
    let base_from_seated_load = base_from_face * seated_face_from_load(load);
    StructureConfig::facing(load, &base_from_seated_load, 0.0)
}

/// The load frame in the face frame when `load` sits on the face (inverse of the placement
/// [`StructureConfig::facing`] uses).
pub fn seated_face_from_load(load: &LoadSpec) -> Isometry3<f64> {
    let load_from_face = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, load.mating_face_m),
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    load_from_face.inverse()
}
