//! Gravity unload: handing the part's weight from the arm to the satellite structure.
//!
//! After the part is fastened, the arm's supported force goes from 100 % of the calibrated payload
//! weight to 0 % along [`UnloadProfile`] (a quintic smootherstep, so force and its rate are
//! continuous and start and end at rest). The profile is a pure function of the *elapsed ramp
//! time*; [`UnloadRamp`] accumulates that time and can pause and resume it (paused time does not
//! count). Each cycle the cell measures the support ([`measured_support_n`]) and the
//! [`UnloadMonitor`] says whether it follows the setpoint within tolerance.

use crate::{CompensationModel, Wrench};
use nalgebra::UnitQuaternion;

/// Why an unload could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UnloadError {
    /// Weight not finite or not positive.
    #[error("payload weight is {weight_n} N, must be finite and > 0")]
    BadWeight {
        /// The weight given, N.
        weight_n: f64,
    },
    /// Duration not finite or not positive.
    #[error("unload duration is {duration_s} s, must be finite and in 0 < t <= 600 s")]
    BadDuration {
        /// The duration given, s.
        duration_s: f64,
    },
    /// Tolerance not finite or not positive.
    #[error("unload tolerance is {tolerance_n} N, must be finite and > 0")]
    BadTolerance {
        /// The tolerance given, N.
        tolerance_n: f64,
    },
}

/// The supported-force setpoint over the ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct UnloadProfile {
    weight_n: f64,
    duration_s: f64,
}

impl UnloadProfile {
    /// A ramp from `weight_n` (the calibrated payload weight) to zero in `duration_s`.
    pub fn new(weight_n: f64, duration_s: f64) -> Result<Self, UnloadError> {
        if !weight_n.is_finite() || weight_n <= 0.0 {
            return Err(UnloadError::BadWeight { weight_n });
        }
        if !duration_s.is_finite() || duration_s <= 0.0 || duration_s > 600.0 {
            return Err(UnloadError::BadDuration { duration_s });
        }
        Ok(Self {
            weight_n,
            duration_s,
        })
    }

    /// The payload weight at 100 %, N.
    pub fn weight_n(&self) -> f64 {
        self.weight_n
    }

    /// The ramp duration, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Fraction still supported by the arm after `elapsed_s` of ramp time: 1 at 0 s, 0 at the end.
    pub fn supported_fraction(&self, elapsed_s: f64) -> f64 {
        let u = if elapsed_s.is_nan() {
            0.0
        } else {
            (elapsed_s / self.duration_s).clamp(0.0, 1.0)
        };
        1.0 - u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    }

    /// Supported-force setpoint, N.
    pub fn supported_force_n(&self, elapsed_s: f64) -> f64 {
        self.weight_n * self.supported_fraction(elapsed_s)
    }

    /// Rate of change of the setpoint, N/s (≤ 0).
    pub fn rate_n_per_s(&self, elapsed_s: f64) -> f64 {
        if !(0.0..self.duration_s).contains(&elapsed_s) {
            return 0.0;
        }
        let u = elapsed_s / self.duration_s;
        -self.weight_n * 30.0 * u * u * (1.0 - u) * (1.0 - u) / self.duration_s
    }
}

/// The ramp's clock of elapsed ramp time, with pause and resume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnloadRamp {
    profile: UnloadProfile,
    elapsed_s: f64,
    paused: bool,
}

impl UnloadRamp {
    /// A ramp at 0 s, running.
    pub fn new(profile: UnloadProfile) -> Self {
        Self {
            profile,
            elapsed_s: 0.0,
            paused: false,
        }
    }

    /// Advances by one cycle (ignored while paused or for a bad `dt_s`); returns the setpoint, N.
    pub fn advance(&mut self, dt_s: f64) -> f64 {
        if !self.paused && dt_s.is_finite() && dt_s > 0.0 {
            self.elapsed_s = (self.elapsed_s + dt_s).min(self.profile.duration_s);
        }
        self.setpoint_n()
    }

    /// Holds the setpoint where it is.
    pub fn pause(&mut self) {
        self.paused = true;
    }

    /// Continues from where it was paused.
    pub fn resume(&mut self) {
        self.paused = false;
    }

    /// True while paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Ramp time elapsed, s.
    pub fn elapsed_s(&self) -> f64 {
        self.elapsed_s
    }

    /// The current setpoint, N.
    pub fn setpoint_n(&self) -> f64 {
        self.profile.supported_force_n(self.elapsed_s)
    }

    /// True once the setpoint has reached zero.
    pub fn is_complete(&self) -> bool {
        self.elapsed_s >= self.profile.duration_s
    }

    /// The profile.
    pub fn profile(&self) -> &UnloadProfile {
        &self.profile
    }
}

