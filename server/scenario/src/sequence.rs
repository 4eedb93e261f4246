//! The assembly sequence of one experiment, step by step over the API: what an operator, an
//! engineer and a technician do at the cell, in the order the paper describes.
//!
//! Data flow: [`run`] signs both users in, takes the lease and holds the enabling (a heartbeat
//! task), records telemetry, then runs the steps: the calibration first, then the assembly
//! session (its record names the calibration in force at its start) and the guided assembly.
//! Every step goes into the report's step log, and once the session is open also into the
//! assembly record (`POST /api/assembly/{id}/steps`).

use crate::approach::{self, Plan, Precision};
use crate::client::Api;
use crate::hand::{self, HandWindow};
use crate::recorder::Recorder;
use crate::report::{self, Report, StepLog};
use crate::seat;
use crate::steer::Gait;
use crate::{Options, ScenarioError, ScenarioName, Technician};
use featherlift_protocol::assembly::AssemblyRecord;
use featherlift_protocol::calibration::CalibrationResult;
use featherlift_protocol::settings::Settings;
use featherlift_protocol::telemetry::{Mode, UnloadPhase};
use serde_json::json;
use std::time::{Duration, Instant};

/// Aligning over the pins: a twentieth of the speed, so the smallest push past the dead band
/// moves the part under a tenth of a millimetre per second and turns it under a tenth of a
/// degree per second (the holes, some hundred millimetres from the tool, must come within
/// 0.04 mm of their pins).
const FINE_GAIT: Gait = Gait {
    speed_scale: 0.05,
    speed_cap_m_per_s: 0.002,
    rate_cap_rad_per_s: 0.2 * std::f64::consts::PI / 180.0,
};
/// Pressing onto the pins and the face.
const SEATING_SPEED_SCALE: f64 = 0.1;

/// Travelling to the face. The 100 kg, 1500 mm panel goes slower and turns slower: its
/// rotational inertia about the tool (centre of mass 135 mm below it) is the larger.
fn travel_gait(name: ScenarioName) -> Gait {
    match name {
        ScenarioName::CabinPanel => Gait {
            speed_scale: 0.3,
            speed_cap_m_per_s: 0.025,
            rate_cap_rad_per_s: 3f64.to_radians(),
        },
        ScenarioName::OnboardUnit => Gait {
            speed_scale: 0.5,
            speed_cap_m_per_s: 0.04,
            rate_cap_rad_per_s: 5f64.to_radians(),
        },
    }
}

mod calibration;
mod heartbeat;

use heartbeat::Heartbeat;

