//! The calibration steps of a run (paper §2.1): the fixture alone, then the payload on it,
//! each over the planner's poses; the engineer accepts each valid fit; then the calibration is
//! verified at rest.
//!
//! Data flow: `POST /api/calibration/start` ─▶ wait for the fit ─▶ `GET /api/calibration/result`
//! (checked against the paper's rule) ─▶ the engineer's `POST /api/calibration/accept` naming
//! the result's id ─▶ the step log and the report's calibrations.

use super::Run;
use crate::ScenarioError;
use featherlift_protocol::calibration::{CalibrationResult, Phase};
use featherlift_protocol::telemetry::Mode;
use serde_json::json;
use std::time::{Duration, Instant};

impl Run<'_> {
    /// Paper §2.1: the fixture alone, then the payload on it, each over the planner's poses;
    /// the engineer accepts each fit; then the calibration is verified at rest.
    pub(super) async fn calibrate(&mut self) -> Result<(), ScenarioError> {
        // Hands-on work only at verified standstill (the server refuses it otherwise).
        self.op
            .wait_for("standstill", Duration::from_secs(10), |f| {
                f.supervisor.standstill
            })
            .await?;
        self.tech.remove_payload(&self.op).await?;
        self.declare_loads(false).await?;
        self.step("payload off the fixture; calibrating the fixture".into())
            .await?;
        self.calibration_stage("fixture").await?;
        // Declared before it is clamped on: the cell then knows the new weight is expected.
        self.declare_loads(true).await?;
        self.tech.mount_payload(&self.op).await?;
        self.step("payload clamped on the fixture; calibrating the payload".into())
            .await?;
        self.calibration_stage("payload").await?;
        self.op.post("/api/calibration/verify", None).await?;
        self.op
            .wait_for("verification at rest", Duration::from_secs(20), |f| {
                f.supervisor.calibration_valid && f.mode == Mode::Idle
            })
            .await?;
        self.step("calibration verified at rest".into()).await
    }

    async fn calibration_stage(&mut self, stage: &str) -> Result<(), ScenarioError> {
        let body = json!({ "stage": stage, "pose_count": self.options.calibration_poses });
        self.op
            .post_when_fresh("/api/calibration/start", Some(body))
            .await?;
        self.op
            .wait_for(
                &format!("the {stage} stage to run"),
                Duration::from_secs(5),
                |f| matches!(f.mode, Mode::Calibrating { .. }),
            )
            .await?;
        let fit = self
            .op
            .wait_for(&format!("the {stage} fit"), Duration::from_secs(240), |f| {
                matches!(
                    f.mode,
                    Mode::Calibrating {
                        phase: Phase::AwaitingDecision,
                        ..
                    }
                ) || (f.mode == Mode::Idle && f.pending_calibration.is_some())
                    || matches!(f.mode, Mode::ProtectiveStop { .. } | Mode::Fault { .. })
            })
            .await?;
        if let Mode::ProtectiveStop { cause } | Mode::Fault { cause } = &fit.mode {
            // A stop during the stage ends the run at once, naming its cause.
            return Err(ScenarioError::Unexpected(format!(
                "the {stage} stage stopped: {cause:?}"
            )));
        }
        let result = self.stored_result(stage).await?;
        if result.verdict != featherlift_protocol::calibration::Verdict::Valid {
            return Err(ScenarioError::CalibrationInvalid {
                stage: stage.into(),
                r: result.r,
                sigma_n: result.sigma_n,
            });
        }
        self.accept(result.id).await?;
        self.step(format!(
            "{stage} calibration accepted: {:.2} kg, centre of mass {:?} mm, R {:.4}, sigma {:.3} N over {} poses",
            result.mass_kg, result.com_in_tool_mm.map(|c| (c * 10.0).round() / 10.0), result.r, result.sigma_n, result.pose_count
        ))
        .await?;
        self.calibrations.push(result);
        Ok(())
    }

    /// The newest stored result once it is this stage's and waits for a decision (the server
    /// stores it a moment after the cell finishes the fit).
    async fn stored_result(&self, stage: &str) -> Result<CalibrationResult, ScenarioError> {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match self.op.get("/api/calibration/result").await {
                Ok(value) if value["stage"] == stage && value["decision"] == "pending" => {
                    return serde_json::from_value(value).map_err(|e| {
                        ScenarioError::Unexpected(format!("calibration result: {e}"))
                    });
                }
                Ok(_) | Err(ScenarioError::Api { status: 404, .. })
                    if Instant::now() < deadline => {}
                Ok(value) => {
                    return Err(ScenarioError::Unexpected(format!(
                        "no pending {stage} result stored: {value}"
                    )));
                }
                Err(e) => return Err(e),
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// The engineer accepts the stored result `id`, once the server names it pending (it marks
    /// a result pending a moment after storing it, and the telemetry frame says when; the HMI
    /// decides on the same id).
    async fn accept(&self, id: i64) -> Result<(), ScenarioError> {
        self.op
            .wait_for(
                &format!("calibration {id} pending a decision"),
                Duration::from_secs(5),
                |f| f.pending_calibration_id == Some(id),
            )
            .await?;
        self.eng
            .post(
                "/api/calibration/accept",
                Some(json!({ "calibration_id": id })),
            )
            .await
            .map(|_| ())
    }
}
