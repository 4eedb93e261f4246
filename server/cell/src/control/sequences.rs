//! The guided sequences, one cycle at a time: hand guiding (the follow law), calibration (visit
//! each planned pose, settle, average, then fit off-thread), verification at rest, and gravity
//! unload (ramp the support down, pause, abort back to full support; in [`super::unloading`]).
//!
//! [`desired_twist`] advances the current mode by one cycle and returns the twist it wants (base
//! frame, about the TCP). It never moves anything itself: the motion stage
//! ([`super::motion::apply`]) gates, limits and integrates it.

use super::api::{MAX_CALIBRATION_POSES, PosePlan};
use super::controller::{Controller, Mode};
use super::events::ExitCause;
use super::fitting::{FitJob, FitOutcome};
use super::snapshot::{CalibrationPhase, CalibrationStage, GuidingSubMode};
use featherlift_core::calibration::CalibrationSample;
use featherlift_core::{Twist, Wrench};
use nalgebra::{Isometry3, Vector3};

/// What a mode wants this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Desired {
    /// Base frame, about the TCP.
    pub(crate) twist: Twist,
    /// Fraction of the speed limits this motion may use (guiding scale, automatic scale).
    pub(crate) speed_scale: f64,
    /// Hand guiding: the calibration gate must pass for any motion.
    pub(crate) needs_gate: bool,
}

impl Desired {
    pub(crate) const STILL: Desired = Desired {
        twist: Twist::ZERO,
        speed_scale: 1.0,
        needs_gate: false,
    };
}

/// A calibration stage in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CalibrationRun {
    pub(crate) stage: CalibrationStage,
    pub(crate) plan: PosePlan,
    pub(crate) index: usize,
    pub(crate) phase: CalibrationPhase,
    pub(crate) phase_since_ns: u64,
    pub(crate) samples: [CalibrationSample; MAX_CALIBRATION_POSES],
    pub(crate) done: usize,
    pub(crate) distance_m: f64,
    /// Remaining rotation to the current pose, rad (moving phase).
    pub(crate) angle_rad: f64,
    /// Enabled time spent moving to and settling at the current pose, s (bounded by
    /// `calibration_pose_timeout_s`).
    pub(crate) pose_time_s: f64,
    /// The fit job could not be queued yet (worker busy); retried each cycle.
    pub(crate) job_queued: bool,
}

impl CalibrationRun {
    pub(crate) fn new(stage: CalibrationStage, plan: PosePlan, now_ns: u64) -> Self {
        let blank = CalibrationSample {
            base_from_sensor: Default::default(),
            wrench_in_sensor: Wrench::ZERO,
        };
        Self {
            stage,
            plan,
            index: 0,
            phase: CalibrationPhase::Moving,
            phase_since_ns: now_ns,
            samples: [blank; MAX_CALIBRATION_POSES],
            done: 0,
            distance_m: f64::NAN,
            angle_rad: f64::NAN,
            pose_time_s: 0.0,
            job_queued: false,
        }
    }
}

/// Verification at rest: averages the external wrench.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VerificationRun {
    pub(crate) sum_in_tool: Wrench,
    pub(crate) count: u32,
}

/// Advances the mode by one cycle and returns what it wants.
pub(crate) fn desired_twist(c: &mut Controller) -> Desired {
    match c.mode {
        Mode::Guiding {
            sub_mode,
            speed_scale,
        } => guiding(c, sub_mode, speed_scale),
        Mode::Calibrating(mut run) => {
            let desired = calibrating(c, &mut run);
            if let Mode::Calibrating(_) = c.mode {
                c.mode = Mode::Calibrating(run);
            }
            desired
        }
        Mode::Verifying(mut run) => {
            verifying(c, &mut run);
            if let Mode::Verifying(_) = c.mode {
                c.mode = Mode::Verifying(run);
            }
            Desired::STILL
        }
        Mode::Unloading(mut run) => {
            let desired = super::unloading::unloading(c, &mut run);
            if let Mode::Unloading(_) = c.mode {
                c.mode = Mode::Unloading(run);
            }
            desired
        }
        _ => Desired::STILL,
    }
}

