//! What the controller shows: its internal state mapped to the public [`CellSnapshot`] and
//! [`RecordSample`] (plain `Copy` data, built without allocation every cycle).

use super::controller::{Controller, Mode};
use super::snapshot::{
    CalibrationProgress, CellMode, CellSnapshot, RecordSample, StopCause, UnloadProgress,
};
use featherlift_core::follow::StopReason;

/// The public mode of an internal mode.
pub(crate) fn cell_mode(mode: &Mode) -> CellMode {
    match *mode {
        Mode::Disconnected => CellMode::Disconnected,
        Mode::Idle => CellMode::Idle,
        Mode::Calibrating(run) => CellMode::Calibrating {
            stage: run.stage,
            pose_index: run.index,
            pose_count: run.plan.count,
            phase: run.phase,
        },
        Mode::Verifying(_) => CellMode::Verifying,
        Mode::Guiding {
            sub_mode,
            speed_scale,
        } => CellMode::HandGuiding {
            sub_mode,
            speed_scale,
        },
        Mode::Unloading(run) => CellMode::Unloading { phase: run.phase },
        Mode::Stopped(cause) => CellMode::ProtectiveStop { cause },
        Mode::Faulted(cause) => CellMode::Fault { cause },
    }
}

/// The follow law's stop request as a stop cause.
pub(crate) fn stop_cause(reason: StopReason) -> StopCause {
    match reason {
        StopReason::ForceAboveMax { force_n, max_n } => StopCause::ForceLimit {
            force_n,
            limit_n: max_n,
        },
        StopReason::TorqueAboveMax { torque_nm, max_nm } => StopCause::TorqueLimit {
            torque_nm,
            limit_nm: max_nm,
        },
        StopReason::NonFiniteWrench => StopCause::SensorNonFinite,
    }
}

pub(crate) fn snapshot(c: &Controller) -> CellSnapshot {
    let calibration_progress = match c.mode {
        Mode::Calibrating(run) => Some(CalibrationProgress {
            stage: run.stage,
            poses_done: run.done,
            pose_count: run.plan.count,
            current_pose: run.index,
            phase: run.phase,
            distance_to_pose_m: run.distance_m,
            collision_deviation_n: c
                .calibration_guard
                .map(|g| [g.deviation_n, g.peak_n, g.limit_n]),
        }),
        _ => None,
    };
    let unload = match c.mode {
        Mode::Unloading(run) => Some(UnloadProgress {
            weight_n: run.profile.weight_n(),
            target_support_n: run.target_n,
            measured_support_n: run.measured_n,
            elapsed_s: run.elapsed_s,
            duration_s: run.profile.duration_s(),
            force_change_n: run.change_n,
            force_change_peak_n: run.change_peak_n,
        }),
        _ => None,
    };
    let book = &c.book;
    let mounted = |s: &Option<super::fitting::FittedStage>| s.map(|f| f.summary);
    CellSnapshot {
        robot_sequence: c.robot.map_or(0, |r| r.sequence),
        timestamp_ns: c.now_ns,
        mode: cell_mode(&c.mode),
        last_stop: c.last_stop,
        last_exit: c.last_exit,
        motion_limit: c.motion_limit,
        approach_speed_cap_m_per_s: c.approach_cap_m_per_s,
        joints_rad: c.robot.map(|r| r.joints_rad),
        base_from_flange: c.measured_tool.map(|t| t * c.flange_from_tool.inverse()),
        base_from_tool: c.measured_tool,
        commanded_joints_rad: c.target.map(|t| t.joints),
        raw_wrench_in_sensor: c.estimates.raw_in_sensor,
        external_wrench_in_tool: c.estimates.external_in_tool,
        filtered_wrench_in_tool: c.estimates.filtered_in_tool,
        commanded_twist_in_base: c.twist,
        motion_limits: c.motion_limits,
        supervisor: c.supervisor_status(),
        enabling_holder: c.enabling.holder(),
        offset_calibration: mounted(&book.offset),
        fixture_calibration: mounted(&book.fixture),
        payload_calibration: mounted(&book.payload),
        pending_calibration: mounted(&book.pending),
        calibration_failure: c.calibration_failure,
        calibration_progress,
        mounted_loads: book.mounted,
        residual_at_rest_in_tool: book
            .residual
            .filter(|r| r.loads == book.mounted)
            .map(|r| r.wrench_in_tool),
        unload,
        fastened: c.fastened,
        counters: c.counters,
        timing: c.timing,
    }
}

pub(crate) fn record_sample(c: &Controller) -> Option<RecordSample> {
    let robot = c.robot?;
    let unload_support_n = match c.mode {
        Mode::Unloading(run) => run.measured_n.map(|m| (run.target_n, m)),
        _ => None,
    };
    Some(RecordSample {
        robot_sequence: robot.sequence,
        timestamp_ns: robot.timestamp_ns,
        joints_rad: robot.joints_rad,
        raw_wrench_in_sensor: c.estimates.raw_in_sensor.filter(|_| c.sensor_fresh),
        external_wrench_in_tool: c.estimates.external_in_tool,
        commanded_twist_in_base: c.twist,
        unload_support_n,
        sample_age_ns: c
            .sensor
            .newest
            .map(|n| c.now_ns.saturating_sub(n.timestamp_ns)),
        counters: c.counters,
    })
}
