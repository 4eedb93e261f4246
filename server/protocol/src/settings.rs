//! Force-following settings on the wire (`GET`/`PUT /api/settings`), in the technician's units.
//!
//! The server converts to SI and validates with the core's rules (finite, in range,
//! Fmin < Fmax, Mmin < Mmax). A change is refused while the arm is guided or moving.

use serde::{Deserialize, Serialize};

/// Which axes may not move (`true` = locked), in the tool or base frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct WireAxisLocks {
    /// `"tool"` or `"base"`.
    pub frame: LockFrameWire,
    /// Translation along X, Y, Z locked.
    pub linear: [bool; 3],
    /// Rotation about X, Y, Z locked.
    pub angular: [bool; 3],
}

/// The frame of [`WireAxisLocks`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LockFrameWire {
    /// The tool's axes.
    #[default]
    Tool,
    /// The robot base's axes.
    Base,
}

/// The force-following thresholds and limits. Every field is required on `PUT`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Fmin: below this external force the arm does not translate, N.
    pub force_min_n: f64,
    /// Fmax: translation speed limit reached here; above it, protective stop, N.
    pub force_max_n: f64,
    /// Mmin, N·m.
    pub torque_min_nm: f64,
    /// Mmax, N·m.
    pub torque_max_nm: f64,
    /// Calibration validity: sigma ≤ k · Fmin, 0 < k < 1.
    pub fit_sigma_factor_k: f64,
    /// Calibration validity: R ≥ this.
    pub fit_min_correlation: f64,
    /// Translation speed at Fmax, mm/s (≤ 250).
    pub linear_speed_max_mm_per_s: f64,
    /// Rotation speed at Mmax, deg/s.
    pub angular_speed_max_deg_per_s: f64,
    /// Hand-wrench low-pass cutoff, Hz.
    pub filter_cutoff_hz: f64,
    /// Dead-band hysteresis on force, N.
    pub deadband_hysteresis_n: f64,
    /// Dead-band hysteresis on torque, N·m.
    pub deadband_hysteresis_nm: f64,
    /// Dead-band fade time, s.
    pub deadband_fade_s: f64,
    /// Linear acceleration limit, mm/s².
    pub linear_accel_max_mm_per_s2: f64,
    /// Linear jerk limit, mm/s³.
    pub linear_jerk_max_mm_per_s3: f64,
    /// Angular acceleration limit, deg/s².
    pub angular_accel_max_deg_per_s2: f64,
    /// Angular jerk limit, deg/s³.
    pub angular_jerk_max_deg_per_s3: f64,
    /// Standing axis locks.
    pub locks: WireAxisLocks,
}

impl Settings {
    /// The names of [`Settings::numbers`], in the same order.
    pub const NUMBER_NAMES: [&'static str; 16] = [
        "force_min_n",
        "force_max_n",
        "torque_min_nm",
        "torque_max_nm",
        "fit_sigma_factor_k",
        "fit_min_correlation",
        "linear_speed_max_mm_per_s",
        "angular_speed_max_deg_per_s",
        "filter_cutoff_hz",
        "deadband_hysteresis_n",
        "deadband_hysteresis_nm",
        "deadband_fade_s",
        "linear_accel_max_mm_per_s2",
        "linear_jerk_max_mm_per_s3",
        "angular_accel_max_deg_per_s2",
        "angular_jerk_max_deg_per_s3",
    ];

    /// SHA-256 of the settings' JSON with every number rounded to 6 decimals, hex. The rounding
    /// makes the checksum survive the server's unit conversions (a 30 °/s turn rate comes back
    /// as 29.999999999999996 from radians), so the settings in force after a confirmation carry
    /// the proposal's checksum.
    pub fn checksum(&self) -> String {
        use sha2::{Digest, Sha256};
        fn rounded(v: serde_json::Value) -> serde_json::Value {
            match v {
                serde_json::Value::Object(map) => serde_json::Value::Object(
                    map.into_iter().map(|(k, v)| (k, rounded(v))).collect(),
                ),
                serde_json::Value::Number(n) => n
                    .as_f64()
                    .map(|f| serde_json::json!((f * 1e6).round() / 1e6))
                    .unwrap_or(serde_json::Value::Number(n)),
                other => other,
            }
        }
        let value = serde_json::to_value(self).map(rounded).unwrap_or_default();
        Sha256::digest(value.to_string().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Every number, for a finiteness check.
    pub fn numbers(&self) -> [f64; 16] {
        [
            self.force_min_n,
            self.force_max_n,
            self.torque_min_nm,
            self.torque_max_nm,
            self.fit_sigma_factor_k,
            self.fit_min_correlation,
            self.linear_speed_max_mm_per_s,
            self.angular_speed_max_deg_per_s,
            self.filter_cutoff_hz,
            self.deadband_hysteresis_n,
            self.deadband_hysteresis_nm,
            self.deadband_fade_s,
            self.linear_accel_max_mm_per_s2,
            self.linear_jerk_max_mm_per_s3,
            self.angular_accel_max_deg_per_s2,
            self.angular_jerk_max_deg_per_s3,
        ]
    }
}

/// One entry of `GET /api/settings/history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SettingsChange {
    /// Sequence number of the change.
    pub id: i64,
    /// When, Unix ms.
    pub at_unix_ms: u64,
    /// Who.
    pub username: String,
    /// Before.
    pub old: Settings,
    /// After.
    pub new: Settings,
}

/// A settings change waiting for its confirmation: `PUT /api/settings` answers it (202), and it
/// takes effect only when `POST /api/settings/confirm` names its id and checksum, sent by a
/// second engineer, or by any engineer at a cell-side station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SettingsProposal {
    /// The proposal's id (a newer proposal replaces an older one).
    pub id: u64,
    /// The settings proposed, in full.
    pub settings: Settings,
    /// SHA-256 of the proposed settings (their JSON), hex: what the confirmer confirms.
    pub checksum: String,
    /// The engineer who proposed it.
    pub proposed_by: String,
    /// When, Unix ms.
    pub proposed_at_unix_ms: u64,
}

/// `POST /api/settings/confirm`: the proposal confirmed, named by its id and checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ConfirmSettings {
    /// [`SettingsProposal::id`].
    pub proposal_id: u64,
    /// [`SettingsProposal::checksum`].
    pub checksum: String,
}

/// `GET /api/settings/history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SettingsHistory {
    /// Newest first.
    pub changes: Vec<SettingsChange>,
}
