//! Everything that configures a simulated cell: the arm, its servo, the F/T sensor, the loads and
//! the satellite structure. Plain data with defaults that match the paper's cell
//! ([`SimConfig::new`]); the server builds one from its configuration and hands it to
//! [`super::SimCell::new`].

use super::load::{LoadSpec, MountedLoad};
use featherlift_core::kinematics::RobotModel;
use featherlift_core::{JointPositions, STANDARD_GRAVITY_M_PER_S2, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};
use std::time::Duration;

/// How `wait_state` paces simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Each `wait_state` advances one cycle at once (tests, benches).
    AsFastAsPossible,
    /// `wait_state` sleeps so that simulated time follows the wall clock (the running product).
    Realtime,
}

/// How the simulated robot's position servo follows its interpolated reference: the plant the
/// cell works against, set apart from what the cell assumes of it (`SupervisionLimits`), so that
/// tests can run the cell on servos it was not tuned for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoResponse {
    /// A first-order lag: commanded speed = error / `lag_s`.
    FirstOrder {
        /// Time constant, s.
        lag_s: f64,
    },
    /// A second-order servo without velocity feed-forward: acceleration =
    /// ω²·error − 2ζω·speed, with ω = 2π·`natural_hz`. It trails a ramp by 2ζ/ω.
    SecondOrder {
        /// Natural frequency, Hz.
        natural_hz: f64,
        /// Damping ratio (1 = critically damped).
        damping: f64,
    },
}

/// The simulated robot's servo: its response and a transport delay of whole robot cycles between
/// a command's arrival and the interpolator taking it (0 on the paper's controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoPlant {
    /// The servo's response.
    pub response: ServoResponse,
    /// Robot cycles a new target waits before the interpolator takes it, 0..=[`MAX_DELAY_CYCLES`].
    pub delay_cycles: u32,
}

/// The longest transport delay (servo) or latency (sensor) the simulation models, robot cycles.
pub const MAX_DELAY_CYCLES: u32 = 2;

/// Largest cross-talk fraction between two sensor channels the simulation accepts (2 %).
pub const MAX_CROSS_TALK: f64 = 0.02;

impl ServoPlant {
    /// The paper's cell: a first-order lag of 12 ms, no delay.
    pub const fn first_order(lag_s: f64) -> Self {
        Self {
            response: ServoResponse::FirstOrder { lag_s },
            delay_cycles: 0,
        }
    }

    /// How far the servo trails a constant-speed reference, s (τ, or 2ζ/ω).
    pub fn ramp_lag_s(&self) -> f64 {
        match self.response {
            ServoResponse::FirstOrder { lag_s } => lag_s,
            ServoResponse::SecondOrder {
                natural_hz,
                damping,
            } => 2.0 * damping / (std::f64::consts::TAU * natural_hz),
        }
    }
}

/// The simulated ATI Omega191 (SI-7200-1400 calibration) behind a Net F/T box.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Samples per second (Net F/T RDT: 7000).
    pub sample_rate_hz: f64,
    /// Full-scale force per axis (Fx, Fy, Fz), N. Fz of SI-7200-1400 is ±18 000 N [U].
    pub force_range_n: Vector3<f64>,
    /// Full-scale torque per axis, N·m.
    pub torque_range_n_m: Vector3<f64>,
    /// Force resolution (count size), N.
    pub force_resolution_n: f64,
    /// Torque resolution (count size), N·m.
    pub torque_resolution_n_m: f64,
    /// White Gaussian noise, standard deviation per force axis, N (0 = off) [U].
    pub force_noise_std_n: f64,
    /// White Gaussian noise, standard deviation per torque axis, N·m (0 = off) [U].
    pub torque_noise_std_n_m: f64,
    /// The offset at start, in the sensor frame (what the paper calls F0).
    pub initial_offset: Wrench,
    /// Temperature-like drift of the offset.
    pub drift: DriftConfig,
    /// Robot cycles between a sample's measurement and its delivery, 0..=[`MAX_DELAY_CYCLES`]
    /// (filtering in the box, the network).
    pub latency_cycles: u32,
    /// Channel cross-talk: reading channel `i` (Fx, Fy, Fz, Tx, Ty, Tz) picks up
    /// `cross_talk[i][j]` times the true value of channel `j`; zero on the diagonal, each within
    /// ±[`MAX_CROSS_TALK`] (a calibration matrix slightly off).
    pub cross_talk: [[f64; 6]; 6],
}

/// The offset drifts like a temperature: the hall's temperature deviation is an
/// Ornstein-Uhlenbeck random walk (K); the sensor body follows it through its thermal time
/// constant, and the offset is the body's deviation times a per-kelvin sensitivity.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftConfig {
    /// Stationary standard deviation of `T`, K (0 = no drift).
    pub temperature_std_k: f64,
    /// Correlation time of `T`, s.
    pub time_constant_s: f64,
    /// Thermal time constant of the sensor body, s: its temperature (which sets the offset)
    /// follows the walk through a first-order lag, so the offset drifts smoothly, as a body of
    /// the Omega191's mass on the arm's flange does, instead of with the walk's increments
    /// (0: the offset follows the walk itself).
    pub body_time_constant_s: f64,
    /// Offset change per kelvin, sensor frame.
    pub offset_per_kelvin: Wrench,
}