struct Run<'a> {
    op: Api,
    eng: Api,
    tech: &'a dyn Technician,
    options: &'a Options,
    /// The assembly session, once open (after the calibration).
    assembly_id: Option<i64>,
    started: Instant,
    log: Vec<StepLog>,
    calibrations: Vec<CalibrationResult>,
    /// The seating's stretch on the cell's clock, s (open-ended while it runs), for the
    /// report's seating section.
    seating: Option<(f64, f64)>,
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
    let heartbeat = Heartbeat::start(&op)?;
    let recorder = Recorder::start(op.url(), op.token()).await?;
    let result = sequence(name, options, technician, &op, &eng).await;
    let lapses = heartbeat.stop();
    let resends = op.resends() + eng.resends();
    eprintln!(
        "[counts] enabling lapses (each pressed again) {lapses}; commands sent again after \
         no_answer {}, after data_not_fresh {}",
        resends.no_answer, resends.data_not_fresh
    );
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
        report::RunLog {
            steps: &run.log,
            calibrations: &run.calibrations,
            seating: run.seating,
            enabling_lapses: lapses,
            resends,
        },
        &record,
        &samples,
        message.as_deref(),
    )?;
    match failure {
        None => Ok(report),
        Some(e) => Err(e),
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
    let mut run = Run {
        op: op.clone(),
        eng: eng.clone(),
        tech,
        options,
        assembly_id: None,
        started: Instant::now(),
        log: Vec::new(),
        calibrations: Vec::new(),
        seating: None,
    };
    let outcome = async {
        // Calibrated first: the assembly record names the calibration in force when its
        // session opens (the one the guiding and the unload use).
        run.calibrate().await?;
        run.open_session(name).await?;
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
            let _ = run.abort(name, &e).await;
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
    /// Logs a step, and writes it into the assembly record once the session is open.
    async fn step(&mut self, text: String) -> Result<(), ScenarioError> {
        tracing::info!(step = %text, "scenario");
        if let Some(id) = self.assembly_id {
            self.op
                .post(
                    &format!("/api/assembly/{id}/steps"),
                    Some(json!({ "text": text })),
                )
                .await?;
        }
        eprintln!("[{:7.2} s] {text}", self.started.elapsed().as_secs_f64());
        self.log.push(StepLog {
            t_s: self.started.elapsed().as_secs_f64(),
            text,
            recorded: self.assembly_id.is_some(),
        });
        Ok(())
    }

    /// Opens the assembly session (the record takes the calibration in force now) and writes
    /// the calibration that preceded it as its first step.
    async fn open_session(&mut self, name: ScenarioName) -> Result<(), ScenarioError> {
        let ack = self
            .op
            .post(
                "/api/assembly/start",
                Some(json!({
                    "structure_serial": "SIM-CABIN-001",
                    "part_number": name.slug(),
                    "part_serial": format!("SIM-{}", name.slug().to_uppercase()),
                })),
            )
            .await?;
        let id = ack["id"]
            .as_i64()
            .ok_or_else(|| ScenarioError::Unexpected(format!("assembly ack without id: {ack}")))?;
        self.assembly_id = Some(id);
        let record = self.record().await?;
        let masses: Vec<String> = self
            .calibrations
            .iter()
            .map(|c| format!("{:?} {:.2} kg", c.stage, c.mass_kg).to_lowercase())
            .collect();
        let text = match record.calibration_id {
            Some(c) => format!(
                "assembly session opened with calibration {c} in force ({}; calibrated and verified before it)",
                masses.join(", ")
            ),
            None => "assembly session opened with no accepted calibration in force".into(),
        };
        self.step(text).await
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

    async fn settings(&self) -> Result<Settings, ScenarioError> {
        let value = self.op.get("/api/settings").await?;
        serde_json::from_value(value)
            .map_err(|e| ScenarioError::Unexpected(format!("settings: {e}")))
    }

    /// Guides the part through the scenario's waypoints to just off the face, aligned over
    /// the pins: travelling at the scenario's speed scale, aligning at the fine one (as an
    /// operator turns the speed down for the last millimetres).
    async fn approach(&mut self, name: ScenarioName) -> Result<Plan, ScenarioError> {
        let window = HandWindow::from_settings(&self.settings().await?);
        let plan = approach::plan(&self.op, name, self.options).await?;
        let travel = travel_gait(name);
        self.start_guiding(json!({ "kind": "free" }), travel.speed_scale)
            .await?;
        self.step(format!(
            "hand guiding (free, speed scale {}) to the mounting face",
            travel.speed_scale
        ))
        .await?;
        for (i, waypoint) in plan.waypoints.iter().enumerate() {
            let gait = match waypoint.precision {
                Precision::Fine => FINE_GAIT,
                Precision::Coarse | Precision::Close => travel,
            };
            if gait.speed_scale != travel.speed_scale {
                self.start_guiding(json!({ "kind": "free" }), gait.speed_scale)
                    .await?;
            }
            let point = plan.tool_point_in_payload_mm;
            let started = Instant::now();
            let timeout = Duration::from_secs(120);
            let (mm, deg, holes_mm) =
                hand::steer(&self.op, &waypoint.target, &window, &gait, point, timeout).await?;
            let holes = if waypoint.target.holes.is_some() {
                format!(", every hole within {holes_mm:.3} mm of its pin")
            } else {
                String::new()
            };
            self.step(format!(
                "waypoint {}: {}, reached within {mm:.2} mm, {deg:.3} deg{holes} in {:.1} s (speed scale {})",
                i + 1,
                waypoint.what,
                started.elapsed().as_secs_f64(),
                gait.speed_scale
            ))
            .await?;
        }
        Ok(plan)
    }

    /// Starts (or changes) the guiding and waits until the state shows it: the command is
    /// answered when the cell took it; the state the runner then reads may be the snapshot of
    /// the cycle before.
    async fn start_guiding(
        &self,
        sub_mode: serde_json::Value,
        speed_scale: f64,
    ) -> Result<(), ScenarioError> {
        let body = json!({ "sub_mode": sub_mode, "speed_scale": speed_scale });
        let shown = move |f: &featherlift_protocol::telemetry::TelemetryFrame| matches!(f.mode, Mode::HandGuiding { speed_scale: s, .. } if (s - speed_scale).abs() < 1e-9);
        self.op
            .post_idempotent("/api/guiding/start", Some(body), shown)
            .await?;
        self.op
            .wait_for(
                "the guiding to show in the state",
                Duration::from_secs(2),
                |f| {
                    matches!(f.mode, Mode::HandGuiding { speed_scale: s, .. } if (s - speed_scale).abs() < 1e-9)
                },
            )
            .await
            .map(|_| ())
    }

    /// Presses the part onto the pins and the face, then the technician fastens it.
    async fn seat_and_fasten(&mut self, plan: &Plan) -> Result<(), ScenarioError> {
        let window = HandWindow::from_settings(&self.settings().await?);
        // Translation only, slow: fine control of the speed just past the dead band.
        self.start_guiding(json!({ "kind": "translation_only" }), SEATING_SPEED_SCALE)
            .await?;
        // The seating's stretch for the report, open-ended until it is done (a failed seating
        // is the one to read).
        let from_s = hand::cell_time_s(&self.op.state().await?);
        self.seating = Some((from_s, f64::INFINITY));
        let seated = seat::seat(
            &self.op,
            self.tech,
            plan,
            &window,
            SEATING_SPEED_SCALE,
            Duration::from_secs(90),
        )
        .await?;
        self.seating = Some((from_s, seated.ended_cell_s));
        self.op
            .post_idempotent("/api/guiding/stop", None, |f| f.mode == Mode::Idle)
            .await?;
        self.step(format!(
            "seated on the locating pins and the face in {:.1} s ({:.2} mm gap, {:.3} mm sideways); hands off, guiding stopped",
            seated.after_s, seated.gap_mm, seated.sideways_mm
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
    async fn abort(&mut self, name: ScenarioName, e: &ScenarioError) -> Result<(), ScenarioError> {
        let _ = hand::let_go(&self.op).await;
        if self.assembly_id.is_none() {
            // Failed before the session: one is opened to record the aborted attempt.
            self.open_session(name).await?;
        }
        let Some(id) = self.assembly_id else {
            return Ok(());
        };
        let body = json!({ "result": "aborted", "remarks": format!("scenario runner: {e}") });
        self.op
            .post(&format!("/api/assembly/{id}/finish"), Some(body))
            .await
            .map(|_| ())
    }

    /// The assembly record as the server keeps it.
    async fn record(&self) -> Result<AssemblyRecord, ScenarioError> {
        let id = self
            .assembly_id
            .ok_or_else(|| ScenarioError::Unexpected("no assembly session was opened".into()))?;
        let value = self.op.get(&format!("/api/assembly/{id}")).await?;
        serde_json::from_value(value)
            .map_err(|e| ScenarioError::Unexpected(format!("assembly record: {e}")))
    }

    async fn finish(&mut self) -> Result<AssemblyRecord, ScenarioError> {
        let id = self
            .assembly_id
            .ok_or_else(|| ScenarioError::Unexpected("no assembly session was opened".into()))?;
        let body = json!({ "result": "completed", "remarks": "scenario runner" });
        self.op
            .post(&format!("/api/assembly/{id}/finish"), Some(body))
            .await?;
        self.record().await
    }
}
