//! The settings of force following, with the paper's defaults and a precise `validate()`.
//!
//! The server loads a [`Thresholds`] from configuration, validates it once, and hands it to the cell
//! thread, which builds its filter, dead band, follow law and twist limiter from it
//! ([`crate::filter`], [`crate::follow`]). A [`SettingsError`] names the field, its value and what is
//! allowed, so the operator sees exactly what to fix.

use crate::follow::AxisLocks;

/// Thresholds and limits of force following. Defaults are the paper's (Liu et al. 2020, sec. 2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Thresholds {
    /// Below this external force (N) the arm does not translate. Paper: 10 N.
    pub force_min_n: f64,
    /// At this force (N) translation reaches `linear_speed_max_m_per_s`; above it, stop. Paper: 30 N.
    pub force_max_n: f64,
    /// Below this external torque (N·m) the arm does not rotate. Paper: 2 N·m.
    pub torque_min_nm: f64,
    /// At this torque (N·m) rotation reaches `angular_speed_max_rad_per_s`; above it, stop. Paper: 5 N·m.
    pub torque_max_nm: f64,
    /// Calibration validity factor k: the fit's sigma must be at most k·Fmin (k·Mmin for
    /// torque). 0 < k < 1; paper: 0.5.
    pub fit_sigma_factor_k: f64,
    /// Calibration validity: smallest accepted correlation coefficient R. Paper: 0.95.
    pub fit_min_correlation: f64,
    /// Translation speed at Fmax, m/s. Default 0.25 m/s.
    pub linear_speed_max_m_per_s: f64,
    /// Rotation speed at Mmax, rad/s. Default 30 deg/s.
    pub angular_speed_max_rad_per_s: f64,
    /// Cutoff of the hand-wrench low-pass, Hz. Default 15 Hz.
    pub filter_cutoff_hz: f64,
    /// Dead-band hysteresis on force, N: motion engages above Fmin + h and the gate releases
    /// below Fmin − h. Default 1 N (two sensor resolution steps).
    pub deadband_hysteresis_n: f64,
    /// Dead-band hysteresis on torque, N·m. Default 0.4 N·m.
    pub deadband_hysteresis_nm: f64,
    /// Time the dead band takes to fade its gate in or out, s (no step at its edge). Default 0.1 s.
    pub deadband_fade_s: f64,
    /// Largest linear acceleration of the commanded twist, m/s². Default 0.5 m/s².
    pub linear_accel_max_m_per_s2: f64,
    /// Largest linear jerk of the commanded twist, m/s³. Default 5 m/s³.
    pub linear_jerk_max_m_per_s3: f64,
    /// Largest angular acceleration, rad/s². Default 60 deg/s².
    pub angular_accel_max_rad_per_s2: f64,
    /// Largest angular jerk, rad/s³. Default 600 deg/s³.
    pub angular_jerk_max_rad_per_s3: f64,
    /// Which axes may move.
    pub locks: AxisLocks,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            force_min_n: 10.0,
            force_max_n: 30.0,
            torque_min_nm: 2.0,
            torque_max_nm: 5.0,
            fit_sigma_factor_k: 0.5,
            fit_min_correlation: 0.95,
            linear_speed_max_m_per_s: 0.25,
            angular_speed_max_rad_per_s: 30f64.to_radians(),
            filter_cutoff_hz: 15.0,
            deadband_hysteresis_n: 1.0,
            deadband_hysteresis_nm: 0.4,
            deadband_fade_s: 0.1,
            linear_accel_max_m_per_s2: 0.5,
            linear_jerk_max_m_per_s3: 5.0,
            angular_accel_max_rad_per_s2: 60f64.to_radians(),
            angular_jerk_max_rad_per_s3: 600f64.to_radians(),
            locks: AxisLocks::default(),
        }
    }
}

/// Why a [`Thresholds`] was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// NaN or infinite.
    #[error("{field} is {value}, must be a finite number")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// Outside its allowed range.
    #[error("{field} is {value}, allowed is {min} < {field} <= {max}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Exclusive lower bound.
        min: f64,
        /// Inclusive upper bound.
        max: f64,
    },
    /// Negative or above its maximum, where zero is allowed.
    #[error("{field} is {value}, allowed is 0 <= {field} <= {max}")]
    OutOfRangeOrNegative {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Inclusive upper bound.
        max: f64,
    },
    /// Two fields in the wrong order.
    #[error("{lower_field} ({lower}) must be less than {upper_field} ({upper})")]
    NotLess {
        /// The field that must be smaller.
        lower_field: &'static str,
        /// Its value.
        lower: f64,
        /// The field that must be larger.
        upper_field: &'static str,
        /// Its value.
        upper: f64,
    },
}

fn check(field: &'static str, value: f64, min: f64, max: f64) -> Result<(), SettingsError> {
    if !value.is_finite() {
        return Err(SettingsError::NotFinite { field, value });
    }
    if value <= min || value > max {
        return Err(SettingsError::OutOfRange {
            field,
            value,
            min,
            max,
        });
    }
    Ok(())
}

fn check_nonneg(field: &'static str, value: f64, max: f64) -> Result<(), SettingsError> {
    if !value.is_finite() {
        return Err(SettingsError::NotFinite { field, value });
    }
    if !(0.0..=max).contains(&value) {
        return Err(SettingsError::OutOfRangeOrNegative { field, value, max });
    }
    Ok(())
}