/// Spring-damper contact between part and structure.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactConfig {
    /// Normal stiffness per contact point (lumped arm + sensor + part + structure), N/m.
    pub normal_stiffness_n_per_m: f64,
    /// Normal damping per contact point, N·s/m.
    pub normal_damping_n_s_per_m: f64,
    /// Tangential (stick) stiffness per contact point, N/m.
    pub tangential_stiffness_n_per_m: f64,
    /// Coulomb friction coefficient.
    pub friction_coefficient: f64,
    /// Radial stiffness of a pin in its hole, N/m.
    pub pin_stiffness_n_per_m: f64,
}

/// The joint between part and structure once fastened.
#[derive(Debug, Clone, PartialEq)]
pub struct FasteningConfig {
    /// Translational stiffness, N/m.
    pub linear_stiffness_n_per_m: f64,
    /// Rotational stiffness, N·m/rad.
    pub angular_stiffness_n_m_per_rad: f64,
    /// Translational damping, N·s/m.
    pub linear_damping_n_s_per_m: f64,
    /// Rotational damping, N·m·s/rad.
    pub angular_damping_n_m_s_per_rad: f64,
}

/// A locating pin standing on the mounting face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocatingPin {
    /// Pin axis position on the face (face frame x, y), m.
    pub position_on_face_m: Vector2<f64>,
    /// Pin radius, m.
    pub radius_m: f64,
    /// Height above the face, m.
    pub length_m: f64,
    /// The lead-in at the tip: a 45° chamfer this high (and this much narrower at the tip), m.
    /// A hole off the pin by less than the chamfer meets the cone, which pushes the part both
    /// back and across towards the pin's axis, so a hand's push along the face normal centres
    /// it (0: a square tip, the hole must come within the clearance).
    pub chamfer_m: f64,
}

/// The lead-in chamfer of the pins of [`StructureConfig::facing`], m: a locating pin's bullet
/// nose, 5 mm at 45° (at most half the pin's length and 40 % of its radius).
pub const PIN_CHAMFER_M: f64 = 0.005;

/// The satellite structure: a rectangular mounting face with locating pins.
#[derive(Debug, Clone, PartialEq)]
pub struct StructureConfig {
    /// The face frame: origin on the face, +z the outward normal (towards the arriving part).
    pub base_from_face: Isometry3<f64>,
    /// Half size of the face along its x and y, m.
    pub half_extent_m: Vector2<f64>,
    /// Depth below the face down to which a point counts as touching; a point deeper than this
    /// is beside or behind the structure (it cannot have come through the face), m.
    pub thickness_m: f64,
    /// Locating pins.
    pub pins: Vec<LocatingPin>,
    /// Contact parameters.
    pub contact: ContactConfig,
    /// Fastening parameters.
    pub fastening: FasteningConfig,
}

/// The whole simulated cell.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The arm.
    pub robot: RobotModel,
    /// The robot cycle (RSI IPO_FAST: 4 ms).
    pub cycle: Duration,
    /// Fast (tests) or wall-clock paced (product).
    pub pacing: Pacing,
    /// Joints at start, model convention, rad.
    pub initial_joints_rad: JointPositions,
    /// The robot's position servo (the plant).
    pub servo: ServoPlant,
    /// Gravity in the robot base frame, m/s² (floor mount: (0, 0, −g)).
    pub gravity_in_base_m_per_s2: Vector3<f64>,
    /// The sensor frame in the flange frame.
    pub flange_from_sensor: Isometry3<f64>,
    /// The F/T sensor.
    pub sensor: SensorConfig,
    /// The fixture on the sensor, if any.
    pub fixture: Option<MountedLoad>,
    /// The payload (on the fixture), if any.
    pub payload: Option<MountedLoad>,
    /// The satellite structure, if any.
    pub structure: Option<StructureConfig>,
}

impl SensorConfig {
    /// Omega191 SI-7200-1400 as the paper gives it; small noise and drift [U: not in any data
    /// sheet we have], the offset of a freshly mounted sensor.
    pub fn omega191() -> Self {
        Self {
            sample_rate_hz: 7000.0,
            force_range_n: Vector3::new(7200.0, 7200.0, 18_000.0),
            torque_range_n_m: Vector3::new(1400.0, 1400.0, 1400.0),
            force_resolution_n: 0.5,
            torque_resolution_n_m: 5.0 / 24.0,
            force_noise_std_n: 0.8,
            torque_noise_std_n_m: 0.1,
            initial_offset: Wrench::from_array([12.0, -7.5, 25.0, 1.2, -0.8, 0.4]),
            drift: DriftConfig {
                temperature_std_k: 0.5,
                time_constant_s: 600.0,
                body_time_constant_s: 120.0,
                offset_per_kelvin: Wrench::from_array([1.5, 1.0, 3.0, 0.15, 0.15, 0.05]),
            },
            latency_cycles: 0,
            cross_talk: [[0.0; 6]; 6],
        }
    }

