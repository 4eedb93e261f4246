//! The cell's snapshot (SI, frames in names) → the wire's [`TelemetryFrame`] (mm, degrees).

pub use super::causes::{exit_cause, fault_cause, limit_cause, stop_cause};
use featherlift_cell::control::{
    CalibrationPhase, CalibrationProgress as CellProgress, CalibrationStage, CalibrationSummary,
    CellMode, CellSnapshot, GuidingSubMode as CellSubMode, LockFrame, StopCause,
    UnloadPhase as CellUnloadPhase,
};
use featherlift_core::follow::AxisLocks;
use featherlift_core::{Twist, Wrench, abc_deg_from_rotation};
use featherlift_protocol::calibration::{CalibrationProgress, Phase, Stage};
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::motion::GuidingSubMode;
use featherlift_protocol::settings::{LockFrameWire, WireAxisLocks};
use featherlift_protocol::telemetry::{
    Cause, CellCounters, FitSummary, Mode, SimFlags, SupervisorFlags, TelemetryFrame, UnloadPhase,
    UnloadProgress, WireTwist,
};
use featherlift_protocol::{WirePose, WireWrench};
use nalgebra::Isometry3;

/// A wrench on the wire.
pub fn wire_wrench(w: &Wrench) -> WireWrench {
    WireWrench {
        force_n: [w.force.x, w.force.y, w.force.z],
        torque_nm: [w.torque.x, w.torque.y, w.torque.z],
    }
}

/// A pose on the wire (mm, KUKA ABC degrees).
pub fn wire_pose(p: &Isometry3<f64>) -> WirePose {
    let t = p.translation.vector * 1000.0;
    let (a, b, c) = abc_deg_from_rotation(&p.rotation);
    WirePose {
        position_mm: [t.x, t.y, t.z],
        abc_deg: [a, b, c],
    }
}

fn wire_twist(t: &Twist) -> WireTwist {
    WireTwist {
        linear_mm_per_s: [
            t.linear.x * 1000.0,
            t.linear.y * 1000.0,
            t.linear.z * 1000.0,
        ],
        angular_deg_per_s: [
            t.angular.x.to_degrees(),
            t.angular.y.to_degrees(),
            t.angular.z.to_degrees(),
        ],
    }
}

/// The wire's stage.
pub fn wire_stage(s: CalibrationStage) -> Stage {
    match s {
        CalibrationStage::Offset => Stage::Offset,
        CalibrationStage::Fixture => Stage::Fixture,
        CalibrationStage::Payload => Stage::Payload,
    }
}

/// The cell's stage.
pub fn cell_stage(s: Stage) -> CalibrationStage {
    match s {
        Stage::Offset => CalibrationStage::Offset,
        Stage::Fixture => CalibrationStage::Fixture,
        Stage::Payload => CalibrationStage::Payload,
    }
}

fn wire_phase(p: CalibrationPhase) -> Phase {
    match p {
        CalibrationPhase::Moving => Phase::Moving,
        CalibrationPhase::Settling => Phase::Settling,
        CalibrationPhase::Averaging => Phase::Averaging,
        CalibrationPhase::AwaitingDecision => Phase::AwaitingDecision,
    }
}

/// Axis locks on the wire.
pub fn wire_locks(l: &AxisLocks) -> WireAxisLocks {
    let frame = match l.frame {
        LockFrame::Tool => LockFrameWire::Tool,
        LockFrame::Base => LockFrameWire::Base,
    };
    WireAxisLocks {
        frame,
        linear: l.linear,
        angular: l.angular,
    }
}

/// Axis locks from the wire.
pub fn cell_locks(l: &WireAxisLocks) -> AxisLocks {
    let frame = match l.frame {
        LockFrameWire::Tool => LockFrame::Tool,
        LockFrameWire::Base => LockFrame::Base,
    };
    AxisLocks {
        frame,
        linear: l.linear,
        angular: l.angular,
    }
}

