//! The guiding motion a carried load allows when the robot's servo is known only within a range.
//!
//! While guiding, the sensor sees the hand's wrench minus the wrench that accelerates the load.
//! The cell adds back the inertial wrench of the *commanded* acceleration, delayed by the middle
//! of the plant's lag range (servo lag, transport delay and sensor latency together). What that
//! feed-forward misses reads as a push, and the follow law answers it. Two parts are missed:
//!
//! - **Timing.** The true lag differs from the assumed one by up to the range's width `w`. For a
//!   command whose acceleration changes at most at the jerk `j`, the sensed and the compensated
//!   accelerations then differ by at most about `w·j` (the lag error of a signal of bounded slope).
//! - **Size.** The declared rotational inertia (and, less, the calibrated mass and centre of
//!   mass) is wrong by a fraction `ε`: at the acceleration `a` that leaves `ε·M·a`.
//!
//! Each part gets half of a budget, a fraction of Fmax and Mmax, so a hand pushing at 0.8 Fmax
//! never reads above Fmax and a let-go never reads above Fmin. Solved for the limits:
//!
//! ```text
//!  j_lin ≤ b_F / (M·w),      j_lin ≤ b_M / (M·r_s·w)       a_lin: the same with ε in place of w
//!  j_ang ≤ b_M / (I·w),      j_ang ≤ b_F / (M·r_t·w)       I = λmax(I_com) + M·r_s·r_t
//! ```
//! with `r_s` the centre of mass's distance from the sensor (a linear acceleration twists the
//! sensor through it) and `r_t` its distance from the tool point (an angular acceleration about
//! the tool moves the centre of mass). The configured limits stay the upper bound; a light load
//! keeps them. The physics this encodes: a 140 kg part pushed with 24 N accelerates at about
//! 0.17 m/s², and the limits keep the arm near what that part would do if it floated.

use super::MotionLimits;
use nalgebra::{Matrix3, Vector3};

/// What the load's inertia is to the guiding limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarriedInertia {
    /// Mass of everything below the sensor, kg (calibrated).
    pub mass_kg: f64,
    /// Its centre of mass in sensor axes, m (calibrated).
    pub com_in_sensor_m: Vector3<f64>,
    /// The tool point in sensor axes, m.
    pub tool_in_sensor_m: Vector3<f64>,
    /// Rotational inertia about the centre of mass, sensor axes, kg·m² (declared).
    pub inertia_at_com_kg_m2: Matrix3<f64>,
}

/// How well the cell knows the plant and the load, and what the feed-forward may leave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidingUncertainty {
    /// Width of the lag range the guiding must hold over, s (largest minus smallest lag from a
    /// commanded acceleration to the sensor seeing it).
    pub lag_width_s: f64,
    /// Relative error of the load's inertia the guiding must hold over (0.1: ±10 %).
    pub inertia_error_fraction: f64,
    /// What the missed inertial wrench may read, N (half for timing, half for size).
    pub residual_force_n: f64,
    /// What the missed inertial torque may read, N·m.
    pub residual_torque_nm: f64,
}

/// The smaller of `limit` and `budget / size` (a zero or non-finite size leaves `limit`).
fn bounded(limit: f64, budget: f64, size: f64) -> f64 {
    let bound = budget / size;
    if size > 0.0 && bound.is_finite() && bound >= 0.0 {
        limit.min(bound)
    } else {
        limit
    }
}

