//! The technician's hands, through the API's virtual hand (`POST /api/sim/hand`): steering the
//! carried part to a pose the way a careful person does. The person knows how the part answers
//! a push (the follow law's S-curve, from the settings in force), wants it to move the faster
//! the farther it has to go and to slow down near the goal, builds the push up and takes it
//! away gradually (no blows: a 100 kg part's inertia would answer them), pushes a little harder
//! when the part does not move as expected, and keeps the hand on it between looks.
//!
//! Data flow, every [`STEER_PERIOD`]: `GET /api/state` (tool pose, server time) ─▶ pose error to
//! the target ─▶ wanted speed (error / [`SETTLE_TIME_S`], capped) ─▶ the push that gives it
//! ([`HandWindow::force_for_speed`], the inverse S-curve, plus a bias learnt from the measured
//! progress) ─▶ rate-limited change of the hand's force and torque ([`Hand`]) ─▶
//! `POST /api/sim/hand` held for [`HOLD_PERIODS`] periods (so the push never gaps) ─▶ repeat
//! until within tolerance and still there at standstill, then hands off.

use crate::ScenarioError;
use crate::client::Api;
use featherlift_core::rotation_from_abc_deg;
use featherlift_protocol::WirePose;
use featherlift_protocol::settings::Settings;
use featherlift_protocol::telemetry::TelemetryFrame;
use nalgebra::{UnitQuaternion, Vector3};
use std::time::Duration;

/// How often the steering looks and pushes again.
pub const STEER_PERIOD: Duration = Duration::from_millis(80);
/// Each push is held this many periods, so a late look never leaves the part without a hand.
pub const HOLD_PERIODS: u64 = 3;
/// The wanted speed is the remaining error over this time: the part slows down near the goal.
pub const SETTLE_TIME_S: f64 = 1.5;
/// How fast the hand's force may change, N/s (a person builds up a push over about a second).
pub const FORCE_RATE_N_PER_S: f64 = 12.0;
/// How fast the hand's torque may change, N·m/s.
pub const TORQUE_RATE_NM_PER_S: f64 = 2.5;

/// Points of the part that must come over their places within a tolerance sideways to a
/// direction: the holes' mouths over the pins' tips (the attitude error times the holes' lever
/// counts there, which a tolerance on the tool alone misses).
#[derive(Debug, Clone, PartialEq)]
pub struct Holes {
    /// The points in the tool frame, mm (at the target pose they sit on their places).
    pub in_tool_mm: Vec<Vector3<f64>>,
    /// The direction along which an offset does not count (the face's normal), base frame.
    pub normal_in_base: Vector3<f64>,
    /// The largest sideways offset of any point, mm.
    pub tolerance_mm: f64,
}

impl Holes {
    /// The largest sideways offset of the points (mm) with the tool at `position_mm`,
    /// `rotation` against the target's `target_mm`, `target_rotation`.
    pub fn worst_offset_mm(
        &self,
        position_mm: &Vector3<f64>,
        rotation: &UnitQuaternion<f64>,
        target_mm: &Vector3<f64>,
        target_rotation: &UnitQuaternion<f64>,
    ) -> f64 {
        let n = self.normal_in_base.normalize();
        self.in_tool_mm
            .iter()
            .map(|q| {
                let now = position_mm + rotation * q;
                let wanted = target_mm + target_rotation * q;
                let d = now - wanted;
                (d - n * d.dot(&n)).norm()
            })
            .fold(0.0, f64::max)
    }
}

/// A pose to steer the tool to, base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Tool position, mm.
    pub position_mm: Vector3<f64>,
    /// Tool orientation.
    pub rotation: UnitQuaternion<f64>,
    /// Position tolerance, mm.
    pub tolerance_mm: f64,
    /// Attitude tolerance, deg.
    pub tolerance_deg: f64,
    /// Points that must also come over their places (the holes over the pins).
    pub holes: Option<Holes>,
}