fn wire_sub_mode(m: &CellSubMode) -> GuidingSubMode {
    match m {
        CellSubMode::Free => GuidingSubMode::Free,
        CellSubMode::TranslationOnly => GuidingSubMode::TranslationOnly,
        CellSubMode::RotationOnly => GuidingSubMode::RotationOnly,
        CellSubMode::Locks(l) => GuidingSubMode::Locks {
            locks: wire_locks(l),
        },
        CellSubMode::Insertion { axis_in_tool } => GuidingSubMode::Insertion {
            axis_in_tool: [axis_in_tool.x, axis_in_tool.y, axis_in_tool.z],
        },
    }
}

/// The cell's mode on the wire.
pub fn wire_mode(m: &CellMode) -> Mode {
    match m {
        CellMode::Disconnected => Mode::Disconnected,
        CellMode::Idle => Mode::Idle,
        CellMode::Calibrating {
            stage,
            pose_index,
            pose_count,
            phase,
        } => Mode::Calibrating {
            stage: wire_stage(*stage),
            pose_index: *pose_index as u32,
            pose_count: *pose_count as u32,
            phase: wire_phase(*phase),
        },
        CellMode::Verifying => Mode::Verifying,
        CellMode::HandGuiding {
            sub_mode,
            speed_scale,
        } => Mode::HandGuiding {
            sub_mode: wire_sub_mode(sub_mode),
            speed_scale: *speed_scale,
        },
        CellMode::Unloading { phase } => Mode::Unloading {
            phase: match phase {
                CellUnloadPhase::Ramping => UnloadPhase::Ramping,
                CellUnloadPhase::Paused => UnloadPhase::Paused,
                CellUnloadPhase::Aborting => UnloadPhase::Aborting,
                CellUnloadPhase::Complete => UnloadPhase::Complete,
            },
        },
        CellMode::ProtectiveStop { cause } => Mode::ProtectiveStop {
            cause: stop_cause(cause),
        },
        CellMode::Fault { cause } => Mode::Fault {
            cause: fault_cause(cause),
        },
    }
}

/// A fit on the wire.
pub fn fit_summary(s: &CalibrationSummary) -> FitSummary {
    let c = s.com_in_tool_m * 1000.0;
    FitSummary {
        stage: wire_stage(s.stage),
        r: s.r,
        sigma_n: s.sigma_n,
        sigma_nm: s.sigma_nm,
        mass_kg: s.mass_kg,
        com_in_tool_mm: [c.x, c.y, c.z],
        offset_in_sensor: wire_wrench(&s.offset_in_sensor),
        valid: s.valid,
        pose_count: s.pose_count as u32,
    }
}

fn progress(p: &CellProgress) -> CalibrationProgress {
    CalibrationProgress {
        stage: wire_stage(p.stage),
        poses_done: p.poses_done as u32,
        pose_count: p.pose_count as u32,
        current_pose: p.current_pose as u32,
        phase: wire_phase(p.phase),
        distance_to_pose_mm: p.distance_to_pose_m * 1000.0,
        collision_monitor: p
            .collision_deviation_n
            .map(|[deviation_n, peak_n, limit_n]| {
                featherlift_protocol::calibration::CollisionMonitor {
                    deviation_n,
                    peak_n,
                    limit_n,
                }
            }),
    }
}

/// What the server adds to the cell's snapshot.
#[derive(Debug, Clone, Default)]
pub struct ServerView {
    /// The sample counter.
    pub frame: u64,
    /// On the simulated cell.
    pub simulated: bool,
    /// Lease holder's user name.
    pub lease_holder: Option<String>,
    /// SHA-256 of the settings in force, hex.
    pub settings_checksum: String,
    /// The open assembly session.
    pub open_assembly_id: Option<i64>,
    /// The stored id of the calibration result waiting for a decision.
    pub pending_calibration_id: Option<i64>,
    /// The simulated cell's ground truth (None on hardware).
    pub sim: Option<SimFlags>,
    /// Who asked for the last requested protective stop ("name (role)").
    pub stop_requested_by: Option<String>,
}

/// A stop cause with who asked for it when it is a requested stop.
fn stop_cause_by(c: &StopCause, view: &ServerView) -> Cause {
    let mut cause = stop_cause(c);
    if matches!(c, StopCause::Requested) {
        cause.by = view.stop_requested_by.clone();
    }
    cause
}

