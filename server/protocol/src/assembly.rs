//! Assembly sessions and their traceability records (`/api/assembly/…`).
//!
//! An operator starts a session with the structure and part numbers, records steps while
//! working, and finishes it with a result. The server keeps the record: operator, numbers,
//! calibration used, thresholds, peak forces, the unload curve and every event. Records are
//! append-only; each step is acknowledged only once it is durable.

use serde::{Deserialize, Serialize};

/// `POST /api/assembly/start` (operator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct AssemblyStart {
    /// Serial number of the structure (satellite) the part goes into, 1..=80 characters.
    pub structure_serial: String,
    /// Part number of the component, 1..=80 characters.
    pub part_number: String,
    /// Serial number of the component, 1..=80 characters.
    pub part_serial: String,
}

/// `POST /api/assembly/{id}/steps`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct AssemblyStep {
    /// What was done, 1..=500 characters.
    pub text: String,
}

/// The outcome of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum AssemblyResult {
    /// Installed as planned.
    Completed,
    /// Stopped before completion.
    Aborted,
}

/// `POST /api/assembly/{id}/finish`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct AssemblyFinish {
    /// The outcome.
    pub result: AssemblyResult,
    /// Remarks, ≤ 500 characters.
    #[serde(default)]
    pub remarks: String,
}

/// One event of a record (a step, a stop, a mode change).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AssemblyEvent {
    /// When, Unix ms.
    pub at_unix_ms: u64,
    /// `step`, `stop`, `stop_cycles` (the text is a [`StopCycles`] in JSON), `mode`, `start`,
    /// `calibration` (one accepted during the session), `finish`.
    pub kind: String,
    /// What.
    pub text: String,
}

/// The cycles before a protective stop, one column per quantity, oldest first (the text of a
/// `stop_cycles` event): what an engineer reads to see why the cell stopped.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StopCycles {
    /// Robot sequence (IPOC) of each cycle.
    pub ipoc: Vec<u64>,
    /// Cell time of each cycle relative to the last one, ms (≤ 0).
    pub t_ms: Vec<f64>,
    /// External force on the tool (unfiltered: what Fmax is checked on), N.
    pub external_force_n: Vec<Option<f64>>,
    /// External torque on the tool (unfiltered: what Mmax is checked on), N·m.
    pub external_torque_nm: Vec<Option<f64>>,
    /// Commanded TCP speed, mm/s.
    pub commanded_speed_mm_per_s: Vec<f64>,
    /// Age of the newest sensor sample, ms.
    pub sample_age_ms: Vec<Option<f64>>,
    /// Sensor samples taken in the cycle.
    pub samples: Vec<u64>,
    /// Holds for a late robot state in the cycle (0 or 1).
    pub late_holds: Vec<u64>,
    /// Our replies the robot missed (it held the target) before the cycle's state.
    pub late_replies: Vec<u64>,
    /// 1 when the cycle's inertial feed-forward included the robot's held cycles
    /// (`control::holdon`: from the executed reference and the servo model).
    pub jolt: Vec<u64>,
}

/// One point of the unload curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct UnloadPoint {
    /// Seconds since the unload started.
    pub t_s: f64,
    /// Target support, N.
    pub target_n: f64,
    /// Measured support, N (None: no fresh sample).
    pub measured_n: Option<f64>,
}

/// A traceability record (`GET /api/assembly/{id}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AssemblyRecord {
    /// Record id.
    pub id: i64,
    /// The operator, the acceptance authority.
    pub operator: String,
    /// Structure serial number.
    pub structure_serial: String,
    /// Part number.
    pub part_number: String,
    /// Part serial number.
    pub part_serial: String,
    /// Started, Unix ms.
    pub started_at_unix_ms: u64,
    /// Finished, Unix ms (None while open).
    pub finished_at_unix_ms: Option<u64>,
    /// The outcome (None while open).
    pub result: Option<AssemblyResult>,
    /// Remarks at finish.
    pub remarks: String,
    /// The calibration active at start (stored id), if any.
    pub calibration_id: Option<i64>,
    /// The thresholds at start.
    pub settings: crate::settings::Settings,
    /// Their checksum ([`crate::settings::Settings::checksum`]), as the HMI's status bar showed
    /// it.
    pub settings_checksum: String,
    /// Peak external force seen during the session, N.
    pub peak_force_n: f64,
    /// Peak external torque seen during the session, N·m.
    pub peak_torque_nm: f64,
    /// The unload curve (decimated to ≤ 2 points per second).
    pub unload_curve: Vec<UnloadPoint>,
    /// Steps and events, oldest first.
    pub events: Vec<AssemblyEvent>,
    /// Software version at start.
    pub software_version: String,
    /// The audit trail's newest row when the record was finished (its own finish event);
    /// `null` while open, and for records finished before the trail was keyed.
    #[serde(default)]
    pub audit_head: Option<crate::AuditHead>,
}

/// A short entry of `GET /api/assembly`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AssemblySummary {
    /// Record id.
    pub id: i64,
    /// The operator.
    pub operator: String,
    /// Structure serial.
    pub structure_serial: String,
    /// Part number.
    pub part_number: String,
    /// Part serial.
    pub part_serial: String,
    /// Started, Unix ms.
    pub started_at_unix_ms: u64,
    /// The outcome (None while open).
    pub result: Option<AssemblyResult>,
}

/// `GET /api/assembly`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AssemblyList {
    /// Newest first.
    pub records: Vec<AssemblySummary>,
}

/// Answer to start/step/finish: the record id and the audit sequence of its durable write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct AssemblyAck {
    /// Record id.
    pub id: i64,
    /// Audit sequence number.
    pub audit_seq: i64,
}
