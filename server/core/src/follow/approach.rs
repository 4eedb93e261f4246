//! The approach slow-down: close to a mounting face the guided part moves no faster than its gap
//! to the face allows.
//!
//! ```text
//!  cap(gap) = max(contact_speed, (gap − contact_gap) / slow_time)      m, m/s
//! ```
//! A technician lands a 100 kg part on a structure slowly: the part's speed falls with its gap
//! to the face, so it arrives where contact can begin (`contact_gap`: the locating pins' tips,
//! plus a margin) at a crawl whatever the hand does, and goes onto the pins' lead-ins and down
//! them to the face at `contact_speed`. A lead-in's cone is stiff (hundreds of N per mm): met at
//! 10 mm/s its reaction rises past Fmax within a few cycles, faster than the follow law and the
//! servo can answer; met at 0.5 mm/s it rises slowly enough, on most servos, that the hand's push,
//! turned by the cone, slides the hole across onto the pin (`control_sim_approach` in the cell
//! tests measures it). The cap is applied to the follow law's target before the acceleration and jerk
//! limiter, so it slows the part along the limiter's S-curve, never with a step. Rotation is
//! capped so the part's farthest corner (its lever) moves no faster than the cap.

/// The slow-down's two numbers (from `[cell] approach_slow_time_s` and
/// `approach_contact_speed_mm_per_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ApproachSlowdown {
    /// The gap beyond `contact_gap_m` divided by this is the speed cap, s (0: no slow-down).
    pub slow_time_s: f64,
    /// Below this gap contact can begin (the pins' length plus a margin): the cap is the
    /// contact speed, m.
    pub contact_gap_m: f64,
    /// The cap never falls below this, m/s (the speed at which the part meets the face).
    pub contact_speed_m_per_s: f64,
    /// Within the contact gap the torque limit on the external wrench is this instead of Mmax
    /// (when larger), N·m: a pin's lead-in met before the other's acts on the pins' lever.
    pub contact_torque_max_nm: f64,
}

impl ApproachSlowdown {
    /// No slow-down.
    pub const OFF: Self = Self {
        slow_time_s: 0.0,
        contact_gap_m: 0.0,
        contact_speed_m_per_s: 0.0,
        contact_torque_max_nm: 0.0,
    };

    /// True within the contact gap of a mounting face (the slow-down on).
    pub fn in_contact_zone(&self, gap_m: f64) -> bool {
        self.slow_time_s > 0.0 && gap_m.is_finite() && gap_m <= self.contact_gap_m
    }

    /// The speed cap at a gap of `gap_m` to the nearest mounting face, m/s (infinite when off
    /// or the gap is not finite).
    pub fn speed_cap_m_per_s(&self, gap_m: f64) -> f64 {
        if !(self.slow_time_s > 0.0 && gap_m.is_finite()) {
            return f64::INFINITY;
        }
        ((gap_m - self.contact_gap_m).max(0.0) / self.slow_time_s).max(self.contact_speed_m_per_s)
    }

    /// The rotation speed cap for a part whose farthest point is `lever_m` from the tool
    /// centre point, rad/s.
    pub fn turn_cap_rad_per_s(&self, gap_m: f64, lever_m: f64) -> f64 {
        self.speed_cap_m_per_s(gap_m) / lever_m.max(1e-3)
    }
}

impl Default for ApproachSlowdown {
    /// 2 s, 25 mm, 0.5 mm/s and 20 N·m (the configuration's defaults).
    fn default() -> Self {
        Self {
            slow_time_s: 2.0,
            contact_gap_m: 0.025,
            contact_speed_m_per_s: 0.5e-3,
            contact_torque_max_nm: 20.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_falls_with_the_gap_down_to_the_contact_speed() {
        let s = ApproachSlowdown::default();
        assert!((s.speed_cap_m_per_s(0.525) - 0.25).abs() < 1e-12);
        assert!((s.speed_cap_m_per_s(0.045) - 0.010).abs() < 1e-12);
        assert_eq!(s.speed_cap_m_per_s(0.026), 0.5e-3);
        assert_eq!(s.speed_cap_m_per_s(0.020), 0.5e-3);
        assert_eq!(s.speed_cap_m_per_s(-0.005), 0.5e-3);
        assert_eq!(s.speed_cap_m_per_s(f64::NAN), f64::INFINITY);
        assert_eq!(ApproachSlowdown::OFF.speed_cap_m_per_s(0.0), f64::INFINITY);
        assert!((s.turn_cap_rad_per_s(0.045, 2.0) - 0.005).abs() < 1e-12);
    }
}
