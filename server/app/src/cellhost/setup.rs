//! The cell's configuration from the server's, without starting anything: the robot model, the
//! simulated world (loads, structure, start pose), the mounting, limits and collision model.
//! [`super::start`] adds the drivers; [`replay_cell_config`] is the same configuration for a
//! replay, which needs no driver.

use super::{CellSetupError, SimWorld, structure_at};
use crate::config::{Config, RobotDriver, SensorDriver};
use featherlift_cell::control::MAX_KEEP_OUT_VOLUMES;
use featherlift_cell::control::{
    BoxInBase, CellConfig, CollisionSettings, SpaceLimits, SupervisionLimits, TimingLimits,
};
use featherlift_cell::sim::{LoadSpec, Pacing, SimConfig, load_load_spec, load_robot_model};
use featherlift_core::follow::ApproachSlowdown;
use featherlift_core::geometry::{CollisionScene, Margins};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::rotation_from_abc_deg;
use nalgebra::{Isometry3, Translation3, Unit, Vector3};
use std::sync::Arc;

/// Entries of the controller's tape when recording: about 8 s of states and 7 kHz samples. The
/// recorder drains it every 20 ms, but it runs at normal priority: on a loaded host it can fall
/// seconds behind, and a full tape drops entries (counted). The rings are allocated once at
/// start (288 bytes an entry, 1.2 kB a command on the ring of 4096: about 24 MB).
const RECORDING_TAPE_CAPACITY: usize = 65_536;

/// The robot model of `[robot] model`.
pub(super) fn robot_model(config: &Config) -> Result<Arc<RobotModel>, CellSetupError> {
    let model = load_robot_model(&config.robot.model).map_err(|e| CellSetupError::File {
        what: format!("robot model {}", config.robot.model.display()),
        message: e.to_string(),
    })?;
    Ok(Arc::new(model))
}

/// Gravity's direction in the base frame (`[cell] gravity_direction_in_base`).
pub(super) fn down_in_base(config: &Config) -> Unit<Vector3<f64>> {
    let g = config.cell.gravity_direction_in_base;
    Unit::new_normalize(Vector3::new(g[0], g[1], g[2]))
}

/// The simulated cell: its configuration, its world and the loads mounted at start.
pub(super) fn sim_setup(
    config: &Config,
    model: &Arc<RobotModel>,
    down_in_base: Unit<Vector3<f64>>,
) -> Result<(SimConfig, SimWorld, Vec<LoadSpec>), CellSetupError> {
    let fixture = config.sim.fixture.as_deref().map(load_file).transpose()?;
    let payload = config.sim.payload.as_deref().map(load_file).transpose()?;
    let loads = fixture.iter().chain(payload.iter()).cloned().collect();
    let mut sim_config = SimConfig::new(
        (**model).clone(),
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
    place_sim_world(config, model, &mut sim_config)?;
    let c = &config.cell;
    let world = SimWorld {
        fixture: sim_config.fixture.clone(),
        clamped_payload: sim_config.payload.clone(),
        sensor_from_tool: isometry(c.sensor_from_tool_mm, c.sensor_from_tool_abc_deg),
        structure: sim_config.structure.clone(),
    };
    Ok((sim_config, world, loads))
}

/// The cell configuration [`super::start`] would give the cell thread for `config`, built
/// without drivers: what a replay of a recording made with `config` runs its controller with.
pub fn replay_cell_config(config: &Config) -> Result<CellConfig, CellSetupError> {
    let model = robot_model(config)?;
    let down = down_in_base(config);
    let (flange_from_sensor, world) = match (&config.robot.driver, &config.sensor) {
        (RobotDriver::Sim, SensorDriver::Sim) => {
            let (sim, world, _) = sim_setup(config, &model, down)?;
            (sim.flange_from_sensor, Some(world))
        }
        _ => {
            let c = &config.cell;
            (
                isometry(c.flange_from_sensor_mm, c.flange_from_sensor_abc_deg),
                None,
            )
        }
    };
    cell_config(config, model, flange_from_sensor, down, world.as_ref())
}

pub(super) fn isometry(mm: [f64; 3], abc_deg: [f64; 3]) -> Isometry3<f64> {
    let t = Translation3::new(mm[0] / 1000.0, mm[1] / 1000.0, mm[2] / 1000.0);
    Isometry3::from_parts(t, rotation_from_abc_deg(abc_deg[0], abc_deg[1], abc_deg[2]))
}

fn load_file(path: &std::path::Path) -> Result<LoadSpec, CellSetupError> {
    load_load_spec(path).map_err(|e| CellSetupError::File {
        what: format!("load file {}", path.display()),
        message: e.to_string(),
    })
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
        approach_slowdown: ApproachSlowdown {
            slow_time_s: c.approach_slow_time_s,
            contact_gap_m: c.approach_contact_gap_mm / 1000.0,
            contact_speed_m_per_s: c.approach_contact_speed_mm_per_s / 1000.0,
            contact_torque_max_nm: c.approach_contact_torque_max_nm,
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

/// The cell's configuration: mounting, tool frame, limits, thresholds, the collision model.
pub(super) fn cell_config(
    config: &Config,
    model: Arc<RobotModel>,
    flange_from_sensor: Isometry3<f64>,
    down: Unit<Vector3<f64>>,
    sim_world: Option<&SimWorld>,
) -> Result<CellConfig, CellSetupError> {
    let mut cell = limits_config(config, model, flange_from_sensor, down);
    cell.collision = collision_settings(config, sim_world)?;
    Ok(cell)
}

fn limits_config(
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
        tape_capacity: if config.store.recording {
            RECORDING_TAPE_CAPACITY
        } else {
            0
        },
    }
}
