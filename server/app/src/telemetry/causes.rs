//! The cell's causes on the wire: a stop ([`stop_cause`]), a fault, a sequence's end
//! ([`exit_cause`]) and a space limit ([`limit_cause`]), each as a stable code, its values as
//! [`Params`] and the English sentence.

use featherlift_cell::control::{
    ExitCause, FaultCause, LimitHit, ModeExit, SequenceMode, StopCause,
};
use featherlift_cell::drivers::netft::StatusWord;
use featherlift_protocol::Params;
use featherlift_protocol::telemetry::Cause;

/// The sensor's axes, as ATI names them.
pub const SENSOR_AXES: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];

fn status_params(status: u32) -> Params {
    Params {
        status: Some(status),
        bits: StatusWord(status).set_bits().map(str::to_owned).collect(),
        ..Params::default()
    }
}

/// The English list of a status word's set bits.
fn bits_text(p: &Params) -> String {
    p.bits.join(", ")
}

/// A sensor overload: the axis nearest its full scale, its reading and its range.
fn overload(status: u32, axis: u8, value: f64, range: f64) -> Cause {
    let axis = SENSOR_AXES.get(axis as usize).copied().unwrap_or("?");
    let unit = if axis.starts_with('F') { "N" } else { "N·m" };
    let params = Params {
        axis: Some(axis.to_owned()),
        value: Some(value),
        min: Some(-range),
        max: Some(range),
        unit: Some(unit.to_owned()),
        ..status_params(status)
    };
    let message = format!(
        "sensor overload: {axis} {value:.1} {unit}, range ±{range} {unit} (status 0x{status:08x}: {})",
        bits_text(&params)
    );
    Cause::new("sensor_overload", message, params)
}

/// A stop cause: stable code, values and the English sentence.
pub fn stop_cause(c: &StopCause) -> Cause {
    use StopCause as S;
    let (code, message, params) = match *c {
        S::Requested => (
            "requested",
            "a protective stop was requested".to_owned(),
            Params::default(),
        ),
        S::ForceLimit { force_n, limit_n } => (
            "force_limit",
            format!("external force {force_n:.1} N above Fmax {limit_n} N"),
            Params::over(force_n, limit_n, "N"),
        ),
        S::TorqueLimit {
            torque_nm,
            limit_nm,
        } => (
            "torque_limit",
            format!("external torque {torque_nm:.2} N·m above Mmax {limit_nm} N·m"),
            Params::over(torque_nm, limit_nm, "N·m"),
        ),
        S::ContactLimit { force_n, limit_n } => (
            "contact_limit",
            format!("contact force {force_n:.1} N during unload above {limit_n} N"),
            Params::over(force_n, limit_n, "N"),
        ),
        S::CalibrationCollision {
            deviation_n,
            limit_n,
        } => (
            "calibration_collision",
            format!(
                "while calibrating, the force left the declared loads' gravity by {deviation_n:.1} N (limit {limit_n:.1} N): the load touched something"
            ),
            Params::over(deviation_n, limit_n, "N"),
        ),
        S::KinematicMismatch {
            position_mm,
            rotation_deg,
        } => (
            "kinematic_mismatch",
            format!(
                "the robot reports its flange {position_mm:.2} mm / {rotation_deg:.2} deg from the model's forward kinematics: {}",
                featherlift_cell::control::likely_pose_mismatch_cause(position_mm, rotation_deg)
            ),
            pose_mismatch(position_mm, rotation_deg),
        ),
        S::SensorStale { age_ms: Some(a) } => (
            "sensor_stale",
            format!("newest force/torque sample is {a:.1} ms old"),
            Params {
                value: Some(a),
                unit: Some("ms".into()),
                ..Params::default()
            },
        ),
        S::SensorStale { age_ms: None } => (
            "sensor_stale",
            "no force/torque sample ever arrived".to_owned(),
            Params::default(),
        ),
        S::SensorStatus { status } => {
            let params = status_params(status);
            let message = format!(
                "the sensor reported status 0x{status:08x}: {}",
                bits_text(&params)
            );
            ("sensor_status", message, params)
        }
        S::SensorOverload {
            status,
            axis,
            value,
            range,
        } => return overload(status, axis, value, range),
        S::SensorNonFinite => (
            "sensor_non_finite",
            "the sensor delivered a non-finite value".to_owned(),
            Params::default(),
        ),
        S::RobotGap { gap_ms } => (
            "robot_gap",
            format!("no robot state for {gap_ms:.1} ms"),
            Params {
                value: Some(gap_ms),
                unit: Some("ms".into()),
                ..Params::default()
            },
        ),
        S::UnloadDeviation {
            measured_n,
            target_n,
        } => (
            "unload_deviation",
            format!("measured support {measured_n:.1} N left the ramp target {target_n:.1} N"),
            Params {
                value: Some(measured_n),
                target: Some(target_n),
                unit: Some("N".into()),
                ..Params::default()
            },
        ),
        S::Kinematics => (
            "kinematics",
            "the commanded pose could not be reached".to_owned(),
            Params::default(),
        ),
        S::Overrun {
            consecutive,
            budget_us,
            last_us,
        } => (
            "overrun",
            format!(
                "{consecutive} cycles in a row over the compute budget {budget_us:.0} µs (last {last_us:.0} µs)"
            ),
            Params {
                count: Some(u64::from(consecutive)),
                ..Params::over(last_us, budget_us, "µs")
            },
        ),
        S::SensorRestart {
            from_sequence,
            to_sequence,
        } => (
            "sensor_restart",
            format!(
                "the force/torque sensor restarted (sequence {from_sequence} -> {to_sequence}): verify the tare at rest"
            ),
            Params {
                from: Some(from_sequence.into()),
                to: Some(to_sequence.into()),
                ..Params::default()
            },
        ),
        S::SensorLoss {
            lost_percent,
            limit_percent,
            window_ms,
        } => (
            "sensor_loss",
            format!(
                "{lost_percent:.1} % of force/torque records lost over {window_ms:.0} ms (limit {limit_percent:.1} %)"
            ),
            Params {
                window_ms: Some(window_ms),
                ..Params::over(lost_percent, limit_percent, "%")
            },
        ),
    };
    Cause::new(code, message, params)
}