fn less(lf: &'static str, lower: f64, uf: &'static str, upper: f64) -> Result<(), SettingsError> {
    if lower < upper {
        Ok(())
    } else {
        Err(SettingsError::NotLess {
            lower_field: lf,
            lower,
            upper_field: uf,
            upper,
        })
    }
}

impl Thresholds {
    /// Checks every field: finite, in its physical range, and the pairs in order
    /// (Fmin < Fmax, Mmin < Mmax, hysteresis below the lower threshold, 0 < k < 1).
    pub fn validate(&self) -> Result<(), SettingsError> {
        // Ranges: the Omega191 measures ±7200 N / ±1400 N·m; the KR 300 is a large, slow guide.
        check("force_min_n", self.force_min_n, 0.0, 7200.0)?;
        check("force_max_n", self.force_max_n, 0.0, 7200.0)?;
        less(
            "force_min_n",
            self.force_min_n,
            "force_max_n",
            self.force_max_n,
        )?;
        check("torque_min_nm", self.torque_min_nm, 0.0, 1400.0)?;
        check("torque_max_nm", self.torque_max_nm, 0.0, 1400.0)?;
        less(
            "torque_min_nm",
            self.torque_min_nm,
            "torque_max_nm",
            self.torque_max_nm,
        )?;
        check("fit_sigma_factor_k", self.fit_sigma_factor_k, 0.0, 1.0)?;
        less("fit_sigma_factor_k", self.fit_sigma_factor_k, "1", 1.0)?;
        check("fit_min_correlation", self.fit_min_correlation, 0.0, 1.0)?;
        check(
            "linear_speed_max_m_per_s",
            self.linear_speed_max_m_per_s,
            0.0,
            1.0,
        )?;
        check(
            "angular_speed_max_rad_per_s",
            self.angular_speed_max_rad_per_s,
            0.0,
            90f64.to_radians(),
        )?;
        check("filter_cutoff_hz", self.filter_cutoff_hz, 0.0, 1000.0)?;
        check_nonneg("deadband_hysteresis_n", self.deadband_hysteresis_n, 7200.0)?;
        less(
            "deadband_hysteresis_n",
            self.deadband_hysteresis_n,
            "force_min_n",
            self.force_min_n,
        )?;
        check_nonneg(
            "deadband_hysteresis_nm",
            self.deadband_hysteresis_nm,
            1400.0,
        )?;
        less(
            "deadband_hysteresis_nm",
            self.deadband_hysteresis_nm,
            "torque_min_nm",
            self.torque_min_nm,
        )?;
        check("deadband_fade_s", self.deadband_fade_s, 0.0, 5.0)?;
        check(
            "linear_accel_max_m_per_s2",
            self.linear_accel_max_m_per_s2,
            0.0,
            10.0,
        )?;
        check(
            "linear_jerk_max_m_per_s3",
            self.linear_jerk_max_m_per_s3,
            0.0,
            1000.0,
        )?;
        check(
            "angular_accel_max_rad_per_s2",
            self.angular_accel_max_rad_per_s2,
            0.0,
            20.0,
        )?;
        check(
            "angular_jerk_max_rad_per_s3",
            self.angular_jerk_max_rad_per_s3,
            0.0,
            2000.0,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_defaults_are_valid() {
        let t = Thresholds::default();
        assert_eq!((t.force_min_n, t.force_max_n), (10.0, 30.0));
        assert_eq!((t.torque_min_nm, t.torque_max_nm), (2.0, 5.0));
        assert_eq!(t.fit_sigma_factor_k, 0.5);
        assert_eq!(t.validate(), Ok(()));
    }

    #[test]
    fn each_kind_of_mistake_names_the_field_and_value() {
        let t = Thresholds {
            force_min_n: 40.0,
            ..Thresholds::default()
        };
        assert_eq!(
            t.validate(),
            Err(SettingsError::NotLess {
                lower_field: "force_min_n",
                lower: 40.0,
                upper_field: "force_max_n",
                upper: 30.0
            })
        );
        let t = Thresholds {
            torque_max_nm: 1.0,
            ..Thresholds::default()
        };
        assert!(matches!(
            t.validate(),
            Err(SettingsError::NotLess {
                upper_field: "torque_max_nm",
                ..
            })
        ));
        let t = Thresholds {
            fit_sigma_factor_k: 1.0,
            ..Thresholds::default()
        };
        assert!(matches!(
            t.validate(),
            Err(SettingsError::NotLess {
                lower_field: "fit_sigma_factor_k",
                ..
            })
        ));
        let t = Thresholds {
            fit_sigma_factor_k: 0.0,
            ..Thresholds::default()
        };
        let e = t.validate();
        assert!(matches!(
            e,
            Err(SettingsError::OutOfRange {
                field: "fit_sigma_factor_k",
                ..
            })
        ));
        let t = Thresholds {
            linear_speed_max_m_per_s: f64::NAN,
            ..Thresholds::default()
        };
        let msg = t
            .validate()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(
            msg,
            "linear_speed_max_m_per_s is NaN, must be a finite number"
        );
        let t = Thresholds {
            deadband_hysteresis_n: 10.0,
            ..Thresholds::default()
        };
        assert!(matches!(
            t.validate(),
            Err(SettingsError::NotLess {
                lower_field: "deadband_hysteresis_n",
                ..
            })
        ));
        let t = Thresholds {
            filter_cutoff_hz: -1.0,
            ..Thresholds::default()
        };
        let msg = t
            .validate()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(
            msg,
            "filter_cutoff_hz is -1, allowed is 0 < filter_cutoff_hz <= 1000"
        );
    }
}