/// The guiding limits for `load` under `uncertainty`, never above `configured`.
pub fn guiding_limits(
    configured: &MotionLimits,
    load: &CarriedInertia,
    uncertainty: &GuidingUncertainty,
) -> MotionLimits {
    let m = load.mass_kg.max(0.0);
    let r_s = load.com_in_sensor_m.norm();
    let r_t = (load.com_in_sensor_m - load.tool_in_sensor_m).norm();
    let lambda = load
        .inertia_at_com_kg_m2
        .symmetric_eigenvalues()
        .iter()
        .fold(0.0f64, |a, &b| a.max(b));
    let rot = lambda + m * r_s * r_t;
    let half_f = 0.5 * uncertainty.residual_force_n;
    let half_m = 0.5 * uncertainty.residual_torque_nm;
    let (w, e) = (uncertainty.lag_width_s, uncertainty.inertia_error_fraction);
    let mut out = *configured;
    let lin = &mut out.linear;
    lin.jerk_max = bounded(lin.jerk_max, half_f, m * w);
    lin.jerk_max = bounded(lin.jerk_max, half_m, m * r_s * w);
    lin.accel_max = bounded(lin.accel_max, half_f, m * e);
    lin.accel_max = bounded(lin.accel_max, half_m, m * r_s * e);
    let ang = &mut out.angular;
    ang.jerk_max = bounded(ang.jerk_max, half_m, rot * w);
    ang.jerk_max = bounded(ang.jerk_max, half_f, m * r_t * w);
    ang.accel_max = bounded(ang.accel_max, half_m, rot * e);
    ang.accel_max = bounded(ang.accel_max, half_f, m * r_t * e);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Thresholds;

    fn uncertainty() -> GuidingUncertainty {
        GuidingUncertainty {
            lag_width_s: 0.05,
            inertia_error_fraction: 0.1,
            residual_force_n: 4.0,
            residual_torque_nm: 0.8,
        }
    }

    fn point_mass(mass_kg: f64, com_z_m: f64) -> CarriedInertia {
        CarriedInertia {
            mass_kg,
            com_in_sensor_m: Vector3::new(0.0, 0.0, com_z_m),
            tool_in_sensor_m: Vector3::zeros(),
            inertia_at_com_kg_m2: Matrix3::zeros(),
        }
    }

    #[test]
    fn no_load_keeps_the_configured_limits() {
        let configured = MotionLimits::from(&Thresholds::default());
        let limits = guiding_limits(&configured, &point_mass(0.0, 0.0), &uncertainty());
        assert_eq!(limits, configured);
    }

    #[test]
    fn a_heavy_load_at_the_sensor_is_bounded_by_the_force_budget() {
        let configured = MotionLimits::from(&Thresholds::default());
        let limits = guiding_limits(&configured, &point_mass(100.0, 0.0), &uncertainty());
        // 2 N / (100 kg · 0.05 s) and 2 N / (100 kg · 0.1).
        assert!((limits.linear.jerk_max - 0.4).abs() < 1e-12, "{limits:?}");
        assert!((limits.linear.accel_max - 0.2).abs() < 1e-12, "{limits:?}");
        // A point mass at the sensor and the tool has no rotational inertia to bound.
        assert_eq!(limits.angular, configured.angular);
    }

    #[test]
    fn a_lever_bounds_the_linear_and_the_angular_channel_by_the_torque_budget() {
        let configured = MotionLimits::from(&Thresholds::default());
        let mut load = point_mass(100.0, 0.2);
        load.inertia_at_com_kg_m2 = Matrix3::from_diagonal(&Vector3::new(18.0, 18.0, 36.0));
        let limits = guiding_limits(&configured, &load, &uncertainty());
        // 0.4 N·m / (100 kg · 0.2 m · 0.05 s) = 0.4 m/s³ (equal to the force bound here).
        assert!((limits.linear.jerk_max - 0.4).abs() < 1e-12, "{limits:?}");
        // 0.4 N·m / ((36 + 100 · 0.2 · 0.2) kg·m² · 0.05 s).
        let rot = 36.0 + 4.0;
        assert!((limits.angular.jerk_max - 0.4 / (rot * 0.05)).abs() < 1e-12);
        assert!((limits.angular.accel_max - 0.4 / (rot * 0.1)).abs() < 1e-12);
        // What the feed-forward can miss stays within the budget at these limits.
        let missed_torque = rot * (0.05 * limits.angular.jerk_max + 0.1 * limits.angular.accel_max);
        assert!(missed_torque <= 0.8 + 1e-12, "{missed_torque}");
    }

    #[test]
    fn non_finite_input_keeps_the_configured_limits() {
        let configured = MotionLimits::from(&Thresholds::default());
        let mut load = point_mass(f64::NAN, 0.2);
        load.com_in_sensor_m.x = f64::INFINITY;
        let limits = guiding_limits(&configured, &load, &uncertainty());
        assert!(limits.linear.jerk_max <= configured.linear.jerk_max);
        assert!(limits.linear.jerk_max.is_finite() && limits.angular.accel_max.is_finite());
    }
}
