//! The robot the emulated controller moves: a small interface, so the simulated cell's arm can
//! stand behind it, and [`ServoPlant`], a first-order servo lag with optional forward kinematics.
//!
//! All values are KUKA units (degrees, mm) because that is what the controller reports. Poses are
//! reported as a KUKA controller does for `$TOOL = $BASE = $NULLFRAME`: KUKA's `$FLANGE`, X out of
//! the flange face (the home pose {0, −90, 90, 0, 90, 0} reads A 0, B 90, C 0), converted from the
//! model's Z-out flange frame with [`kuka_flange`].

use featherlift_cell::drivers::rsi::{AxisMapping, SharedKinematics};
use featherlift_core::Kinematics;
use featherlift_core::frames::KukaFrame;
use featherlift_core::kinematics::kuka_flange;

/// The arm behind the emulated controller.
pub trait RobotPlant: Send {
    /// The programmed axes at `RSI_MOVECORR` start (reported as `ASPos`), degrees.
    fn setpoint_axes_deg(&self) -> [f64; 6];
    /// Moves toward `commanded_axes_deg` for `dt_s` seconds; returns the measured axes (`AIPos`).
    fn step(&mut self, commanded_axes_deg: &[f64; 6], dt_s: f64) -> [f64; 6];
    /// KUKA's `$FLANGE` pose of `axes_deg` in the robot base (`RIst`/`RSol`), if the plant has
    /// a model.
    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame>;
    /// The axes that put KUKA's `$FLANGE` at `pose` nearest `near_deg` (a Cartesian
    /// correction's interpolation), if the plant has a model and the pose is reachable.
    fn axes_of(&self, pose: &KukaFrame, near_deg: &[f64; 6]) -> Option<[f64; 6]>;
}

/// `$FLANGE` of `axes_deg` through a model (shared by the plants that have one).
pub fn kuka_pose(
    kinematics: &dyn Kinematics,
    mapping: &AxisMapping,
    axes_deg: &[f64; 6],
) -> KukaFrame {
    let joints = mapping.model_rad_from_kuka_deg(axes_deg);
    KukaFrame::from_isometry(&kuka_flange::base_from_kuka_flange(
        &kinematics.base_from_flange(&joints),
    ))
}

/// The axes of a `$FLANGE` pose through a model, nearest `near_deg`.
pub fn kuka_axes(
    kinematics: &dyn Kinematics,
    mapping: &AxisMapping,
    pose: &KukaFrame,
    near_deg: &[f64; 6],
) -> Option<[f64; 6]> {
    let flange = kuka_flange::base_from_flange_z_out(&pose.to_isometry());
    let near = mapping.model_rad_from_kuka_deg(near_deg);
    let joints = kinematics.inverse(&flange, &near).ok()?;
    Some(mapping.kuka_deg_from_model_rad(&joints))
}

/// Axes that follow the command with a first-order lag (time constant 0 = ideal servo).
pub struct ServoPlant {
    setpoint_deg: [f64; 6],
    measured_deg: [f64; 6],
    time_constant_s: f64,
    kinematics: Option<(SharedKinematics, AxisMapping)>,
}

impl std::fmt::Debug for ServoPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServoPlant")
            .field("setpoint_deg", &self.setpoint_deg)
            .field("measured_deg", &self.measured_deg)
            .field("time_constant_s", &self.time_constant_s)
            .finish_non_exhaustive()
    }
}

impl ServoPlant {
    /// Starts at `home_deg` (also the programmed setpoint).
    pub fn new(home_deg: [f64; 6], time_constant_s: f64) -> Self {
        Self {
            setpoint_deg: home_deg,
            measured_deg: home_deg,
            time_constant_s: time_constant_s.max(0.0),
            kinematics: None,
        }
    }

    /// Reports poses through `kinematics` (model joints mapped from KUKA axes by `mapping`).
    pub fn with_kinematics(mut self, kinematics: SharedKinematics, mapping: AxisMapping) -> Self {
        self.kinematics = Some((kinematics, mapping));
        self
    }
}

impl RobotPlant for ServoPlant {
    fn setpoint_axes_deg(&self) -> [f64; 6] {
        self.setpoint_deg
    }

    fn step(&mut self, commanded_axes_deg: &[f64; 6], dt_s: f64) -> [f64; 6] {
        let alpha = if self.time_constant_s <= 0.0 {
            1.0
        } else {
            1.0 - (-dt_s / self.time_constant_s).exp()
        };
        for (m, c) in self.measured_deg.iter_mut().zip(commanded_axes_deg) {
            *m += alpha * (c - *m);
        }
        self.measured_deg
    }

    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame> {
        let (kinematics, mapping) = self.kinematics.as_ref()?;
        Some(kuka_pose(kinematics.as_ref(), mapping, axes_deg))
    }

    fn axes_of(&self, pose: &KukaFrame, near_deg: &[f64; 6]) -> Option<[f64; 6]> {
        let (kinematics, mapping) = self.kinematics.as_ref()?;
        kuka_axes(kinematics.as_ref(), mapping, pose, near_deg)
    }
}
