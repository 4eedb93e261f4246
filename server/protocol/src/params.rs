//! The typed values of a refusal or a cause ([`Params`]): what was measured, the limit or range
//! it broke, the axis, the unit. A program (the HMI) writes its own sentence from the code and
//! these, never from the English message.
//!
//! Every field is optional and left out of the JSON when absent; which ones a code fills is
//! listed with the code (docs/api.md). Numbers are in the unit named by `unit` (or `unit2` for
//! the second quantity).

use serde::{Deserialize, Serialize};

/// The values of a refusal or a cause.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(default)]
pub struct Params {
    /// The axis: a sensor axis (`Fx`, `Fy`, `Fz`, `Tx`, `Ty`, `Tz`), a robot joint (`A1`..`A6`)
    /// or a workspace axis (`x`, `y`, `z`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axis: Option<String>,
    /// The measured or given value.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// The limit the value broke (or must stay below).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit: Option<f64>,
    /// The lower bound of the allowed range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The upper bound of the allowed range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The unit of `value`, `limit`, `min`, `max` and `target` (`N`, `N·m`, `ms`, `kg`, `mm`,
    /// `deg`, `%`, `µs`, `s`, `mm/s`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// A second measured quantity (the torque next to a force, the rotation next to a distance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value2: Option<f64>,
    /// The limit of the second quantity.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit2: Option<f64>,
    /// The unit of `value2` and `limit2`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit2: Option<String>,
    /// The target the value should have followed (the unload ramp's support).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<f64>,
    /// A count: cycles in a row, poses given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<u64>,
    /// An index, 0-based: a calibration pose, a keep-out volume.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub index: Option<u64>,
    /// The first sequence number (a sensor restart: the last before it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from: Option<u64>,
    /// The second sequence number (a sensor restart: the first after it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub to: Option<u64>,
    /// A time window, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window_ms: Option<f64>,
    /// The ATI Net F/T status word.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status: Option<u32>,
    /// The names of the status word's set bits, high bit first, as ATI names them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub bits: Vec<String>,
    /// The one thing named: a user, a role, a shape, a command, a stage, a load slot, a link
    /// (`robot`, `sensor`), a guided sequence; a stable word where the HMI translates it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The second thing named: the obstacle next to a shape, the modes or roles allowed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other: Option<String>,
    /// The cell's mode (snake_case, as telemetry's `mode.kind`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    /// Which side of a range: `lower` or `upper`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<String>,
}

impl Params {
    /// True when no value is set.
    pub fn is_empty(&self) -> bool {
        self == &Params::default()
    }

    /// A value against a limit, in `unit`.
    pub fn over(value: f64, limit: f64, unit: &str) -> Self {
        Params {
            value: Some(value),
            limit: Some(limit),
            unit: Some(unit.to_owned()),
            ..Params::default()
        }
    }

    /// A value against its allowed range, in `unit`.
    pub fn range(value: f64, min: f64, max: f64, unit: &str) -> Self {
        Params {
            value: Some(value),
            min: Some(min),
            max: Some(max),
            unit: Some(unit.to_owned()),
            ..Params::default()
        }
    }

    /// Only a name.
    pub fn named(name: impl Into<String>) -> Self {
        Params {
            name: Some(name.into()),
            ..Params::default()
        }
    }
}