fn guiding(c: &mut Controller, sub_mode: GuidingSubMode, speed_scale: f64) -> Desired {
    let (Some(filtered), Some(tool)) = (c.estimates.filtered_in_tool, c.measured_tool) else {
        c.deadband.reset();
        return Desired {
            needs_gate: true,
            ..Desired::STILL
        };
    };
    let shaped = shape_for_sub_mode(&filtered, sub_mode);
    let gated = c.deadband.update(&shaped, c.cycle_s);
    let command = c.follow.command(&gated, &tool.rotation);
    if let Some(reason) = command.stop {
        c.latch(super::view::stop_cause(reason));
        return Desired::STILL;
    }
    let twist = command.twist_in_tool.rotated(&tool.rotation) * speed_scale;
    Desired {
        twist,
        speed_scale,
        needs_gate: true,
    }
}

/// Removes what the sub-mode does not let move.
fn shape_for_sub_mode(wrench_in_tool: &Wrench, sub_mode: GuidingSubMode) -> Wrench {
    match sub_mode {
        GuidingSubMode::Free => *wrench_in_tool,
        GuidingSubMode::TranslationOnly => Wrench::new(wrench_in_tool.force, Vector3::zeros()),
        GuidingSubMode::RotationOnly => Wrench::new(Vector3::zeros(), wrench_in_tool.torque),
        // Axis locks are applied by the follow law (set when guiding starts).
        GuidingSubMode::Locks(_) => *wrench_in_tool,
        GuidingSubMode::Insertion { axis_in_tool } => {
            let axis = axis_in_tool.try_normalize(1e-9).unwrap_or_else(Vector3::z);
            Wrench::new(axis * wrench_in_tool.force.dot(&axis), Vector3::zeros())
        }
    }
}

/// Proportional approach of a target pose, capped at the automatic speed.
fn approach(c: &Controller, target: &Isometry3<f64>) -> (Twist, f64, f64) {
    let Some(now) = c.target.map(|t| t.base_from_tool) else {
        return (Twist::ZERO, f64::NAN, f64::NAN);
    };
    let error_m = target.translation.vector - now.translation.vector;
    let error_rad = (target.rotation * now.rotation.inverse()).scaled_axis();
    const GAIN_PER_S: f64 = 4.0;
    let scale = c.supervision.automatic_speed_scale;
    let cap = |v: Vector3<f64>, max: f64| {
        let n = v.norm();
        if n > max && n > 0.0 { v * (max / n) } else { v }
    };
    let twist = Twist::new(
        cap(
            error_m * GAIN_PER_S,
            c.thresholds.linear_speed_max_m_per_s * scale,
        ),
        cap(
            error_rad * GAIN_PER_S,
            c.thresholds.angular_speed_max_rad_per_s * scale,
        ),
    );
    (twist, error_m.norm(), error_rad.norm())
}

fn calibrating(c: &mut Controller, run: &mut CalibrationRun) -> Desired {
    let automatic = c.supervision.automatic_speed_scale;
    if pose_timed_out(c, run) {
        return Desired::STILL;
    }
    match run.phase {
        CalibrationPhase::Moving => {
            let pose =
                c.kinematics.base_from_flange(&run.plan.joints[run.index]) * c.flange_from_tool;
            let (twist, distance_m, angle_rad) = approach(c, &pose);
            run.distance_m = distance_m;
            run.angle_rad = angle_rad;
            if distance_m < 1e-4 && angle_rad < 2e-4 {
                enter(run, CalibrationPhase::Settling, c.now_ns);
                return Desired::STILL;
            }
            Desired {
                twist,
                speed_scale: automatic,
                needs_gate: false,
            }
        }
        CalibrationPhase::Settling => {
            let settled = c.still_for(c.supervision.calibration_settle_s) && arrived(c);
            if settled {
                c.sensor.averaging = Some((Wrench::ZERO, 0));
                enter(run, CalibrationPhase::Averaging, c.now_ns);
            }
            Desired::STILL
        }
        CalibrationPhase::Averaging => {
            average_pose(c, run);
            Desired::STILL
        }
        CalibrationPhase::AwaitingDecision => {
            if !run.job_queued {
                queue_fit(c, run);
            }
            Desired::STILL
        }
    }
}

fn enter(run: &mut CalibrationRun, phase: CalibrationPhase, now_ns: u64) {
    if phase == CalibrationPhase::Moving {
        run.pose_time_s = 0.0;
    }
    run.phase = phase;
    run.phase_since_ns = now_ns;
}

