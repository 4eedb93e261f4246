//! The assembly sequence of one experiment, step by step over the API: what an operator, an
//! engineer and a technician do at the cell, in the order the paper describes.
//!
//! Data flow: [`run`] signs both users in, takes the lease and holds the enabling (a heartbeat
//! task), records telemetry, then runs the steps; every step is also written into the assembly
//! record (`POST /api/assembly/{id}/steps`) and into the report's step log.

use crate::approach::{self, Plan};
use crate::client::Api;
use crate::hand::{self, HandWindow};
use crate::recorder::Recorder;
use crate::report::{self, Report, StepLog};
use crate::{Options, ScenarioError, ScenarioName, Technician};
use featherlift_protocol::assembly::AssemblyRecord;
use featherlift_protocol::calibration::{CalibrationResult, Phase};
use featherlift_protocol::settings::Settings;
use featherlift_protocol::telemetry::{Mode, UnloadPhase};
use nalgebra::Vector3;
use serde_json::json;
use std::time::{Duration, Instant};

/// The heartbeat period of the enabling (the cell drops it after 200 ms without one).
const HEARTBEAT: Duration = Duration::from_millis(50);

struct Run<'a> {
    op: Api,
    eng: Api,
    tech: &'a dyn Technician,
    options: &'a Options,
    assembly_id: i64,
    started: Instant,
    log: Vec<StepLog>,
    calibrations: Vec<CalibrationResult>,
}

/// Runs scenario `name` against the server of `options` with `technician`'s hands.
pub async fn run(
    name: ScenarioName,
    options: &Options,
    technician: &dyn Technician,
) -> Result<Report, ScenarioError> {
    let mut op = Api::login(&options.url, &options.operator.0, &options.operator.1).await?;
    let eng = Api::login(&options.url, &options.engineer.0, &options.engineer.1).await?;
    op.acquire_lease().await?;
    let heartbeat = tokio::spawn(hold_enabling(op.clone()));
    let recorder = Recorder::start(op.url(), op.token()).await?;
    let result = sequence(name, options, technician, &op, &eng).await;
    heartbeat.abort();
    let samples = recorder.finish().await?;
    let (run, outcome) = result?;
    let _ = op.delete("/api/lease").await;
    let (record, failure) = match outcome {
        Ok(record) => (record, None),
        Err(e) => match run.record().await {
            // The report of a failed run, for the engineer; the failure is the answer.
            Ok(record) => (record, Some(e)),
            Err(_) => return Err(e),
        },
    };
    let message = failure.as_ref().map(ToString::to_string);
    let report = report::write(
        name,
        options,
        &run.log,
        &run.calibrations,
        &record,
        &samples,
        message.as_deref(),
    )?;
    match failure {
        None => Ok(report),
        Some(e) => Err(e),
    }
}

/// The enabling hold-to-run: a heartbeat every [`HEARTBEAT`] until aborted.
async fn hold_enabling(op: Api) {
    loop {
        if let Err(e) = op
            .post("/api/lease/heartbeat", Some(json!({ "enabling": true })))
            .await
        {
            tracing::warn!(error = %e, "enabling heartbeat refused");
        }
        tokio::time::sleep(HEARTBEAT).await;
    }
}

async fn sequence<'a>(
    name: ScenarioName,
    options: &'a Options,
    tech: &'a dyn Technician,
    op: &Api,
    eng: &Api,
) -> Result<(Run<'a>, Result<AssemblyRecord, ScenarioError>), ScenarioError> {
    op.wait_for("the enabling", Duration::from_secs(5), |f| {
        f.supervisor.enabling
    })
    .await?;
    let ack = op
        .post(
            "/api/assembly/start",
            Some(json!({
                "structure_serial": "SIM-CABIN-001",
                "part_number": name.slug(),
                "part_serial": format!("SIM-{}", name.slug().to_uppercase()),
            })),
        )
        .await?;
    let assembly_id = ack["id"]
        .as_i64()
        .ok_or_else(|| ScenarioError::Unexpected(format!("assembly ack without id: {ack}")))?;
    let mut run = Run {
        op: op.clone(),
        eng: eng.clone(),
        tech,
        options,
        assembly_id,
        started: Instant::now(),
        log: Vec::new(),
        calibrations: Vec::new(),
    };
    let outcome = async {
        run.calibrate().await?;
        let plan = run.approach(name).await?;
        run.seat_and_fasten(&plan).await?;
        run.unload_and_release().await?;
        run.finish().await
    }
    .await;
    match outcome {
        Ok(record) => Ok((run, Ok(record))),
        Err(e) => {
            let step = run
                .log
                .last()
                .map_or("start", |s| s.text.as_str())
                .to_owned();
            let _ = run.abort(&e).await;
            let failed = ScenarioError::Step {
                step,
                t_s: run.started.elapsed().as_secs_f64(),
                source: Box::new(e),
            };
            Ok((run, Err(failed)))
        }
    }
}

