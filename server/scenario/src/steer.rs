//! Steering the part to a pose with the virtual hand, as a careful technician does (see
//! [`crate::hand`] for the hand itself): proportional pushes, slower near the goal, hands off
//! within tolerance, and a look again once the arm stands still (a part that coasted out of
//! tolerance is steered back).
//!
//! Data flow per look: telemetry pose ─▶ error ─▶ wanted speed = min(error / settle time, cap)
//! ─▶ inverse S-curve + learnt bias ─▶ [`Hand::push_towards`] (rate-limited) ─▶ sleep one period.

use crate::ScenarioError;
use crate::client::Api;
use crate::hand::{
    Bias, Hand, HandWindow, SETTLE_TIME_S, STEER_PERIOD, Target, WALL_BACKSTOP_FACTOR, look,
};
use nalgebra::{UnitQuaternion, Vector3};
use std::time::{Duration, Instant};

/// How the technician moves the part on one stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// The guiding's speed scale (as started).
    pub speed_scale: f64,
    /// The fastest the technician moves the part, m/s.
    pub speed_cap_m_per_s: f64,
    /// The fastest the technician turns it, rad/s.
    pub rate_cap_rad_per_s: f64,
}

/// How much push the bias may add, N (N·m for the twist: a fifth of it).
const BIAS_MAX_N: f64 = 2.0;
/// How fast the bias changes, N/s.
const BIAS_RATE_N_PER_S: f64 = 1.0;

struct Progress {
    position_mm: Vector3<f64>,
    rotation: UnitQuaternion<f64>,
    t_s: f64,
    speed_m_per_s: f64,
    rate_rad_per_s: f64,
}

impl Progress {
    /// Low-passed speed towards the target (m/s) and rotation rate towards it (rad/s).
    fn update(
        &mut self,
        p: Vector3<f64>,
        r: UnitQuaternion<f64>,
        t_s: f64,
        dir: Vector3<f64>,
        axis: Vector3<f64>,
    ) -> f64 {
        let dt = t_s - self.t_s;
        if dt <= 0.0 {
            return 0.0;
        }
        let v = (p - self.position_mm).dot(&dir) / 1000.0 / dt;
        let w = (r * self.rotation.inverse()).scaled_axis().dot(&axis) / dt;
        let a = (dt / 0.4).min(1.0);
        self.speed_m_per_s += a * (v - self.speed_m_per_s);
        self.rate_rad_per_s += a * (w - self.rate_rad_per_s);
        (self.position_mm, self.rotation, self.t_s) = (p, r, t_s);
        dt
    }
}

fn unit(v: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 0.0 { v / n } else { Vector3::zeros() }
}

/// Steers the tool to `target` within `timeout` of the cell's time (and at most
/// [`WALL_BACKSTOP_FACTOR`] times that in wall time), pushing at the tool origin
/// (`tool_point_in_load_mm`) so the force adds no moment. Returns the final pose error
/// (mm, deg) and the worst hole offset (mm), measured at standstill.
pub async fn steer(
    api: &Api,
    target: &Target,
    window: &HandWindow,
    gait: &Gait,
    tool_point_in_load_mm: [f64; 3],
    timeout: Duration,
) -> Result<(f64, f64, f64), ScenarioError> {
    let start = Instant::now();
    let mut cell_start: Option<f64> = None;
    let mut hand = Hand::new(tool_point_in_load_mm, window);
    let (mut force_bias, mut torque_bias) = (Bias::default(), Bias::default());
    let mut progress: Option<Progress> = None;
    loop {
        let frame = api.state().await?;
        let (position, rotation, t_s) = look(&frame)?;
        let error_mm = target.position_mm - position;
        let error_rot = (target.rotation * rotation.inverse()).scaled_axis();
        let (dist_mm, angle_deg) = (error_mm.norm(), error_rot.norm().to_degrees());
        let (reached, ..) = target.reached(&position, &rotation);
        if reached {
            hand.let_go(api).await?;
            let settled = settle(api).await?;
            let (p, r, _) = look(&settled)?;
            let (still, mm, deg, holes_mm) = target.reached(&p, &r);
            if still {
                return Ok((mm, deg, holes_mm));
            }
            progress = None;
            continue;
        }
        // Within the tool's tolerances but a hole not yet over its pin: keep closing both.
        let (mut position_done, mut attitude_done) = (
            dist_mm <= target.tolerance_mm,
            angle_deg <= target.tolerance_deg,
        );
        if position_done && attitude_done {
            position_done = dist_mm <= 0.01;
            attitude_done = angle_deg <= 0.001;
        }
        let cell_elapsed = t_s - *cell_start.get_or_insert(t_s);
        if cell_elapsed > timeout.as_secs_f64() || start.elapsed() > timeout * WALL_BACKSTOP_FACTOR
        {
            hand.let_go(api).await?;
            return Err(ScenarioError::Steering {
                remaining_mm: dist_mm,
                remaining_deg: angle_deg,
                after_s: timeout.as_secs_f64(),
                why: crate::client::why(&frame),
            });
        }
        let (dir, axis) = (unit(error_mm), unit(error_rot));
        let wanted_speed = (dist_mm / 1000.0 / SETTLE_TIME_S).min(gait.speed_cap_m_per_s);
        let wanted_rate = (error_rot.norm() / SETTLE_TIME_S).min(gait.rate_cap_rad_per_s);
        let dt_s = match &mut progress {
            Some(p) => p.update(position, rotation, t_s, dir, axis),
            None => {
                progress = Some(Progress {
                    position_mm: position,
                    rotation,
                    t_s,
                    speed_m_per_s: 0.0,
                    rate_rad_per_s: 0.0,
                });
                STEER_PERIOD.as_secs_f64()
            }
        };
        if let Some(p) = &progress {
            // Only once the hand pushes past the dead band does the progress say anything.
            if hand.force_n.norm() >= window.force_floor_n {
                force_bias.adapt(
                    p.speed_m_per_s,
                    wanted_speed,
                    dt_s,
                    BIAS_RATE_N_PER_S,
                    BIAS_MAX_N,
                );
            }
            if hand.torque_nm.norm() >= window.torque_floor_nm {
                torque_bias.adapt(
                    p.rate_rad_per_s,
                    wanted_rate,
                    dt_s,
                    0.2 * BIAS_RATE_N_PER_S,
                    0.2 * BIAS_MAX_N,
                );
            }
        }
        let force = if position_done {
            Vector3::zeros()
        } else {
            let n = window.force_for_speed(wanted_speed, gait.speed_scale) + force_bias.value;
            dir * n.clamp(window.force_floor_n, window.force_cap_n)
        };
        let torque = if attitude_done {
            Vector3::zeros()
        } else {
            let m = window.torque_for_rate(wanted_rate, gait.speed_scale) + torque_bias.value;
            axis * m.clamp(window.torque_floor_nm, window.torque_cap_nm)
        };
        hand.push_towards(api, force, torque, dt_s).await?;
        tokio::time::sleep(STEER_PERIOD).await;
    }
}

/// Waits (up to 5 s) until the arm stands still; the frame then.
pub(crate) async fn settle(
    api: &Api,
) -> Result<featherlift_protocol::telemetry::TelemetryFrame, ScenarioError> {
    api.wait_for("standstill", Duration::from_secs(5), |f| {
        f.supervisor.standstill
    })
    .await
}