/// Bounds the time to reach and settle at a pose: enabled time only (a released hold-to-run
/// pauses the clock). Past the limit the run is abandoned with its cause; the arm holds.
fn pose_timed_out(c: &mut Controller, run: &mut CalibrationRun) -> bool {
    if !matches!(
        run.phase,
        CalibrationPhase::Moving | CalibrationPhase::Settling
    ) {
        return false;
    }
    if c.conditions().all_hold() {
        run.pose_time_s += c.cycle_s;
    }
    let limit_s = c.supervision.calibration_pose_timeout_s;
    if run.pose_time_s <= limit_s {
        return false;
    }
    c.calibration_failure = Some(super::snapshot::FixedText::new(
        "a calibration pose was not reached within the allowed time; the run was abandoned \
         (see last_exit for the pose and the limit that held the arm)",
    ));
    c.book.pending = None;
    let cause = ExitCause::PoseTimeout {
        pose_index: run.index,
        limit_s,
        distance_m: run.distance_m,
        angle_rad: run.angle_rad,
        held_by: c.motion_limit,
    };
    c.leave(Mode::Idle, cause);
    true
}

/// The measured joints are at the commanded ones.
fn arrived(c: &Controller) -> bool {
    match (c.robot, c.target) {
        (Some(state), Some(target)) => {
            (0..6).all(|i| (state.joints_rad[i] - target.joints[i]).abs() < 2e-4)
        }
        _ => false,
    }
}

fn average_pose(c: &mut Controller, run: &mut CalibrationRun) {
    let elapsed_s = c.now_ns.saturating_sub(run.phase_since_ns) as f64 * 1e-9;
    if elapsed_s < c.supervision.averaging_s {
        return;
    }
    let (Some((sum, n)), Some(tool)) = (c.sensor.averaging.take(), c.measured_tool) else {
        // Averaging was interrupted (a hold): settle again.
        enter(run, CalibrationPhase::Settling, c.now_ns);
        return;
    };
    if n == 0 {
        enter(run, CalibrationPhase::Settling, c.now_ns);
        return;
    }
    let mean = sum * (1.0 / f64::from(n));
    run.samples[run.done] = CalibrationSample::from_tool_pose(&tool, &c.sensor_from_tool, mean);
    run.done += 1;
    if run.done < run.plan.count {
        run.index += 1;
        enter(run, CalibrationPhase::Moving, c.now_ns);
    } else {
        enter(run, CalibrationPhase::AwaitingDecision, c.now_ns);
        queue_fit(c, run);
    }
}

fn queue_fit(c: &mut Controller, run: &mut CalibrationRun) {
    let fixture = match run.stage {
        CalibrationStage::Payload => c
            .book
            .fixture
            .filter(|f| f.loads.fixture == c.book.mounted.fixture)
            .map(|f| f.load),
        _ => None,
    };
    let job = FitJob {
        stage: run.stage,
        loads: c.book.mounted,
        samples: run.samples,
        count: run.done,
        fixture,
        thresholds: c.thresholds,
        down_in_base: c.down_in_base,
        sensor_from_tool: c.sensor_from_tool,
    };
    run.job_queued = c.fit.jobs.try_send(job).is_ok();
}

/// The worker finished a fit.
pub(crate) fn fit_finished(c: &mut Controller, outcome: FitOutcome) {
    if !matches!(c.mode, Mode::Calibrating(run) if run.phase == CalibrationPhase::AwaitingDecision)
    {
        return; // the run was abandoned (stop, fault): the result is not offered
    }
    match outcome {
        FitOutcome::Fitted(fitted) => c.book.pending = Some(fitted),
        FitOutcome::Failed { reason, .. } => {
            c.calibration_failure = Some(reason);
            c.leave(Mode::Idle, ExitCause::FitFailed);
        }
    }
}

fn verifying(c: &mut Controller, run: &mut VerificationRun) {
    let Some(external) = c.estimates.external_in_tool.filter(|_| c.still_for(0.3)) else {
        return;
    };
    run.sum_in_tool = run.sum_in_tool + external;
    run.count += 1;
    if f64::from(run.count) * c.cycle_s >= c.supervision.averaging_s * 2.0 {
        let mean = run.sum_in_tool * (1.0 / f64::from(run.count));
        c.book.residual = Some(super::book::VerifiedResidual {
            loads: c.book.mounted,
            wrench_in_tool: mean,
        });
        c.leave(Mode::Idle, ExitCause::Completed);
    }
}

/// The residual at rest is creeping towards Fmin (or Mmin).
pub(crate) fn drift_warning(c: &Controller) -> bool {
    let Some(rest) = c.estimates.rest_in_sensor else {
        return false;
    };
    let f = c.supervision.drift_warning_fraction;
    rest.force.norm() > f * c.thresholds.force_min_n
        || rest.torque.norm() > f * c.thresholds.torque_min_nm
}