impl Target {
    /// True when the tool at `position_mm`, `rotation` is within every tolerance; the
    /// position and attitude errors (mm, deg) and the worst hole offset (mm, 0 without holes).
    pub fn reached(
        &self,
        position_mm: &Vector3<f64>,
        rotation: &UnitQuaternion<f64>,
    ) -> (bool, f64, f64, f64) {
        let mm = (self.position_mm - position_mm).norm();
        let deg = (self.rotation * rotation.inverse()).angle().to_degrees();
        let holes_mm = self.holes.as_ref().map_or(0.0, |h| {
            h.worst_offset_mm(position_mm, rotation, &self.position_mm, &self.rotation)
        });
        let holes_ok = self
            .holes
            .as_ref()
            .is_none_or(|h| holes_mm <= h.tolerance_mm);
        (
            mm <= self.tolerance_mm && deg <= self.tolerance_deg && holes_ok,
            mm,
            deg,
            holes_mm,
        )
    }
}

/// What the hand knows of the follow law (from the settings in force: the paper's 10..30 N,
/// 2..5 N·m) and how hard it is willing to push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandWindow {
    /// Fmin, N: the S-curve starts here.
    pub force_min_n: f64,
    /// Fmax, N: the stop limit.
    pub force_max_n: f64,
    /// The dead band's release level (Fmin − hysteresis), N: below it nothing moves.
    pub force_idle_n: f64,
    /// Smallest push the hand uses, N: past the dead band's engage level (Fmin + hysteresis)
    /// by a margin for the estimate's noise.
    pub force_floor_n: f64,
    /// Largest push the hand uses, N: well below the stop limit.
    pub force_cap_n: f64,
    /// Mmin, N·m.
    pub torque_min_nm: f64,
    /// Mmax, N·m.
    pub torque_max_nm: f64,
    /// The dead band's release level for torque, N·m.
    pub torque_idle_nm: f64,
    /// Smallest twist used, N·m.
    pub torque_floor_nm: f64,
    /// Largest twist used, N·m.
    pub torque_cap_nm: f64,
    /// The S-curve's top speed, m/s.
    pub linear_speed_max_m_per_s: f64,
    /// The S-curve's top rotation rate, rad/s.
    pub angular_speed_max_rad_per_s: f64,
}

impl HandWindow {
    /// From the thresholds in force. The cap is 40 % of the way from Fmin to Fmax (18 N of the
    /// paper's 10..30 N) and 35 % from Mmin to Mmax (3.05 N·m of 2..5 N·m); the floors are 0.8 N and 0.15 N·m past the engage levels: the estimate's noise
    /// (about ±1 N while moving) and the residual inertial wrench stay far from the stop limit.
    pub fn from_settings(settings: &Settings) -> HandWindow {
        let (f0, f1) = (settings.force_min_n, settings.force_max_n);
        let (t0, t1) = (settings.torque_min_nm, settings.torque_max_nm);
        let force_floor_n = f0 + settings.deadband_hysteresis_n + 0.8;
        let torque_floor_nm = t0 + settings.deadband_hysteresis_nm + 0.15;
        HandWindow {
            force_min_n: f0,
            force_max_n: f1,
            force_idle_n: (f0 - settings.deadband_hysteresis_n).max(0.0),
            force_floor_n,
            force_cap_n: (f0 + 0.4 * (f1 - f0)).max(force_floor_n),
            torque_min_nm: t0,
            torque_max_nm: t1,
            torque_idle_nm: (t0 - settings.deadband_hysteresis_nm).max(0.0),
            torque_floor_nm,
            torque_cap_nm: (t0 + 0.35 * (t1 - t0)).max(torque_floor_nm),
            linear_speed_max_m_per_s: settings.linear_speed_max_mm_per_s / 1000.0,
            angular_speed_max_rad_per_s: settings.angular_speed_max_deg_per_s.to_radians(),
        }
    }

