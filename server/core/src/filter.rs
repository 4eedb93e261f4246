//! Pre-processing of the hand wrench (the paper's "future work"): a low-pass and a dead band.
//!
//! Per cycle: external wrench (gravity and inertia already removed) → [`LowPass`] (first-order,
//! exact discretisation for the sample's period, so it works at 7 kHz sensor rate or 250 Hz robot
//! rate) → [`DeadBand`] → follow law. (Filter after compensation, not the raw reading: see
//! [`crate::chain`].) The dead band gates force and torque separately with hysteresis:
//! a gate engages above `engage`, releases below `release`, and its gain fades between 0 and 1
//! over `fade_s`, so the output never steps at either edge. Nothing here allocates.

use crate::{Thresholds, Wrench};

/// Why a filter refused a sample or a setting.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The sample had a NaN or infinite component; the filter state was left unchanged.
    #[error("wrench sample is not finite; filter state kept")]
    NonFiniteSample,
    /// The sample period was not a positive finite number.
    #[error("sample period is {dt_s} s, must be finite and > 0")]
    BadPeriod {
        /// The period given, s.
        dt_s: f64,
    },
    /// The cutoff was not a positive finite number.
    #[error("cutoff is {cutoff_hz} Hz, must be finite and > 0")]
    BadCutoff {
        /// The cutoff given, Hz.
        cutoff_hz: f64,
    },
}

/// A first-order low-pass on all six components: `y += α (x − y)`, `α = 1 − exp(−2π f_c dt)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    cutoff_hz: f64,
    state: Option<Wrench>,
}

impl LowPass {
    /// A low-pass with this cutoff (Hz). No reading yet: the first sample passes through.
    pub fn new(cutoff_hz: f64) -> Result<Self, FilterError> {
        if !cutoff_hz.is_finite() || cutoff_hz <= 0.0 {
            return Err(FilterError::BadCutoff { cutoff_hz });
        }
        Ok(Self {
            cutoff_hz,
            state: None,
        })
    }

    /// The cutoff, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Filters one sample taken `dt_s` after the previous one.
    pub fn update(&mut self, sample: &Wrench, dt_s: f64) -> Result<Wrench, FilterError> {
        if !sample.is_finite() {
            return Err(FilterError::NonFiniteSample);
        }
        if !dt_s.is_finite() || dt_s <= 0.0 {
            return Err(FilterError::BadPeriod { dt_s });
        }
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * self.cutoff_hz * dt_s).exp();
        let y = match self.state {
            None => *sample,
            Some(y) => y + (*sample - y) * alpha,
        };
        self.state = Some(y);
        Ok(y)
    }

    /// The last output, or `None` before the first sample.
    pub fn value(&self) -> Option<Wrench> {
        self.state
    }

    /// Forgets the state (e.g. after re-zeroing the sensor).
    pub fn reset(&mut self) {
        self.state = None;
    }
}

/// Thresholds of the dead band.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DeadBandSettings {
    /// The force gate opens when |F| rises above this, N.
    pub force_engage_n: f64,
    /// The force gate closes when |F| falls below this, N.
    pub force_release_n: f64,
    /// The torque gate opens when |M| rises above this, N·m.
    pub torque_engage_nm: f64,
    /// The torque gate closes when |M| falls below this, N·m.
    pub torque_release_nm: f64,
    /// Time for a gate's gain to go from 0 to 1 (or back), s.
    pub fade_s: f64,
}

