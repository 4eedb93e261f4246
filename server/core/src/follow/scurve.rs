//! The S-curve of the follow law: speed as a function of wrench magnitude.
//!
//! Zero up to `x_min`, then the quintic "smootherstep" `s(u) = 10u³ − 15u⁴ + 6u⁵` with
//! `u = (x − x_min)/(x_max − x_min)` up to `y_max` at `x_max`. Value, slope and curvature are
//! continuous at both ends (slope and curvature are zero there), so estimate errors near `x_min`
//! give almost no motion, and a hand that pushes harder never makes the speed jump. Above `x_max`
//! the follow law requests a stop ([`super::FollowLaw`]); the curve itself saturates at `y_max`.
//! The browser draws the curve with [`SCurve::value`].

/// One S-curve (force → m/s, or torque → rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SCurve {
    /// Magnitude below which the output is zero (Fmin or Mmin).
    pub x_min: f64,
    /// Magnitude at which the output reaches `y_max` (Fmax or Mmax).
    pub x_max: f64,
    /// Output at and above `x_max` (v_max or ω_max).
    pub y_max: f64,
}

impl SCurve {
    fn u(&self, x: f64) -> f64 {
        ((x - self.x_min) / (self.x_max - self.x_min)).clamp(0.0, 1.0)
    }

    /// The output at magnitude `x`. Non-finite `x` gives 0.
    pub fn value(&self, x: f64) -> f64 {
        if !x.is_finite() {
            return 0.0;
        }
        let u = self.u(x);
        self.y_max * u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    }

    /// The slope d(output)/dx at `x` (0 outside `x_min..x_max`).
    pub fn slope(&self, x: f64) -> f64 {
        if !x.is_finite() || x <= self.x_min || x >= self.x_max {
            return 0.0;
        }
        let u = self.u(x);
        self.y_max * 30.0 * u * u * (1.0 - u) * (1.0 - u) / (self.x_max - self.x_min)
    }

    /// The largest slope of the curve (at the middle: 15/8 · y_max / (x_max − x_min)).
    pub fn max_slope(&self) -> f64 {
        1.875 * self.y_max / (self.x_max - self.x_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_points_of_the_paper_curve() {
        let c = SCurve {
            x_min: 10.0,
            x_max: 30.0,
            y_max: 0.25,
        };
        assert_eq!(c.value(0.0), 0.0);
        assert_eq!(c.value(10.0), 0.0);
        assert!((c.value(20.0) - 0.125).abs() < 1e-15);
        assert!((c.value(30.0) - 0.25).abs() < 1e-15);
        assert!((c.value(100.0) - 0.25).abs() < 1e-15);
        // u = 0.25: s = 10/64 - 15/256 + 6/1024 = 0.103515625.
        assert!((c.value(15.0) - 0.25 * 0.103_515_625).abs() < 1e-15);
        assert!((c.slope(20.0) - c.max_slope()).abs() < 1e-15);
        assert_eq!(c.value(f64::NAN), 0.0);
    }
}