    /// The push (N) under which the part moves at `speed_m_per_s` with the guiding's
    /// `speed_scale`, clamped to the hand's floor and cap.
    pub fn force_for_speed(&self, speed_m_per_s: f64, speed_scale: f64) -> f64 {
        let fraction = speed_m_per_s / (self.linear_speed_max_m_per_s * speed_scale);
        let force = self.force_min_n
            + inverse_smootherstep(fraction) * (self.force_max_n - self.force_min_n);
        force.clamp(self.force_floor_n, self.force_cap_n)
    }

    /// The twist (N·m) under which the part turns at `rate_rad_per_s`, clamped likewise.
    pub fn torque_for_rate(&self, rate_rad_per_s: f64, speed_scale: f64) -> f64 {
        let fraction = rate_rad_per_s / (self.angular_speed_max_rad_per_s * speed_scale);
        let torque = self.torque_min_nm
            + inverse_smootherstep(fraction) * (self.torque_max_nm - self.torque_min_nm);
        torque.clamp(self.torque_floor_nm, self.torque_cap_nm)
    }

    /// The speed (m/s) the follow law gives a push of `force_n` at `speed_scale`.
    pub fn speed_for_force(&self, force_n: f64, speed_scale: f64) -> f64 {
        let u =
            ((force_n - self.force_min_n) / (self.force_max_n - self.force_min_n)).clamp(0.0, 1.0);
        self.linear_speed_max_m_per_s * speed_scale * smootherstep(u)
    }
}

