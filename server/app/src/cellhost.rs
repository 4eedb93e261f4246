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

use crate::config::{Config, RobotDriver, SensorDriver};
use featherlift_cell::control::MAX_KEEP_OUT_VOLUMES;
use featherlift_cell::control::{
    BoxInBase, CellConfig, CellHandle, CollisionSettings, SpaceLimits, SupervisionLimits,
    TimingLimits, spawn_cell,
};
use featherlift_cell::driver::{CellClock, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::NetFtSensor;
use featherlift_cell::drivers::rsi::RsiDriver;
use featherlift_cell::sim::{
    LoadSpec, MountedLoad, Pacing, SimCell, SimConfig, SimControl, StructureConfig, load_load_spec,
    load_robot_model,
};
use featherlift_core::geometry::{CollisionScene, Margins};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::rotation_from_abc_deg;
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
    /// The payload as it sits clamped on the fixture (None: no payload configured).
    pub clamped_payload: Option<MountedLoad>,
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

fn isometry(mm: [f64; 3], abc_deg: [f64; 3]) -> Isometry3<f64> {
    let t = Translation3::new(mm[0] / 1000.0, mm[1] / 1000.0, mm[2] / 1000.0);
    Isometry3::from_parts(t, rotation_from_abc_deg(abc_deg[0], abc_deg[1], abc_deg[2]))
}

fn load_file(path: &std::path::Path) -> Result<LoadSpec, CellSetupError> {
    load_load_spec(path).map_err(|e| CellSetupError::File {
        what: format!("load file {}", path.display()),
        message: e.to_string(),
    })
}

/// Starts the cell described by `config`.
pub fn start(config: &Config) -> Result<CellHost, CellSetupError> {
    let model = load_robot_model(&config.robot.model).map_err(|e| CellSetupError::File {
        what: format!("robot model {}", config.robot.model.display()),
        message: e.to_string(),
    })?;
    let model = Arc::new(model);
    let g = config.cell.gravity_direction_in_base;
    let down_in_base = Unit::new_normalize(Vector3::new(g[0], g[1], g[2]));
    let mut initial_loads = Vec::new();
    let mut sim_world = None;
    let mut emulators = None;
    let mut drivers = None;
    let (link, sensor, sim, flange_from_sensor): Drivers = match (
        &config.robot.driver,
        &config.sensor,
    ) {
        (RobotDriver::Sim, SensorDriver::Sim) => {
            let fixture = config.sim.fixture.as_deref().map(load_file).transpose()?;
            let payload = config.sim.payload.as_deref().map(load_file).transpose()?;
            initial_loads.extend(fixture.iter().cloned());
            initial_loads.extend(payload.iter().cloned());
            let mut sim_config = SimConfig::new(
                (*model).clone(),
                fixture,
                payload,
                config.sim.standoff_mm / 1000.0,
            );
            sim_config.pacing = if config.sim.realtime {
                Pacing::Realtime
            } else {
                Pacing::AsFastAsPossible
            };
            sim_config.gravity_in_base_m_per_s2 =
                down_in_base.into_inner() * featherlift_core::STANDARD_GRAVITY_M_PER_S2;
            place_sim_world(config, &model, &mut sim_config)?;
            sim_world = Some(SimWorld {
                clamped_payload: sim_config.payload.clone(),
                structure: sim_config.structure.clone(),
            });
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
                isometry(c.flange_from_sensor_mm, c.flange_from_sensor_abc_deg),
            )
        }
        _ => {
            return Err(CellSetupError::Cell(
                    "robot.driver and sensor.driver must both be \"sim\" or be \"kuka-rsi\" and \"netft\"".into(),
                ));
        }
    };
    let mut cell_config = cell_config(config, model.clone(), flange_from_sensor, down_in_base);
    cell_config.collision = collision_settings(config, sim_world.as_ref())?;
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

/// The obstacles of `[cell] obstacles` and, in simulation, the structure; the margins.
fn collision_settings(
    config: &Config,
    sim_world: Option<&SimWorld>,
) -> Result<CollisionSettings, CellSetupError> {
    let c = &config.cell;
    let mut obstacles = match &c.obstacles_file {
        Some(path) => crate::config::obstacles::load(path).map_err(|e| CellSetupError::File {
            what: format!("obstacle file {}", path.display()),
            message: e.to_string(),
        })?,
        None => Vec::new(),
    };
    if let Some(structure) = sim_world.and_then(|w| w.structure.as_ref()) {
        obstacles.push(structure.obstacle());
    }
    let scene = CollisionScene::new(
        obstacles,
        c.link_radii_mm.map(|r| r / 1000.0),
        c.approach_tilt_max_deg,
    )
    .map_err(|e| CellSetupError::File {
        what: format!(
            "obstacles ({})",
            c.obstacles_file
                .as_ref()
                .map_or("none".into(), |p| p.display().to_string())
        ),
        message: e.to_string(),
    })?;
    Ok(CollisionSettings {
        scene: Arc::new(scene),
        margins: Margins {
            clearance_m: c.clearance_margin_mm / 1000.0,
            approach_m: c.approach_margin_mm / 1000.0,
        },
    })
}

/// `[sim] start_joints_deg` (checked against the model's limits) and the structure:
/// `structure_face_*` when configured, else facing the payload `standoff_mm` below it.
fn place_sim_world(
    config: &Config,
    model: &RobotModel,
    sim_config: &mut SimConfig,
) -> Result<(), CellSetupError> {
    let joints_rad = config.sim.start_joints_deg.map(f64::to_radians);
    for (i, (q, joint)) in joints_rad.iter().zip(&model.joints).enumerate() {
        if !(joint.min_rad..=joint.max_rad).contains(q) {
            return Err(CellSetupError::Cell(format!(
                "sim.start_joints_deg: A{} = {:.2} deg is outside the robot's range {:.1}..={:.1} deg",
                i + 1,
                q.to_degrees(),
                joint.min_rad.to_degrees(),
                joint.max_rad.to_degrees()
            )));
        }
    }
    sim_config.initial_joints_rad = joints_rad;
    sim_config.structure = match (&config.sim.structure_face, &sim_config.payload) {
        (Some(face), Some(payload)) => {
            let base_from_face = isometry(face.position_mm, face.abc_deg);
            Some(structure_at(&payload.load, &base_from_face))
        }
        _ => sim_config.structure_below_payload(config.sim.standoff_mm / 1000.0),
    };
    Ok(())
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

fn cell_config(
    config: &Config,
    model: Arc<RobotModel>,
    flange_from_sensor: Isometry3<f64>,
    down: Unit<Vector3<f64>>,
) -> CellConfig {
    let c = &config.cell;
    let mm = |v: [f64; 3]| Vector3::new(v[0], v[1], v[2]) / 1000.0;
    let workspace = BoxInBase {
        min_m: mm(c.workspace_min_mm),
        max_m: mm(c.workspace_max_mm),
    };
    let space = SpaceLimits {
        workspace,
        keep_out: [workspace; MAX_KEEP_OUT_VOLUMES],
        keep_out_count: 0,
        joint_margin_rad: c.joint_margin_deg.to_radians(),
        joint_min_rad: std::array::from_fn(|i| model.joints[i].min_rad),
        joint_max_rad: std::array::from_fn(|i| model.joints[i].max_rad),
        joint_speed_max_rad_per_s: std::array::from_fn(|i| model.joints[i].max_speed_rad_per_s),
        singularity_slow_condition: c.singularity_slow_condition,
        singularity_hold_condition: c.singularity_hold_condition,
    };
    CellConfig {
        name: c.name.clone(),
        kinematics: model,
        flange_from_sensor,
        sensor_from_tool: isometry(c.sensor_from_tool_mm, c.sensor_from_tool_abc_deg),
        gravity_direction_in_base: down.into_inner(),
        thresholds: config.thresholds,
        space,
        supervision: SupervisionLimits {
            automatic_speed_scale: c.automatic_speed_scale,
            servo_lag_s: c.servo_lag_ms * 1e-3,
            guiding_lag_min_s: c.guiding_lag_min_ms * 1e-3,
            guiding_lag_max_s: c.guiding_lag_max_ms * 1e-3,
            guiding_inertia_error_fraction: c.guiding_inertia_error_percent * 1e-2,
            guiding_residual_fraction: c.guiding_residual_percent * 1e-2,
            sensor_latency_s: c.sensor_latency_ms * 1e-3,
            calibration_collision_monitor: c.calibration_collision_monitor,
            ..SupervisionLimits::default()
        },
        timing: TimingLimits {
            robot_stop_gap_ms: c.robot_stop_gap_ms,
            sensor_stop_age_ms: c.sensor_stop_age_ms,
            ..TimingLimits::default()
        },
        collision: CollisionSettings::default(),
        realtime_priority: (c.realtime_priority > 0).then_some(c.realtime_priority),
        lock_memory: c.lock_memory,
        recording_capacity: c.recording_capacity,
    }
}