/// The technician's view of the simulated cell from its ground truth.
pub fn sim_flags(t: &featherlift_cell::sim::SimTruth) -> SimFlags {
    SimFlags {
        payload_on_arm: t.payload_on_arm,
        pins_engaged: t.pins_engaged,
        seated: t.seated,
        fastened: t.fastened,
        in_contact: t.in_contact,
        structure_support_n: t.weight_carried_by_structure_n,
        arm_support_n: t.weight_carried_by_arm_n,
        payload_pose_in_base: t.base_from_payload.as_ref().map(wire_pose),
    }
}

/// The whole frame.
pub fn telemetry_frame(s: &CellSnapshot, view: &ServerView) -> TelemetryFrame {
    let sv = &s.supervisor;
    TelemetryFrame {
        frame: view.frame,
        robot_sequence: s.robot_sequence,
        server_time_unix_ms: crate::store::now_unix_ms(),
        simulated: view.simulated,
        mode: match &s.mode {
            CellMode::ProtectiveStop { cause } => Mode::ProtectiveStop {
                cause: stop_cause_by(cause, view),
            },
            other => wire_mode(other),
        },
        last_stop: s.last_stop.as_ref().map(|c| stop_cause_by(c, view)),
        last_exit: s.last_exit.as_ref().map(exit_cause),
        motion_limit: s.motion_limit.as_ref().map(limit_cause),
        approach_speed_cap_mm_per_s: s.approach_speed_cap_m_per_s.map(|v| v * 1000.0),
        joints_deg: s.joints_rad.map(|q| q.map(f64::to_degrees)),
        tool_pose_in_base: s.base_from_tool.as_ref().map(wire_pose),
        flange_pose_in_base: s.base_from_flange.as_ref().map(wire_pose),
        raw_wrench_in_sensor: s.raw_wrench_in_sensor.as_ref().map(wire_wrench),
        external_wrench_in_tool: s.external_wrench_in_tool.as_ref().map(wire_wrench),
        filtered_wrench_in_tool: s.filtered_wrench_in_tool.as_ref().map(wire_wrench),
        commanded_twist_in_base: wire_twist(&s.commanded_twist_in_base),
        supervisor: SupervisorFlags {
            enabling: sv.enabling,
            robot_fresh: sv.robot_fresh,
            sensor_fresh: sv.sensor_fresh,
            calibration_valid: sv.calibration_valid,
            no_latch: sv.no_latch,
            within_limits: sv.within_limits,
            drift_warning: sv.drift_warning,
            standstill: sv.standstill,
        },
        lease_holder: view.lease_holder.clone(),
        settings_checksum: view.settings_checksum.clone(),
        calibration_progress: s.calibration_progress.as_ref().map(progress),
        offset_calibration: s.offset_calibration.as_ref().map(fit_summary),
        fixture_calibration: s.fixture_calibration.as_ref().map(fit_summary),
        payload_calibration: s.payload_calibration.as_ref().map(fit_summary),
        pending_calibration: s.pending_calibration.as_ref().map(fit_summary),
        pending_calibration_id: s.pending_calibration.and(view.pending_calibration_id),
        calibration_failure: s.calibration_failure.map(|t| t.as_str().to_owned()),
        mounted: MountedLoads {
            fixture: s.mounted_loads.fixture,
            payload: s.mounted_loads.payload,
        },
        residual_at_rest_in_tool: s.residual_at_rest_in_tool.as_ref().map(wire_wrench),
        unload: s.unload.map(|u| UnloadProgress {
            weight_n: u.weight_n,
            target_support_n: u.target_support_n,
            measured_support_n: u.measured_support_n,
            elapsed_s: u.elapsed_s,
            duration_s: u.duration_s,
        }),
        fastened: s.fastened,
        open_assembly_id: view.open_assembly_id,
        counters: CellCounters {
            cycles: s.counters.cycles,
            late_cycles: s.counters.late_cycles,
            sensor_stale: s.counters.sensor_stale,
            sensor_lost: s.counters.sensor_lost,
            robot_gaps: s.counters.robot_gaps,
            robot_late_holds: s.counters.robot_late_holds,
            late_reply_rebases: s.counters.late_reply_rebases,
            protective_stops: s.counters.protective_stops,
        },
        cycle_last_us: s.timing.last_us,
        cycle_max_us: s.timing.max_us,
        sim: view.sim,
    }
}