impl From<&Thresholds> for DeadBandSettings {
    /// Engage at Fmin + h, release at Fmin − h (likewise for torque).
    fn from(t: &Thresholds) -> Self {
        Self {
            force_engage_n: t.force_min_n + t.deadband_hysteresis_n,
            force_release_n: t.force_min_n - t.deadband_hysteresis_n,
            torque_engage_nm: t.torque_min_nm + t.deadband_hysteresis_nm,
            torque_release_nm: t.torque_min_nm - t.deadband_hysteresis_nm,
            fade_s: t.deadband_fade_s,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Gate {
    engaged: bool,
    gain: f64,
}

impl Gate {
    fn update(&mut self, magnitude: f64, engage: f64, release: f64, step: f64) -> f64 {
        if magnitude > engage {
            self.engaged = true;
        } else if magnitude < release {
            self.engaged = false;
        }
        let target = if self.engaged { 1.0 } else { 0.0 };
        self.gain += (target - self.gain).clamp(-step, step);
        self.gain
    }
}

/// A dead band with hysteresis and a faded (step-free) gate, on force and torque separately.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadBand {
    settings: DeadBandSettings,
    force: Gate,
    torque: Gate,
}

impl DeadBand {
    /// A closed dead band with these settings.
    pub fn new(settings: DeadBandSettings) -> Self {
        Self {
            settings,
            force: Gate::default(),
            torque: Gate::default(),
        }
    }

    /// Gates one wrench, `dt_s` after the previous one. A non-finite wrench or period closes both
    /// gates at once and gives zero (the caller treats it as a fault).
    pub fn update(&mut self, wrench: &Wrench, dt_s: f64) -> Wrench {
        if !wrench.is_finite() || !dt_s.is_finite() || dt_s < 0.0 {
            self.reset();
            return Wrench::ZERO;
        }
        let s = &self.settings;
        let step = if s.fade_s > 0.0 { dt_s / s.fade_s } else { 1.0 };
        let gf = self.force.update(
            wrench.force.norm(),
            s.force_engage_n,
            s.force_release_n,
            step,
        );
        let gt = self.torque.update(
            wrench.torque.norm(),
            s.torque_engage_nm,
            s.torque_release_nm,
            step,
        );
        Wrench::new(wrench.force * gf, wrench.torque * gt)
    }

    /// The gates' gains (force, torque), each in 0..=1.
    pub fn gains(&self) -> (f64, f64) {
        (self.force.gain, self.torque.gain)
    }

    /// Closes both gates at once.
    pub fn reset(&mut self) {
        self.force = Gate::default();
        self.torque = Gate::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn fx(x: f64) -> Wrench {
        Wrench::new(Vector3::new(x, 0.0, 0.0), Vector3::zeros())
    }

    #[test]
    fn low_pass_step_response_is_one_minus_exp() {
        let mut lp = LowPass::new(10.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(lp.value(), None);
        lp.update(&fx(0.0), 0.001).ok();
        let mut y = Wrench::ZERO;
        for _ in 0..16 {
            y = lp.update(&fx(1.0), 0.001).unwrap_or_default();
        }
        // After t = 16 ms with tau = 1/(2 pi 10) s: 1 - exp(-t/tau).
        let expected = 1.0 - (-0.016 * 2.0 * std::f64::consts::PI * 10.0).exp();
        assert!((y.force.x - expected).abs() < 1e-12);
    }

    #[test]
    fn low_pass_refuses_nan_and_keeps_its_state() {
        let mut lp = LowPass::new(10.0).unwrap_or_else(|e| panic!("{e}"));
        lp.update(&fx(5.0), 0.004).ok();
        assert_eq!(
            lp.update(&fx(f64::NAN), 0.004),
            Err(FilterError::NonFiniteSample)
        );
        assert_eq!(
            lp.update(&fx(5.0), 0.0),
            Err(FilterError::BadPeriod { dt_s: 0.0 })
        );
        assert_eq!(lp.value(), Some(fx(5.0)));
        assert_eq!(
            LowPass::new(0.0),
            Err(FilterError::BadCutoff { cutoff_hz: 0.0 })
        );
    }

    #[test]
    fn dead_band_has_hysteresis_and_fades() {
        let t = Thresholds::default();
        let mut db = DeadBand::new(DeadBandSettings::from(&t));
        // 10.5 N: between release (9) and engage (11): stays closed.
        for _ in 0..100 {
            assert_eq!(db.update(&fx(10.5), 0.004), Wrench::ZERO);
        }
        // 12 N engages; the gain fades in at dt / fade = 0.04 per step.
        let first = db.update(&fx(12.0), 0.004);
        assert!((first.force.x - 12.0 * 0.04).abs() < 1e-12);
        for _ in 0..30 {
            db.update(&fx(12.0), 0.004);
        }
        assert_eq!(db.gains().0, 1.0);
        // Back to 10.5 N: stays open (hysteresis).
        assert_eq!(db.update(&fx(10.5), 0.004), fx(10.5));
        // 8 N releases, fading out, not stepping.
        let out = db.update(&fx(8.0), 0.004);
        assert!((out.force.x - 8.0 * 0.96).abs() < 1e-12);
    }
}