impl Run<'_> {
    async fn step(&mut self, text: String) -> Result<(), ScenarioError> {
        tracing::info!(step = %text, "scenario");
        self.op
            .post(
                &format!("/api/assembly/{}/steps", self.assembly_id),
                Some(json!({ "text": text })),
            )
            .await?;
        eprintln!("[{:7.2} s] {text}", self.started.elapsed().as_secs_f64());
        self.log.push(StepLog {
            t_s: self.started.elapsed().as_secs_f64(),
            text,
        });
        Ok(())
    }

    async fn declare_loads(&self, with_payload: bool) -> Result<(), ScenarioError> {
        let loads = self.op.get("/api/loads").await?;
        let id_of = |kind: &str| {
            loads["loads"].as_array().and_then(|all| {
                all.iter()
                    .find(|l| l["kind"] == kind)
                    .and_then(|l| l["id"].as_u64())
            })
        };
        let fixture = id_of("fixture");
        let payload = if with_payload { id_of("payload") } else { None };
        self.op
            .put(
                "/api/loads/mounted",
                json!({ "fixture": fixture, "payload": payload }),
            )
            .await
            .map(|_| ())
    }

    /// Paper §2.1: the fixture alone, then the payload on it, each over the planner's poses;
    /// the engineer accepts each fit; then the calibration is verified at rest.
    async fn calibrate(&mut self) -> Result<(), ScenarioError> {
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
        self.op.post("/api/calibration/start", Some(body)).await?;
        self.op
            .wait_for(
                &format!("the {stage} stage to run"),
                Duration::from_secs(5),
                |f| matches!(f.mode, Mode::Calibrating { .. }),
            )
            .await?;
        self.op
            .wait_for(&format!("the {stage} fit"), Duration::from_secs(240), |f| {
                matches!(
                    f.mode,
                    Mode::Calibrating {
                        phase: Phase::AwaitingDecision,
                        ..
                    }
                ) || (f.mode == Mode::Idle && f.pending_calibration.is_some())
            })
            .await?;
        let result = self.stored_result(stage).await?;
        if result.verdict != featherlift_protocol::calibration::Verdict::Valid {
            return Err(ScenarioError::CalibrationInvalid {
                stage: stage.into(),
                r: result.r,
                sigma_n: result.sigma_n,
            });
        }
        self.accept().await?;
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

    /// The engineer accepts the pending fit (the server stores it first: retry briefly).
    async fn accept(&self) -> Result<(), ScenarioError> {
        let mut tries = 0;
        loop {
            match self.eng.post("/api/calibration/accept", None).await {
                Ok(_) => return Ok(()),
                Err(ScenarioError::Api { status: 409, .. }) if tries < 20 => tries += 1,
                Err(e) => return Err(e),
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    async fn settings(&self) -> Result<Settings, ScenarioError> {
        let value = self.op.get("/api/settings").await?;
        serde_json::from_value(value)
            .map_err(|e| ScenarioError::Unexpected(format!("settings: {e}")))
    }

    /// Guides the part through the scenario's waypoints to just off the face, aligned over
    /// the pins.
    async fn approach(&mut self, name: ScenarioName) -> Result<Plan, ScenarioError> {
        let window = HandWindow::from_settings(&self.settings().await?);
        let plan = approach::plan(&self.op, name, self.options).await?;
        // The 100 kg panel goes slower: gentler braking keeps its residual inertial wrench
        // (1500 mm wide, centre of mass 135 mm below the tool) well under Mmax.
        let (sub_mode, speed_scale) = match name {
            ScenarioName::CabinPanel => (json!({ "kind": "free" }), 0.3),
            ScenarioName::OnboardUnit => (json!({ "kind": "free" }), 0.5),
        };
        self.op
            .post(
                "/api/guiding/start",
                Some(json!({ "sub_mode": sub_mode, "speed_scale": speed_scale })),
            )
            .await?;
        self.guiding_shown().await?;
        self.step(format!(
            "hand guiding ({}) to the mounting face",
            sub_mode["kind"]
        ))
        .await?;
        for (i, (what, target)) in plan.waypoints.iter().enumerate() {
            let point = plan.tool_point_in_payload_mm;
            let (mm, deg) =
                hand::steer(&self.op, target, &window, point, Duration::from_secs(150)).await?;
            self.step(format!(
                "waypoint {}: {what}, reached within {mm:.2} mm, {deg:.3} deg",
                i + 1
            ))
            .await?;
        }
        Ok(plan)
    }

    /// Presses the part onto the pins and the face, then the technician fastens it.
    /// The command is answered when the cell took it; the state the runner then reads may be
    /// the snapshot of the cycle before. Wait until it shows the guiding.
    async fn guiding_shown(&self) -> Result<(), ScenarioError> {
        self.op
            .wait_for(
                "the guiding to show in the state",
                Duration::from_secs(2),
                |f| f.mode.is_active(),
            )
            .await
            .map(|_| ())
    }

    async fn seat_and_fasten(&mut self, plan: &Plan) -> Result<(), ScenarioError> {
        let window = HandWindow::from_settings(&self.settings().await?);
        self.op
            .post(
                "/api/guiding/start",
                // Slow onto the pins: the impact on the face stays far below Fmax / Mmax.
                Some(json!({ "sub_mode": { "kind": "translation_only" }, "speed_scale": 0.1 })),
            )
            .await?;
        self.guiding_shown().await?;
        let point = plan.tool_point_in_payload_mm;
        let deadline = Instant::now() + Duration::from_secs(150);
        while !self.tech.look(&self.op).await?.seated {
            if Instant::now() > deadline {
                return Err(ScenarioError::Technician(
                    "the part did not seat on the pins within 150 s".into(),
                ));
            }
            let frame = self.op.state().await?;
            if !frame.mode.is_active() {
                return Err(ScenarioError::Unexpected(format!(
                    "guiding ended during the descent: {:?}; {}",
                    frame.mode,
                    crate::client::why(&frame)
                )));
            }
            // Just past the dead band: under 1 mm/s at this speed scale, so the pins and the
            // mating face are met softly (a 15 N press, ~4.5 mm/s, tripped Fmax at 58 N on the pins).
            let force_n = window.force_min_n + 1.0;
            // Pushes overlap, so the hand force is continuous between the polls.
            hand::push(
                &self.op,
                plan.press_in_base * force_n,
                Vector3::zeros(),
                point,
                300,
            )
            .await?;
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        hand::let_go(&self.op).await?;
        self.op.post("/api/guiding/stop", None).await?;
        let frame = self.op.state().await?;
        let off_mm = frame
            .tool_pose_in_base
            .map(|p| (hand::pose_of(&p).0 - plan.seated_tool_mm.translation.vector).norm());
        self.step(format!(
            "seated on the locating pins ({} from the seated pose); hands off, guiding stopped",
            off_mm.map_or_else(|| "no tool pose".to_owned(), |mm| format!("{mm:.2} mm"))
        ))
        .await?;
        self.op
            .wait_for("standstill", Duration::from_secs(5), |f| {
                f.supervisor.standstill
            })
            .await?;
        self.tech.fasten(&self.op).await?;
        self.op.post("/api/unload/fastened", None).await?;
        self.step("fasteners installed and confirmed".into()).await
    }

    async fn unload_and_release(&mut self) -> Result<(), ScenarioError> {
        let duration_s = self.options.unload_duration_s;
        self.op
            .post(
                "/api/unload/start",
                Some(json!({ "duration_s": duration_s })),
            )
            .await?;
        self.step(format!("gravity unload over {duration_s} s"))
            .await?;
        let timeout = Duration::from_secs_f64(duration_s * 3.0 + 10.0);
        self.op
            .wait_for("the unload to complete", timeout, |f| {
                matches!(
                    f.mode,
                    Mode::Unloading {
                        phase: UnloadPhase::Complete
                    }
                )
            })
            .await?;
        self.step("unload complete: the structure carries the part".into())
            .await?;
        self.tech.release_clamps(&self.op).await?;
        self.declare_loads(false).await?;
        self.step("clamps open; the part stays fastened to the structure".into())
            .await
    }

    /// Hands off, and the assembly session closed as aborted with the failure (best effort).
    async fn abort(&mut self, e: &ScenarioError) -> Result<(), ScenarioError> {
        let _ = hand::let_go(&self.op).await;
        let id = self.assembly_id;
        let body = json!({ "result": "aborted", "remarks": format!("scenario runner: {e}") });
        self.op
            .post(&format!("/api/assembly/{id}/finish"), Some(body))
            .await
            .map(|_| ())
    }

    /// The assembly record as the server keeps it.
    async fn record(&self) -> Result<AssemblyRecord, ScenarioError> {
        let value = self
            .op
            .get(&format!("/api/assembly/{}", self.assembly_id))
            .await?;
        serde_json::from_value(value)
            .map_err(|e| ScenarioError::Unexpected(format!("assembly record: {e}")))
    }

    async fn finish(&mut self) -> Result<AssemblyRecord, ScenarioError> {
        let id = self.assembly_id;
        let body = json!({ "result": "completed", "remarks": "scenario runner" });
        self.op
            .post(&format!("/api/assembly/{id}/finish"), Some(body))
            .await?;
        self.record().await
    }
}
