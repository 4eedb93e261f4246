//! The technician's hands, through the API's virtual hand (`POST /api/sim/hand`): steering the
//! carried part to a pose the way a person does, by pushing and twisting it a little above the
//! dead band and watching where it goes.
//!
//! Data flow, every [`STEER_PERIOD`]: `GET /api/state` (tool pose) ─▶ position and attitude error
//! to the target ─▶ a force along the position error and a torque about the rotation error's
//! axis, each sized between the dead band and the stop limit by how far there is still to go ─▶
//! `POST /api/sim/hand` for a little longer than the period (so the push never gaps) ─▶ repeat
//! until within tolerance, then hands off.

use crate::ScenarioError;
use crate::client::Api;
use featherlift_core::rotation_from_abc_deg;
use featherlift_protocol::WirePose;
use featherlift_protocol::settings::Settings;
use nalgebra::{UnitQuaternion, Vector3};
use std::time::Duration;

/// How often the steering looks and pushes again.
pub const STEER_PERIOD: Duration = Duration::from_millis(80);

/// A pose to steer the tool to, base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Tool position, mm.
    pub position_mm: Vector3<f64>,
    /// Tool orientation.
    pub rotation: UnitQuaternion<f64>,
    /// Position tolerance, mm.
    pub tolerance_mm: f64,
    /// Attitude tolerance, deg.
    pub tolerance_deg: f64,
}

/// The force and torque window of the hand: just above the dead band up to well below the stop
/// limit (from the settings in force: the paper's 10..30 N, 2..5 N·m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandWindow {
    /// Smallest push that moves the part, N.
    pub force_min_n: f64,
    /// Largest push used, N.
    pub force_max_n: f64,
    /// Smallest twist that turns it, N·m.
    pub torque_min_nm: f64,
    /// Largest twist used, N·m.
    pub torque_max_nm: f64,
}

impl HandWindow {
    /// From the thresholds in force: just past the dead band and its hysteresis, up to 25 % of
    /// the way to the stop limit (15 N of the paper's 10..30 N: faster pushes decelerate a
    /// 100 kg part hard enough for its inertia to reach the stop limit).
    pub fn from_settings(settings: &Settings) -> HandWindow {
        let (f0, f1) = (settings.force_min_n, settings.force_max_n);
        let (t0, t1) = (settings.torque_min_nm, settings.torque_max_nm);
        let force_min_n = f0 + settings.deadband_hysteresis_n + 0.4;
        let torque_min_nm = t0 + settings.deadband_hysteresis_nm + 0.08;
        HandWindow {
            force_min_n,
            force_max_n: (f0 + 0.25 * (f1 - f0)).max(force_min_n),
            torque_min_nm,
            torque_max_nm: (t0 + 0.45 * (t1 - t0)).max(torque_min_nm),
        }
    }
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

/// Scales between `min` and `max` by `error / full` (clamped to 0..1).
fn graded(min: f64, max: f64, error: f64, full: f64) -> f64 {
    min + (max - min) * (error / full).clamp(0.0, 1.0)
}

/// Steers the tool to `target` within `timeout`, pushing at the tool origin
/// (`tool_point_in_load_mm`) so the force adds no moment. Returns the final pose error
/// (mm, deg).
pub async fn steer(
    api: &Api,
    target: &Target,
    window: &HandWindow,
    tool_point_in_load_mm: [f64; 3],
    timeout: Duration,
) -> Result<(f64, f64), ScenarioError> {
    let start = tokio::time::Instant::now();
    loop {
        let frame = api.state().await?;
        if !frame.mode.is_active() {
            return Err(ScenarioError::Unexpected(format!(
                "guiding ended while steering: mode {:?}; {}",
                frame.mode,
                crate::client::why(&frame)
            )));
        }
        let pose = frame
            .tool_pose_in_base
            .ok_or_else(|| ScenarioError::Unexpected("no tool pose in telemetry".into()))?;
        let (position, rotation) = pose_of(&pose);
        let error_mm = target.position_mm - position;
        let error_rot = (target.rotation * rotation.inverse()).scaled_axis();
        let (dist_mm, angle_deg) = (error_mm.norm(), error_rot.norm().to_degrees());
        let position_done = dist_mm <= target.tolerance_mm;
        let attitude_done = angle_deg <= target.tolerance_deg;
        if position_done && attitude_done {
            let_go(api).await?;
            return Ok((dist_mm, angle_deg));
        }
        if start.elapsed() > timeout {
            let_go(api).await?;
            return Err(ScenarioError::Steering {
                remaining_mm: dist_mm,
                remaining_deg: angle_deg,
                after_s: timeout.as_secs_f64(),
                why: crate::client::why(&frame),
            });
        }
        let force = if position_done {
            Vector3::zeros()
        } else {
            error_mm / dist_mm * graded(window.force_min_n, window.force_max_n, dist_mm, 40.0)
        };
        let torque = if attitude_done {
            Vector3::zeros()
        } else {
            error_rot / error_rot.norm()
                * graded(window.torque_min_nm, window.torque_max_nm, angle_deg, 8.0)
        };
        let hold_ms = STEER_PERIOD.as_millis() as u64 * 2;
        push(api, force, torque, tool_point_in_load_mm, hold_ms).await?;
        tokio::time::sleep(STEER_PERIOD).await;
    }
}