/// The follow law's S-curve shape, `10u³ − 15u⁴ + 6u⁵`.
fn smootherstep(u: f64) -> f64 {
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// The `u` in 0..1 at which the S-curve reaches `y` (clamped to 0..1), by bisection.
fn inverse_smootherstep(y: f64) -> f64 {
    if !y.is_finite() || y <= 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if smootherstep(mid) < y {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The pose of a telemetry frame as position (mm) and rotation.
pub fn pose_of(pose: &WirePose) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let [a, b, c] = pose.abc_deg;
    (
        Vector3::from(pose.position_mm),
        rotation_from_abc_deg(a, b, c),
    )
}

/// Hands off the part.
pub async fn let_go(api: &Api) -> Result<(), ScenarioError> {
    push(api, Vector3::zeros(), Vector3::zeros(), [0.0; 3], 1).await
}

/// One push of the virtual hand: `force` at `point_in_load_mm` and a free `torque`, base frame.
pub async fn push(
    api: &Api,
    force_in_base_n: Vector3<f64>,
    torque_in_base_nm: Vector3<f64>,
    point_in_load_mm: [f64; 3],
    duration_ms: u64,
) -> Result<(), ScenarioError> {
    let body = serde_json::json!({
        "force_in_base_n": [force_in_base_n.x, force_in_base_n.y, force_in_base_n.z],
        "torque_in_base_nm": [torque_in_base_nm.x, torque_in_base_nm.y, torque_in_base_nm.z],
        "point_in_load_mm": point_in_load_mm,
        "duration_ms": duration_ms,
    });
    api.post("/api/sim/hand", Some(body)).await.map(|_| ())
}

/// The hand on the part: its force and torque change no faster than a person's
/// ([`FORCE_RATE_N_PER_S`], [`TORQUE_RATE_NM_PER_S`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// The force now, base frame, N.
    pub force_n: Vector3<f64>,
    /// The torque now, base frame, N·m.
    pub torque_nm: Vector3<f64>,
    /// Where it pushes, in the payload's frame, mm.
    pub point_in_load_mm: [f64; 3],
    /// Below this force nothing moves (the dead band's release level, Fmin − hysteresis), N:
    /// the hand lays on up to it at once and takes itself off from it at once.
    pub idle_force_n: f64,
    /// Below this torque nothing turns, N·m.
    pub idle_torque_nm: f64,
}

impl Hand {
    /// A hand not yet pushing, at `point_in_load_mm`, knowing the dead band of `window`.
    pub fn new(point_in_load_mm: [f64; 3], window: &HandWindow) -> Hand {
        Hand {
            force_n: Vector3::zeros(),
            torque_nm: Vector3::zeros(),
            point_in_load_mm,
            idle_force_n: window.force_idle_n,
            idle_torque_nm: window.torque_idle_nm,
        }
    }

    /// Moves the hand's wrench towards the wanted one over `dt_s` and pushes with it.
    pub async fn push_towards(
        &mut self,
        api: &Api,
        force_n: Vector3<f64>,
        torque_nm: Vector3<f64>,
        dt_s: f64,
    ) -> Result<(), ScenarioError> {
        let dt_s = dt_s.clamp(0.0, 0.25);
        self.force_n = ramp(
            self.force_n,
            force_n,
            self.idle_force_n,
            FORCE_RATE_N_PER_S * dt_s,
        );
        self.torque_nm = ramp(
            self.torque_nm,
            torque_nm,
            self.idle_torque_nm,
            TORQUE_RATE_NM_PER_S * dt_s,
        );
        let hold_ms = STEER_PERIOD.as_millis() as u64 * HOLD_PERIODS;
        push(
            api,
            self.force_n,
            self.torque_nm,
            self.point_in_load_mm,
            hold_ms,
        )
        .await
    }

    /// Takes the hand away (gradually, over the following looks, is [`Hand::push_towards`]
    /// with zero; this is at once, for the end of a step).
    pub async fn let_go(&mut self, api: &Api) -> Result<(), ScenarioError> {
        self.force_n = Vector3::zeros();
        self.torque_nm = Vector3::zeros();
        let_go(api).await
    }
}

/// One step of the hand from `now` towards `wanted`: within the dead band (below `idle`) the
/// hand lays on or lifts off at once, since nothing moves there; above it, by at most `step`.
/// Turning the push round (more than 60 degrees) lifts the hand first.
fn ramp(now: Vector3<f64>, wanted: Vector3<f64>, idle: f64, step: f64) -> Vector3<f64> {
    let (n, w) = (now.norm(), wanted.norm());
    if w <= idle {
        return wanted;
    }
    let turned = n > 0.0 && now.dot(&wanted) < 0.5 * n * w;
    let mut now = if turned { Vector3::zeros() } else { now };
    if now.norm() < idle {
        now = wanted * (idle / w);
    }
    now + limited(wanted - now, step)
}

fn limited(change: Vector3<f64>, max_norm: f64) -> Vector3<f64> {
    let n = change.norm();
    if n > max_norm && n > 0.0 {
        change * (max_norm / n)
    } else {
        change
    }
}

/// A bias the hand learns from the part's progress: a little more push when it moves slower
/// than wanted (the estimate sits a bit under the hand's force, or friction), a little less
/// when faster. Bounded, so it never walks towards the stop limit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bias {
    /// The added push, in the unit of the channel (N or N·m).
    pub value: f64,
}

impl Bias {
    /// Adapts to measured `speed` against `wanted` over `dt_s`, `rate` units per second,
    /// within `-max / 2 ..= max`.
    pub fn adapt(&mut self, speed: f64, wanted: f64, dt_s: f64, rate: f64, max: f64) {
        if wanted <= 0.0 || !speed.is_finite() {
            return;
        }
        if speed < 0.5 * wanted {
            self.value += rate * dt_s;
        } else if speed > 1.5 * wanted {
            self.value -= rate * dt_s;
        }
        self.value = self.value.clamp(-0.5 * max, max);
    }
}

/// The robot cycle (RSI, and the simulated cell's), s: the cell's clock is its cycle count.
pub const CELL_CYCLE_S: f64 = 0.004;
/// A stretch given a budget of cell time gives up after this many times that in wall time
/// at the latest (a stalled cell).
pub const WALL_BACKSTOP_FACTOR: u32 = 5;