/// A pose mismatch's values: distance (mm) and rotation (deg) against the tolerances, and the
/// likely cause as a key (`other`).
pub fn pose_mismatch(position_mm: f64, rotation_deg: f64) -> Params {
    Params {
        value2: Some(rotation_deg),
        limit2: Some(0.1),
        unit2: Some("deg".into()),
        other: Some(
            featherlift_cell::control::likely_pose_mismatch_key(position_mm, rotation_deg).into(),
        ),
        ..Params::over(position_mm, 1.0, "mm")
    }
}

/// A fault cause: stable code, values and the English sentence.
pub fn fault_cause(c: &FaultCause) -> Cause {
    match *c {
        FaultCause::JointOutsideLimits {
            axis,
            value_deg,
            min_deg,
            max_deg,
        } => Cause::new(
            "joint_outside_limits",
            format!(
                "the robot reports A{axis} at {value_deg:.2} deg, outside the model's range {min_deg:.1}..{max_deg:.1} deg: check the robot model and the axis mapping"
            ),
            Params {
                axis: Some(format!("A{axis}")),
                ..Params::range(value_deg, min_deg, max_deg, "deg")
            },
        ),
        FaultCause::RobotLinkLost => Cause::new(
            "robot_link_lost",
            "the robot link closed or failed",
            Params::default(),
        ),
        FaultCause::SensorLinkLost => Cause::new(
            "sensor_link_lost",
            "the sensor link closed",
            Params::default(),
        ),
        FaultCause::InvalidRobotState => Cause::new(
            "invalid_robot_state",
            "the robot reported a non-finite joint position",
            Params::default(),
        ),
    }
}

/// How a guided sequence ended: `name` is the sequence, `count` the cycle, `under` the stop,
/// fault or limit behind it.
pub fn exit_cause(e: &ModeExit) -> Cause {
    let (from, from_key) = match e.from {
        SequenceMode::Calibrating => ("calibration", "calibrating"),
        SequenceMode::Verifying => ("verification", "verifying"),
        SequenceMode::HandGuiding => ("hand guiding", "hand_guiding"),
        SequenceMode::Unloading => ("unload", "unloading"),
    };
    let mut params = Params {
        count: Some(e.at_cycle),
        mode: Some(from_key.into()),
        ..Params::default()
    };
    let mut under = None;
    let (code, why) = match &e.cause {
        ExitCause::Commanded { command } => {
            params.name = Some((*command).into());
            ("commanded", format!("by the command {command}"))
        }
        ExitCause::Completed => ("completed", "completed".to_owned()),
        ExitCause::ProtectiveStop { cause } => {
            let c = stop_cause(cause);
            let why = format!("by a protective stop: {}", c.message);
            under = Some(c);
            ("protective_stop", why)
        }
        ExitCause::Fault { cause } => {
            let c = fault_cause(cause);
            let why = format!("by a fault: {}", c.message);
            under = Some(c);
            ("fault", why)
        }
        ExitCause::FitFailed => ("fit_failed", "the calibration fit failed".to_owned()),
        ExitCause::PoseTimeout {
            pose_index,
            limit_s,
            distance_m,
            angle_rad,
            held_by,
        } => {
            params.index = Some(*pose_index as u64);
            params.limit = Some(*limit_s);
            params.unit = Some("s".into());
            params.value = Some(distance_m * 1000.0);
            params.value2 = Some(angle_rad.to_degrees());
            params.unit2 = Some("deg".into());
            under = held_by.as_ref().map(limit_cause);
            let held = under
                .as_ref()
                .map_or_else(String::new, |h| format!(", held by {}", h.message));
            let why = format!(
                "calibration pose {} not reached in {limit_s} s ({:.1} mm, {:.2} deg to go){held}",
                pose_index + 1,
                distance_m * 1000.0,
                angle_rad.to_degrees(),
            );
            ("pose_timeout", why)
        }
    };
    let mut cause = Cause::new(
        code,
        format!("{from} ended at cycle {} {why}", e.at_cycle),
        params,
    );
    cause.under = under.map(Box::new);
    cause
}