/// The force (N) the arm supports against gravity through the sensor: the reading minus offset
/// and fixture weight, projected on gravity's direction. `fixture_model` is the compensation model
/// of the fixture alone (its `load` without the payload).
pub fn measured_support_n(
    fixture_model: &CompensationModel,
    base_from_sensor: &UnitQuaternion<f64>,
    wrench_in_sensor: &Wrench,
) -> f64 {
    let down_in_sensor = base_from_sensor.inverse_transform_vector(&fixture_model.down_in_base);
    let payload = *wrench_in_sensor - fixture_model.predicted_reading_in_sensor(base_from_sensor);
    payload.force.dot(&down_in_sensor)
}

/// The monitor's verdict for one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum UnloadCheck {
    /// Within tolerance.
    Following {
        /// measured − setpoint, N.
        error_n: f64,
    },
    /// Outside tolerance, for fewer consecutive cycles than allowed.
    Deviating {
        /// measured − setpoint, N.
        error_n: f64,
        /// Consecutive cycles outside tolerance so far.
        cycles: u32,
    },
    /// Outside tolerance for too long (or not finite): pause the ramp and hold.
    Fault {
        /// measured − setpoint, N (NaN when the measurement was not finite).
        error_n: f64,
        /// Setpoint, N.
        setpoint_n: f64,
        /// Measured support, N.
        measured_n: f64,
    },
}

/// Checks that the measured support follows the setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnloadMonitor {
    tolerance_n: f64,
    max_cycles: u32,
    cycles: u32,
}

impl UnloadMonitor {
    /// Deviations larger than `tolerance_n` for more than `max_cycles` consecutive cycles fault.
    pub fn new(tolerance_n: f64, max_cycles: u32) -> Result<Self, UnloadError> {
        if !tolerance_n.is_finite() || tolerance_n <= 0.0 {
            return Err(UnloadError::BadTolerance { tolerance_n });
        }
        Ok(Self {
            tolerance_n,
            max_cycles,
            cycles: 0,
        })
    }

    /// One cycle's check.
    pub fn check(&mut self, setpoint_n: f64, measured_n: f64) -> UnloadCheck {
        let error_n = measured_n - setpoint_n;
        if !error_n.is_finite() {
            return UnloadCheck::Fault {
                error_n,
                setpoint_n,
                measured_n,
            };
        }
        if error_n.abs() <= self.tolerance_n {
            self.cycles = 0;
            return UnloadCheck::Following { error_n };
        }
        self.cycles = self.cycles.saturating_add(1);
        if self.cycles > self.max_cycles {
            UnloadCheck::Fault {
                error_n,
                setpoint_n,
                measured_n,
            }
        } else {
            UnloadCheck::Deviating {
                error_n,
                cycles: self.cycles,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_hand_computed_points() {
        let p = UnloadProfile::new(1000.0, 10.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.supported_force_n(0.0), 1000.0);
        assert!((p.supported_force_n(5.0) - 500.0).abs() < 1e-9);
        assert_eq!(p.supported_force_n(10.0), 0.0);
        assert_eq!(p.supported_force_n(20.0), 0.0);
        assert!((p.rate_n_per_s(5.0) + 1000.0 * 1.875 / 10.0).abs() < 1e-9);
        assert_eq!(p.rate_n_per_s(0.0), 0.0);
    }

    #[test]
    fn pause_holds_and_resume_continues() {
        let p = UnloadProfile::new(450.0, 2.0).unwrap_or_else(|e| panic!("{e}"));
        let mut r = UnloadRamp::new(p);
        for _ in 0..250 {
            r.advance(0.004);
        }
        let held = r.setpoint_n();
        r.pause();
        for _ in 0..250 {
            assert_eq!(r.advance(0.004), held);
        }
        r.resume();
        for _ in 0..250 {
            r.advance(0.004);
        }
        assert!(r.is_complete());
        assert_eq!(r.setpoint_n(), 0.0);
    }

    #[test]
    fn monitor_faults_only_after_persistent_deviation() {
        let mut m = UnloadMonitor::new(20.0, 2).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            m.check(500.0, 510.0),
            UnloadCheck::Following { error_n: 10.0 }
        );
        assert_eq!(
            m.check(500.0, 530.0),
            UnloadCheck::Deviating {
                error_n: 30.0,
                cycles: 1
            }
        );
        assert_eq!(
            m.check(500.0, 530.0),
            UnloadCheck::Deviating {
                error_n: 30.0,
                cycles: 2
            }
        );
        assert!(matches!(m.check(500.0, 530.0), UnloadCheck::Fault { .. }));
        assert!(matches!(
            m.check(500.0, f64::NAN),
            UnloadCheck::Fault { .. }
        ));
        assert_eq!(
            UnloadMonitor::new(0.0, 1),
            Err(UnloadError::BadTolerance { tolerance_n: 0.0 })
        );
        assert!(matches!(
            UnloadProfile::new(-1.0, 1.0),
            Err(UnloadError::BadWeight { .. })
        ));
        assert!(matches!(
            UnloadProfile::new(1.0, f64::INFINITY),
            Err(UnloadError::BadDuration { .. })
        ));
    }
}
