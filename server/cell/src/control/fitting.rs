//! The calibration fit, off the cell thread.
//!
//! The cell thread collects one averaged [`CalibrationSample`] per pose into a fixed array and
//! hands the whole set to the fit worker as a `Copy` [`FitJob`] (`try_send`, no allocation). The
//! worker runs the core's least-squares fit (which allocates), keeps the full result with its raw
//! samples for the server ([`CalibrationRecord`], read through
//! [`CellHandle::last_calibration`](super::CellHandle::last_calibration)), and sends back a `Copy`
//! [`FitOutcome`] that the cell thread picks up with `try_recv` on a later cycle.

use super::api::MAX_CALIBRATION_POSES;
use super::snapshot::{CalibrationStage, CalibrationSummary, FixedText, MountedLoads};
use featherlift_core::calibration::{
    CalibrationError, CalibrationOptions, CalibrationResult, CalibrationSample, fit_joint,
};
use featherlift_core::{LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Unit, Vector3};
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Arc, Mutex};

/// One stage's averaged samples, fixed size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FitJob {
    pub(crate) stage: CalibrationStage,
    pub(crate) loads: MountedLoads,
    pub(crate) samples: [CalibrationSample; MAX_CALIBRATION_POSES],
    pub(crate) count: usize,
    /// The accepted fixture load (payload stage only): the payload is the fitted total minus it.
    pub(crate) fixture: Option<LoadParameters>,
    pub(crate) thresholds: Thresholds,
    pub(crate) down_in_base: Unit<Vector3<f64>>,
    pub(crate) sensor_from_tool: Isometry3<f64>,
}

/// A fitted stage, as the cell thread keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FittedStage {
    pub(crate) summary: CalibrationSummary,
    pub(crate) loads: MountedLoads,
    /// The stage's own load (fixture alone, or payload alone); NONE for the offset stage.
    pub(crate) load: LoadParameters,
    pub(crate) offset_in_sensor: Wrench,
}

/// What the worker sends back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum FitOutcome {
    Fitted(FittedStage),
    Failed {
        stage: CalibrationStage,
        reason: FixedText,
    },
}

/// The full result of the last fit, with its raw samples, for the server to store.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRecord {
    /// Which stage.
    pub stage: CalibrationStage,
    /// The mounted loads during the run.
    pub loads: MountedLoads,
    /// The averaged sample at every pose.
    pub samples: Vec<CalibrationSample>,
    /// The core's fit (None for the offset stage, which is a plain mean).
    pub result: Option<Result<CalibrationResult, CalibrationError>>,
    /// The summary the cell uses.
    pub summary: Option<CalibrationSummary>,
}

/// The cell thread's end of the worker.
#[derive(Debug)]
pub(crate) struct FitWorker {
    pub(crate) jobs: SyncSender<FitJob>,
    pub(crate) outcomes: Receiver<FitOutcome>,
}

/// Starts the worker thread; `record` receives every finished fit.
pub(crate) fn start(record: Arc<Mutex<Option<CalibrationRecord>>>) -> std::io::Result<FitWorker> {
    let (jobs, job_rx) = std::sync::mpsc::sync_channel::<FitJob>(1);
    let (outcome_tx, outcomes) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("calibration-fit".into())
        .spawn(move || {
            while let Ok(job) = job_rx.recv() {
                let (outcome, full) = run(&job);
                if let Ok(mut slot) = record.lock() {
                    *slot = Some(full);
                }
                if outcome_tx.send(outcome).is_err() {
                    break;
                }
            }
        })?;
    Ok(FitWorker { jobs, outcomes })
}

/// Runs one fit (on the worker thread; public within the crate for tests).
pub(crate) fn run(job: &FitJob) -> (FitOutcome, CalibrationRecord) {
    let samples = job.samples[..job.count].to_vec();
    let mut record = CalibrationRecord {
        stage: job.stage,
        loads: job.loads,
        samples,
        result: None,
        summary: None,
    };
    if job.stage == CalibrationStage::Offset {
        let fitted = offset_stage(job);
        record.summary = Some(fitted.summary);
        return (FitOutcome::Fitted(fitted), record);
    }
    let mut options =
        CalibrationOptions::new(job.down_in_base, job.sensor_from_tool, &job.thresholds);
    options.max_mass_kg = 300.0;
    let result = fit_joint(&record.samples, &options);
    let outcome = match &result {
        Ok(fit) => {
            let fitted = fitted_stage(job, fit);
            record.summary = Some(fitted.summary);
            FitOutcome::Fitted(fitted)
        }
        Err(e) => FitOutcome::Failed {
            stage: job.stage,
            reason: FixedText::new(&e.to_string()),
        },
    };
    record.result = Some(result);
    (outcome, record)
}

fn offset_stage(job: &FitJob) -> FittedStage {
    let n = job.count.max(1) as f64;
    let mean = job.samples[..job.count]
        .iter()
        .fold(Wrench::ZERO, |acc, s| acc + s.wrench_in_sensor)
        * (1.0 / n);
    let spread = job.samples[..job.count]
        .iter()
        .map(|s| (s.wrench_in_sensor - mean).force.norm_squared())
        .sum::<f64>();
    let summary = CalibrationSummary {
        stage: CalibrationStage::Offset,
        r: 1.0,
        sigma_n: (spread / (3.0 * n)).sqrt(),
        sigma_nm: 0.0,
        mass_kg: 0.0,
        com_in_tool_m: Vector3::zeros(),
        offset_in_sensor: mean,
        valid: mean.is_finite(),
        pose_count: job.count,
    };
    FittedStage {
        summary,
        loads: job.loads,
        load: LoadParameters::NONE,
        offset_in_sensor: mean,
    }
}

fn fitted_stage(job: &FitJob, fit: &CalibrationResult) -> FittedStage {
    let total = fit.load();
    let load = match job.fixture {
        Some(fixture) if job.stage == CalibrationStage::Payload => payload_of(&total, &fixture),
        _ => total,
    };
    let com_in_tool = job
        .sensor_from_tool
        .inverse_transform_point(&load.com_in_sensor.into())
        .coords;
    let summary = CalibrationSummary {
        stage: job.stage,
        r: fit
            .quality
            .force_correlation
            .min(fit.quality.torque_correlation),
        sigma_n: fit.quality.force_sigma_n,
        sigma_nm: fit.quality.torque_sigma_nm,
        mass_kg: load.mass_kg,
        com_in_tool_m: com_in_tool,
        offset_in_sensor: fit.offset_in_sensor,
        valid: fit.verdict.accepted,
        pose_count: job.count,
    };
    FittedStage {
        summary,
        loads: job.loads,
        load,
        offset_in_sensor: fit.offset_in_sensor,
    }
}

/// The payload alone, from the fitted total (fixture + payload) and the accepted fixture.
pub(crate) fn payload_of(total: &LoadParameters, fixture: &LoadParameters) -> LoadParameters {
    let mass_kg = total.mass_kg - fixture.mass_kg;
    if mass_kg <= 0.0 {
        return LoadParameters {
            mass_kg,
            com_in_sensor: Vector3::zeros(),
        };
    }
    let com_in_sensor =
        (total.com_in_sensor * total.mass_kg - fixture.com_in_sensor * fixture.mass_kg) / mass_kg;
    LoadParameters {
        mass_kg,
        com_in_sensor,
    }
}