    /// The same sensor with no noise and no drift (ground-truth tests).
    pub fn noiseless(mut self) -> Self {
        self.force_noise_std_n = 0.0;
        self.torque_noise_std_n_m = 0.0;
        self.drift.temperature_std_k = 0.0;
        self
    }
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            normal_stiffness_n_per_m: 2.0e5,
            normal_damping_n_s_per_m: 2.0e3,
            tangential_stiffness_n_per_m: 1.0e5,
            friction_coefficient: 0.3,
            pin_stiffness_n_per_m: 5.0e5,
        }
    }
}

impl Default for FasteningConfig {
    fn default() -> Self {
        Self {
            linear_stiffness_n_per_m: 2.0e6,
            angular_stiffness_n_m_per_rad: 2.0e6,
            linear_damping_n_s_per_m: 2.0e4,
            angular_damping_n_m_s_per_rad: 2.0e4,
        }
    }
}

/// Default start: wrist in front of the robot, flange facing down (A5 = 90°, far from the wrist
/// singularity).
pub const DEFAULT_INITIAL_JOINTS_RAD: JointPositions =
    [0.0, -1.396_263_4, 1.745_329_3, 0.0, 1.221_730_5, 0.0];

impl SimConfig {
    /// The paper's cell: `robot`, a 4 ms cycle, floor-mounted base, the Omega191 56 mm above the
    /// flange, the fixture and payload hanging below it, and (when a payload is given) a
    /// structure whose pins line up with the payload's holes `standoff_m` below the part at the
    /// start pose.
    pub fn new(
        robot: RobotModel,
        fixture: Option<LoadSpec>,
        payload: Option<LoadSpec>,
        standoff_m: f64,
    ) -> Self {
        let flange_from_sensor = Isometry3::translation(0.0, 0.0, 0.0559);
        let fixture_height = fixture.as_ref().map_or(0.0, |f| f.mating_face_m);
        let fixture = fixture.map(|load| MountedLoad {
            load,
            sensor_from_load: Isometry3::identity(),
        });
        let payload = payload.map(|load| MountedLoad {
            load,
            sensor_from_load: Isometry3::translation(0.0, 0.0, fixture_height),
        });
        let mut config = Self {
            robot,
            cycle: Duration::from_millis(4),
            pacing: Pacing::AsFastAsPossible,
            initial_joints_rad: DEFAULT_INITIAL_JOINTS_RAD,
            servo: ServoPlant::first_order(0.012),
            gravity_in_base_m_per_s2: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_PER_S2),
            flange_from_sensor,
            sensor: SensorConfig::omega191(),
            fixture,
            payload,
            structure: None,
        };
        config.structure = config.structure_below_payload(standoff_m);
        config
    }

    /// A structure for the configured payload: its face `standoff_m` beyond the payload's mating
    /// face at the start pose, a pin under every hole (radius 0.1 mm smaller, as long as the hole
    /// is deep, at most 20 mm).
    pub fn structure_below_payload(&self, standoff_m: f64) -> Option<StructureConfig> {
        use featherlift_core::Kinematics;
        let payload = self.payload.as_ref()?;
        let base_from_payload = self.robot.base_from_flange(&self.initial_joints_rad)
            * self.flange_from_sensor
            * payload.sensor_from_load;
        Some(StructureConfig::facing(
            &payload.load,
            &base_from_payload,
            standoff_m,
        ))
    }
}

impl StructureConfig {
    /// A structure for `load` when the load is at `base_from_load`: the mounting face
    /// `standoff_m` beyond the load's mating face, facing it, a pin under every hole (radius
    /// 0.1 mm smaller, as long as the hole is deep, at most 20 mm, with a 5 mm lead-in chamfer),
    /// default contact and fastening.
    pub fn facing(load: &LoadSpec, base_from_load: &Isometry3<f64>, standoff_m: f64) -> Self {
        // Face frame: on the mating face plane, normal pointing back at the part (−z of the load).
        let load_from_face = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, load.mating_face_m + standoff_m),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        // The face reaches 50 mm beyond the part's envelope on each side (a larger plate would
        // reach over the robot's base: the collision model keeps the arm's links clear of it).
        let half_extent_m =
            Vector2::new(load.envelope_m.x, load.envelope_m.y) * 0.5 + Vector2::new(0.05, 0.05);
        let face_from_load = load_from_face.inverse();
        let pins = load
            .pin_holes
            .iter()
            .map(|h| {
                let p = face_from_load * nalgebra::Point3::from(h.mouth_in_load_m);
                LocatingPin {
                    position_on_face_m: Vector2::new(p.x, p.y),
                    radius_m: h.radius_m - 1e-4,
                    length_m: h.depth_m.min(0.020),
                    chamfer_m: PIN_CHAMFER_M
                        .min(0.5 * h.depth_m.min(0.020))
                        .min(0.4 * h.radius_m),
                }
            })
            .collect();
        Self {
            base_from_face: base_from_load * load_from_face,
            half_extent_m,
            thickness_m: 0.05,
            pins,
            contact: ContactConfig::default(),
            fastening: FasteningConfig::default(),
        }
    }
}
