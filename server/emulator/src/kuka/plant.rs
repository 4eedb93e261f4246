//! The robot the emulated controller moves: a small interface, so the simulated cell's arm can
//! stand behind it, and [`ServoPlant`], a first-order servo lag with optional forward kinematics.
//!
//! All values are KUKA units (degrees, mm) because that is what the controller reports.

use featherlift_cell::drivers::rsi::{AxisMapping, SharedKinematics};
use featherlift_core::frames::KukaFrame;

/// The arm behind the emulated controller.
pub trait RobotPlant: Send {
    /// The programmed axes at `RSI_MOVECORR` start (reported as `ASPos`), degrees.
    fn setpoint_axes_deg(&self) -> [f64; 6];
    /// Moves toward `commanded_axes_deg` for `dt_s` seconds; returns the measured axes (`AIPos`).
    fn step(&mut self, commanded_axes_deg: &[f64; 6], dt_s: f64) -> [f64; 6];
    /// The flange pose of `axes_deg` in the robot base (`RIst`/`RSol`), if the plant has a model.
    fn pose(&self, axes_deg: &[f64; 6]) -> Option<KukaFrame>;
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
        let joints = mapping.model_rad_from_kuka_deg(axes_deg);
        Some(KukaFrame::from_isometry(
            &kinematics.base_from_flange(&joints),
        ))
    }
}
