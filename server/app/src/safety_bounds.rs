//! The hard bounds of the force-following settings (`config/safety-bounds.toml`, part of the
//! risk assessment): read at start, checked on every settings change and on the settings the
//! cell starts with.
//!
//! ```text
//!  [bounds] force_max_n = { max = 60.0 } ...  ─▶ SafetyBounds (one optional min/max per setting)
//!  PUT /api/settings ─▶ physical ranges (core) ─▶ SafetyBounds::check ─▶ 400 outside_safety_bounds
//! ```

use featherlift_protocol::settings::Settings;
use std::path::{Path, PathBuf};
use toml::Value;

/// One setting's bound (inclusive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The setting's name in the API.
    pub field: &'static str,
    /// Smallest allowed value.
    pub min: Option<f64>,
    /// Largest allowed value.
    pub max: Option<f64>,
}

/// The bounds, and the file they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyBounds {
    /// The file.
    pub path: PathBuf,
    /// The listed settings' bounds.
    pub bounds: Vec<Bound>,
}

/// A setting outside its bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{field} = {value} is {side} its safety bound {bound} ({path}); nothing changed: a value \
     beyond it needs the risk assessment and a change of that file"
)]
pub struct OutsideBound {
    /// The setting.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// "below" or "above".
    pub side: &'static str,
    /// The bound it crosses.
    pub bound: f64,
    /// The bounds file.
    pub path: String,
}

/// Why the bounds file was refused.
#[derive(Debug, thiserror::Error)]
pub enum BoundsError {
    /// Unreadable, or not TOML.
    #[error("safety bounds {path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A key or value that is not a bound.
    #[error("safety bounds {path}: bounds.{key} = {value}: allowed is {allowed}")]
    Invalid {
        /// The file.
        path: String,
        /// The key under `[bounds]`.
        key: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

impl SafetyBounds {
    /// Reads `path`.
    pub fn load(path: &Path) -> Result<Self, BoundsError> {
        let file = |reason: String| BoundsError::File {
            path: path.display().to_string(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        let mut doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| file(e.to_string()))?;
        let table = match doc.remove("bounds") {
            Some(Value::Table(t)) => t,
            _ => return Err(file("no [bounds] table".into())),
        };
        if let Some(other) = doc.keys().next() {
            return Err(file(format!(
                "unknown section or key {other:?} beside [bounds]"
            )));
        }
        let bounds = table
            .iter()
            .map(|(key, value)| bound(path, key, value))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            path: path.to_owned(),
            bounds,
        })
    }

    /// The first setting of `s` outside its bound.
    pub fn check(&self, s: &Settings) -> Result<(), OutsideBound> {
        let values = s.numbers();
        for b in &self.bounds {
            let Some(i) = Settings::NUMBER_NAMES.iter().position(|n| *n == b.field) else {
                continue;
            };
            let value = values[i];
            let outside = |side, bound| OutsideBound {
                field: b.field,
                value,
                side,
                bound,
                path: self.path.display().to_string(),
            };
            if let Some(min) = b.min.filter(|min| value < *min) {
                return Err(outside("below", min));
            }
            if let Some(max) = b.max.filter(|max| value > *max) {
                return Err(outside("above", max));
            }
        }
        Ok(())
    }
}

fn bound(path: &Path, key: &str, value: &Value) -> Result<Bound, BoundsError> {
    let invalid = |allowed: &str| BoundsError::Invalid {
        path: path.display().to_string(),
        key: key.to_owned(),
        value: value.to_string(),
        allowed: allowed.to_owned(),
    };
    let field = Settings::NUMBER_NAMES
        .iter()
        .copied()
        .find(|n| *n == key)
        .ok_or_else(|| invalid(&format!("one of {}", Settings::NUMBER_NAMES.join(", "))))?;
    let Value::Table(t) = value else {
        return Err(invalid("{ min = …, max = … } (either or both)"));
    };
    let number = |name: &str| -> Result<Option<f64>, BoundsError> {
        match t.get(name) {
            None => Ok(None),
            Some(Value::Float(f)) if f.is_finite() => Ok(Some(*f)),
            Some(Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(_) => Err(invalid("finite numbers for min and max")),
        }
    };
    if t.keys().any(|k| k != "min" && k != "max") {
        return Err(invalid("{ min = …, max = … } (either or both)"));
    }
    let (min, max) = (number("min")?, number("max")?);
    if min.is_none() && max.is_none() {
        return Err(invalid("at least one of min and max"));
    }
    if let (Some(lo), Some(hi)) = (min, max)
        && lo > hi
    {
        return Err(invalid("min no larger than max"));
    }
    Ok(Bound { field, min, max })
}
