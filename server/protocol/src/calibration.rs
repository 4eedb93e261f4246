//! Load gravity calibration (paper §2.1) on the wire: start a stage, watch its progress, read
//! the result (R, sigma, residuals, fitted parameters, verdict), accept or reject it.
//!
//! Stages run in order: `offset` (nothing mounted), `fixture`, `payload`. The cell visits the
//! planned poses automatically while the operator holds the enabling; the result waits for a
//! decision. Accepting needs an engineer, who names the result decided by its stored id.

use serde::{Deserialize, Serialize};

/// A calibration stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Nothing mounted: the sensor offset F0.
    Offset,
    /// Fixture mounted: fixture weight and centre of mass.
    Fixture,
    /// Fixture and payload mounted: payload weight and centre of mass.
    Payload,
}

/// `POST /api/calibration/start` (operator with lease).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct CalibrationStart {
    /// Which stage.
    pub stage: Stage,
    /// How many poses to visit (offset: 1; otherwise 3..=24; default 8).
    #[serde(default)]
    pub pose_count: Option<u32>,
}

/// What the running stage is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Moving to the pose.
    Moving,
    /// Waiting for the arm and reading to settle.
    Settling,
    /// Averaging samples.
    Averaging,
    /// All poses done; the fit waits for accept or reject.
    AwaitingDecision,
}

/// `GET /api/calibration/progress`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CalibrationProgress {
    /// Which stage.
    pub stage: Stage,
    /// Poses finished.
    pub poses_done: u32,
    /// Poses in the plan.
    pub pose_count: u32,
    /// The pose being visited (0-based).
    pub current_pose: u32,
    /// What is happening there.
    pub phase: Phase,
    /// Remaining distance to the pose, mm.
    pub distance_to_pose_mm: f64,
    /// The collision monitor of the stage (the reading against the declared loads' gravity);
    /// `null` while it is off.
    #[serde(default)]
    pub collision_monitor: Option<CollisionMonitor>,
}

/// The calibration collision monitor's reading: how far the sensor's force is from the
/// declared loads' gravity at the measured pose, N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CollisionMonitor {
    /// This cycle's deviation, N (0 in the quiet cycles after a cycle the robot held).
    pub deviation_n: f64,
    /// The largest deviation of the stage so far, N.
    pub peak_n: f64,
    /// Beyond this for 3 cycles, the stage latches `calibration_collision`, N.
    pub limit_n: f64,
}

/// `POST /api/calibration/accept` and `POST /api/calibration/reject` (engineer): the result
/// being decided. Only the result waiting for a decision may be decided: any other id (an older
/// result, one already decided, one that never existed) is refused `409 stale_calibration`
/// naming the id given and the id pending, and nothing changes.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationDecision {
    /// The stored id of the result ([`CalibrationResult::id`], also the telemetry frame's
    /// `pending_calibration_id`).
    pub calibration_id: i64,
}

/// Accept or reject.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// R ≥ R_min and sigma ≤ k·Fmin: may be accepted.
    Valid,
    /// Fails the validity rule: can only be rejected.
    Invalid,
}

/// What became of a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Waiting.
    Pending,
    /// Accepted by an engineer (active for the mounted loads).
    Accepted,
    /// Rejected.
    Rejected,
}

/// A calibration result (`GET /api/calibration/result`, history entries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CalibrationResult {
    /// Stored id (0 while not yet stored).
    pub id: i64,
    /// Which stage.
    pub stage: Stage,
    /// Correlation coefficient R of predicted and measured force components.
    pub r: f64,
    /// Residual standard deviation of the force components, N.
    pub sigma_n: f64,
    /// Residual standard deviation of the torque components, N·m.
    pub sigma_nm: f64,
    /// Fitted mass, kg.
    pub mass_kg: f64,
    /// Fitted centre of mass in the tool frame, mm.
    pub com_in_tool_mm: [f64; 3],
    /// Fitted sensor offset, sensor frame.
    pub offset_in_sensor: crate::WireWrench,
    /// Poses in the fit.
    pub pose_count: u32,
    /// Per-sample residual magnitudes (force, N), in recording order; may be empty.
    pub residuals_n: Vec<f64>,
    /// Condition number of the fit's column-scaled regression (worst of the force and torque
    /// parts): near 1 the poses pin every parameter down, large means some are barely
    /// observable. None for the offset stage (a plain mean) and for records stored before it.
    #[serde(default)]
    pub condition_number: Option<f64>,
    /// Valid or invalid against R_min and k·Fmin.
    pub verdict: Verdict,
    /// Pending, accepted or rejected.
    pub decision: Decision,
    /// Who decided, if decided.
    pub decided_by: Option<String>,
    /// When it was recorded, Unix ms.
    pub at_unix_ms: u64,
    /// Fixture and payload mounted during the run.
    pub mounted: crate::loads::MountedLoads,
}

/// `GET /api/calibration/history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CalibrationHistory {
    /// Newest first.
    pub results: Vec<CalibrationResult>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(condition_number: Option<f64>) -> CalibrationResult {
        CalibrationResult {
            id: 7,
            stage: Stage::Payload,
            r: 0.99,
            sigma_n: 0.2,
            sigma_nm: 0.02,
            mass_kg: 100.0,
            com_in_tool_mm: [0.0, 0.0, 95.0],
            offset_in_sensor: crate::WireWrench {
                force_n: [0.0; 3],
                torque_nm: [0.0; 3],
            },
            pose_count: 8,
            residuals_n: vec![0.1, 0.2],
            condition_number,
            verdict: Verdict::Valid,
            decision: Decision::Pending,
            decided_by: None,
            at_unix_ms: 1,
            mounted: crate::loads::MountedLoads {
                fixture: Some(1),
                payload: Some(2),
            },
        }
    }

    #[test]
    fn the_condition_number_goes_over_the_wire_and_old_records_read_without_it() {
        let with = result(Some(12.5));
        let json = serde_json::to_value(&with).expect("serialise");
        assert_eq!(json["condition_number"], serde_json::json!(12.5));
        let back: CalibrationResult = serde_json::from_value(json.clone()).expect("read back");
        assert_eq!(back, with);
        // A record stored before the field existed.
        let mut old = json;
        old.as_object_mut()
            .expect("an object")
            .remove("condition_number");
        let back: CalibrationResult = serde_json::from_value(old).expect("an old record");
        assert_eq!(back.condition_number, None);
    }
}
