//! Why the cell stopped: the cause of a latched protective stop ([`StopCause`]) or fault
//! ([`FaultCause`]), with the measured value and the limit it broke.
//!
//! The controller latches one (the first cause is kept); the snapshot shows it in
//! [`super::snapshot::CellMode`] and keeps the last one after a re-arm (`last_stop`); the server
//! maps it to its stop-cause codes. Re-exported from [`super::snapshot`].

/// Why a protective stop was latched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopCause {
    /// Someone asked for it.
    Requested,
    /// External force above Fmax.
    ForceLimit {
        /// The force magnitude, N.
        force_n: f64,
        /// The limit, N.
        limit_n: f64,
    },
    /// External torque above Mmax.
    TorqueLimit {
        /// The torque magnitude, N·m.
        torque_nm: f64,
        /// The limit, N·m.
        limit_nm: f64,
    },
    /// During unload, a contact force above the unload contact limit.
    ContactLimit {
        /// The force beyond the planned support, N.
        force_n: f64,
        /// The limit, N.
        limit_n: f64,
    },
    /// While calibrating, the reading left the declared loads' gravity at this pose by more
    /// than the load tolerance plus Fmax: the load touched something.
    CalibrationCollision {
        /// The force beyond the declared loads' gravity, N.
        deviation_n: f64,
        /// The limit (load tolerance + Fmax), N.
        limit_n: f64,
    },
    /// The controller's reported flange pose left the model's forward kinematics of its joints.
    KinematicMismatch {
        /// Distance of the origins, mm.
        position_mm: f64,
        /// Angle between the orientations, degrees.
        rotation_deg: f64,
    },
    /// No fresh force/torque sample for too long.
    SensorStale {
        /// Age of the newest sample, ms (None: no sample ever).
        age_ms: Option<f64>,
    },
    /// The sensor reported a non-zero status word without its saturation bit.
    SensorStatus {
        /// The status word.
        status: u32,
    },
    /// The sensor reported saturation (ATI Net F/T status bit 17, "transducer saturation or A/D
    /// error"): the reading is not the load. Names the axis nearest its full scale.
    SensorOverload {
        /// The status word.
        status: u32,
        /// The axis, 0..6: Fx, Fy, Fz, Tx, Ty, Tz.
        axis: u8,
        /// Its reading, N or N·m.
        value: f64,
        /// Its full scale (the range is ±this), N or N·m.
        range: f64,
    },
    /// The sensor delivered a NaN or infinite value.
    SensorNonFinite,
    /// The robot's states stopped arriving for too long.
    RobotGap {
        /// The gap, ms.
        gap_ms: f64,
    },
    /// The measured support left the unload ramp's tolerance.
    UnloadDeviation {
        /// Measured support, N.
        measured_n: f64,
        /// Target support, N.
        target_n: f64,
    },
    /// The commanded pose could not be reached (IK failed while moving).
    Kinematics,
    /// Too many consecutive cycles took longer than the compute budget.
    Overrun {
        /// Late cycles in a row.
        consecutive: u32,
        /// The budget, µs.
        budget_us: f64,
        /// The compute time of the last of them, µs.
        last_us: f64,
    },
    /// The force/torque sequence jumped far back: the sensor restarted. The tare (verified
    /// residual) is invalid: verify or re-calibrate at rest, then re-arm.
    SensorRestart {
        /// The last sequence number before the restart.
        from_sequence: u32,
        /// The first one after it.
        to_sequence: u32,
    },
    /// Too many force/torque records lost over the loss window (rule FT-2).
    SensorLoss {
        /// Records lost over the window, percent.
        lost_percent: f64,
        /// The limit, percent.
        limit_percent: f64,
        /// The window, ms.
        window_ms: f64,
    },
}

/// Why the cell is in Fault (latched; needs the link back and a re-arm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultCause {
    /// The robot link closed or failed to take a command.
    RobotLinkLost,
    /// The sensor link closed.
    SensorLinkLost,
    /// The robot reported a non-finite joint position.
    InvalidRobotState,
    /// The robot reported a joint outside the model's limits: a state the model calls
    /// impossible (wrong model, axis mapping or zero offsets).
    JointOutsideLimits {
        /// 1-based axis.
        axis: usize,
        /// The reported value, degrees (model convention).
        value_deg: f64,
        /// The model's range, degrees.
        min_deg: f64,
        /// The model's range, degrees.
        max_deg: f64,
    },
}