/// The cell's clock in a frame, s: robot cycles answered × [`CELL_CYCLE_S`]. The simulated cell
/// is paced at real time but falls behind on a loaded machine (it never bursts to catch up), so
/// speeds and time budgets of the motion are measured on this clock, not on the wall clock.
pub fn cell_time_s(frame: &TelemetryFrame) -> f64 {
    frame.counters.cycles as f64 * CELL_CYCLE_S
}

/// A look at the part: the tool pose and the cell's time of it ([`cell_time_s`]).
pub(crate) fn look(
    frame: &TelemetryFrame,
) -> Result<(Vector3<f64>, UnitQuaternion<f64>, f64), ScenarioError> {
    if !frame.mode.is_active() {
        return Err(ScenarioError::Unexpected(format!(
            "guiding ended while steering: mode {:?}; {}",
            frame.mode,
            crate::client::why(frame)
        )));
    }
    let pose = frame
        .tool_pose_in_base
        .ok_or_else(|| ScenarioError::Unexpected("no tool pose in telemetry".into()))?;
    let (position, rotation) = pose_of(&pose);
    Ok((position, rotation, cell_time_s(frame)))
}

pub use crate::steer::steer;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_s_curve_gives_back_the_speed() {
        let w = HandWindow::from_settings(&crate::paper_settings());
        // The follow law's own curve, independently: 20 N is half way, 0.125 m/s at scale 1.
        assert!((w.speed_for_force(20.0, 1.0) - 0.125).abs() < 1e-12);
        assert!((w.force_floor_n - 11.8).abs() < 1e-9 && (w.force_cap_n - 18.0).abs() < 1e-9);
        for speed in [0.002, 0.01, 0.02] {
            let f = w.force_for_speed(speed, 0.3);
            assert!(f > w.force_floor_n && f < w.force_cap_n, "{f}");
            assert!(
                (w.speed_for_force(f, 0.3) - speed).abs() < 1e-9,
                "{speed} {f}"
            );
        }
        assert_eq!(w.force_for_speed(0.0, 0.3), w.force_floor_n);
        assert_eq!(w.force_for_speed(10.0, 0.3), w.force_cap_n);
        assert_eq!(w.torque_for_rate(10.0, 0.3), w.torque_cap_nm);
    }

    #[test]
    fn the_bias_is_bounded_and_follows_progress() {
        let mut b = Bias::default();
        for _ in 0..100 {
            b.adapt(0.0, 1.0, 0.1, 1.0, 2.0);
        }
        assert_eq!(b.value, 2.0);
        for _ in 0..100 {
            b.adapt(3.0, 1.0, 0.1, 1.0, 2.0);
        }
        assert_eq!(b.value, -1.0);
        b.adapt(1.0, 1.0, 0.1, 1.0, 2.0);
        assert_eq!(b.value, -1.0, "on target: unchanged");
    }

    #[test]
    fn the_hand_changes_its_force_no_faster_than_a_person() {
        let step = limited(Vector3::new(30.0, 0.0, 0.0), FORCE_RATE_N_PER_S * 0.08);
        assert!((step.norm() - 0.96).abs() < 1e-12);
        let small = limited(Vector3::new(0.5, 0.0, 0.0), 1.0);
        assert_eq!(small.x, 0.5);
        // Laid on up to the dead band at once, then built up.
        let x = Vector3::x();
        let on = ramp(Vector3::zeros(), x * 15.0, 9.0, 1.0);
        assert!((on.x - 10.0).abs() < 1e-12, "{on:?}");
        // Lifted at once below it, and when the push turns round.
        assert_eq!(ramp(x * 15.0, x * 5.0, 9.0, 1.0), x * 5.0);
        let back = ramp(x * 12.0, -x * 12.0, 9.0, 1.0);
        assert!((back.x + 10.0).abs() < 1e-12, "{back:?}");
        // Above it, no faster than the step.
        assert!((ramp(x * 12.0, x * 18.0, 9.0, 1.0).x - 13.0).abs() < 1e-12);
    }
}