/// A space limit braking or blocking motion.
pub fn limit_cause(l: &LimitHit) -> Cause {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let side = |upper: bool| if upper { "upper" } else { "lower" };
    match *l {
        LimitHit::Workspace { axis, upper } => {
            let a = AXES.get(axis).copied().unwrap_or("?");
            let params = Params {
                axis: Some(a.into()),
                side: Some(side(upper).into()),
                ..Params::default()
            };
            Cause::new(
                "workspace",
                format!("the {} {a} face of the workspace box", side(upper)),
                params,
            )
        }
        LimitHit::KeepOut { index } => Cause::new(
            "keep_out",
            format!("keep-out volume {index}"),
            Params {
                index: Some(index as u64),
                ..Params::default()
            },
        ),
        LimitHit::JointLimit {
            joint,
            upper,
            position_rad,
            limit_rad,
        } => {
            let (value, limit) = (position_rad.to_degrees(), limit_rad.to_degrees());
            let params = Params {
                axis: Some(format!("A{}", joint + 1)),
                side: Some(side(upper).into()),
                ..Params::over(value, limit, "deg")
            };
            let message = format!(
                "A{} at {value:.2} deg, {} limit {limit:.2} deg (margin applied)",
                joint + 1,
                side(upper),
            );
            Cause::new("joint_limit", message, params)
        }
        LimitHit::JointSpeed { joint } => Cause::new(
            "joint_speed",
            format!(
                "A{} would exceed its speed limit (IK branch flip)",
                joint + 1
            ),
            Params {
                axis: Some(format!("A{}", joint + 1)),
                ..Params::default()
            },
        ),
        LimitHit::Singularity {
            condition,
            hold_condition,
        } => Cause::new(
            "singularity",
            format!("near a singularity: condition {condition:.1}, hold at {hold_condition:.1}"),
            Params {
                value: Some(condition),
                limit: Some(hold_condition),
                ..Params::default()
            },
        ),
        LimitHit::Unreachable => Cause::new(
            "unreachable",
            "no inverse-kinematics solution near the last command",
            Params::default(),
        ),
        LimitHit::Collision {
            shape,
            obstacle,
            distance_m,
            margin_m,
        } => {
            let (d, m) = (distance_m * 1000.0, margin_m * 1000.0);
            let params = Params {
                name: Some(shape.to_string()),
                other: Some(obstacle.to_string()),
                ..Params::over(d, m, "mm")
            };
            let message =
                format!("{shape} would be {d:.1} mm from {obstacle} (clearance margin {m:.1} mm)");
            Cause::new("collision", message, params)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saturated_sensor_reads_as_an_overload_with_axis_value_and_range() {
        let c = stop_cause(&StopCause::SensorOverload {
            status: 0x8002_0000,
            axis: 2,
            value: -18_000.0,
            range: 18_000.0,
        });
        assert_eq!(c.code, "sensor_overload");
        assert_eq!(c.params.axis.as_deref(), Some("Fz"));
        assert_eq!(c.params.value, Some(-18_000.0));
        assert_eq!(
            (c.params.min, c.params.max),
            (Some(-18_000.0), Some(18_000.0))
        );
        assert_eq!(c.params.unit.as_deref(), Some("N"));
        assert_eq!(c.params.status, Some(0x8002_0000));
        assert_eq!(
            c.params.bits,
            ["error summary", "transducer saturation or A/D error"]
        );
        assert!(
            c.message
                .starts_with("sensor overload: Fz -18000.0 N, range ±18000 N"),
            "{}",
            c.message
        );
    }

    #[test]
    fn a_stop_ending_a_sequence_is_carried_whole() {
        let e = ModeExit {
            from: SequenceMode::HandGuiding,
            at_cycle: 42,
            cause: ExitCause::ProtectiveStop {
                cause: StopCause::ForceLimit {
                    force_n: 130.0,
                    limit_n: 120.0,
                },
            },
        };
        let c = exit_cause(&e);
        assert_eq!(c.code, "protective_stop");
        assert_eq!(c.params.mode.as_deref(), Some("hand_guiding"));
        let under = c.under.expect("the stop");
        assert_eq!(under.code, "force_limit");
        assert_eq!(under.params.value, Some(130.0));
    }
}
