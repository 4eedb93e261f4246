//! The cell's obstacle file (`[cell] obstacles`): boxes in the robot base frame that every
//! carried box and arm link keeps the clearance margin from.
//!
//! ```toml
//! [[obstacle]]
//! name = "floor"                    # 1..=32 characters, unique
//! centre_mm = [0.0, 0.0, -250.0]    # box centre, base frame, each within +-20000
//! size_mm = [10000.0, 10000.0, 500.0]   # full extent along the box's axes, each 1..=40000
//! abc_deg = [0.0, 0.0, 0.0]         # optional, KUKA A/B/C, each within +-360
//! mounting_face = false             # optional: the box's +z face is where the part seats
//! ```
//! Unknown keys, missing keys and values out of range stop start-up naming the file, the key,
//! the value and what is allowed.

use super::ConfigError;
use featherlift_core::geometry::ObstacleBox;
use nalgebra::{Isometry3, Translation3, Vector3};
use std::path::Path;
use toml::{Table, Value};

const KEYS: &[&str] = &["name", "centre_mm", "size_mm", "abc_deg", "mounting_face"];

/// Reads and checks the obstacle file at `path`.
pub fn load(path: &Path) -> Result<Vec<ObstacleBox>, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_owned(),
        source,
    })?;
    parse(&text, &path.display().to_string())
}

/// Parses an obstacle file's text (`file` names it in errors).
pub fn parse(text: &str, file: &str) -> Result<Vec<ObstacleBox>, ConfigError> {
    let mut doc: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Syntax {
            path: file.into(),
            message: e.to_string(),
        })?;
    let list = doc.remove("obstacle");
    if let Some(key) = doc.keys().next() {
        return Err(ConfigError::UnknownKey {
            key: format!("{file}: {key} (allowed: [[obstacle]] tables)"),
        });
    }
    let Some(list) = list else {
        return Ok(Vec::new());
    };
    let Value::Array(items) = list else {
        return Err(invalid(
            file,
            "obstacle",
            &list,
            "an array of tables [[obstacle]]",
        ));
    };
    let mut out: Vec<ObstacleBox> = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let at = format!("obstacle[{i}]");
        let Value::Table(t) = item else {
            return Err(invalid(file, &at, item, "a table"));
        };
        let obstacle = one(t, file, &at)?;
        if out.iter().any(|o| o.name == obstacle.name) {
            return Err(invalid(
                file,
                &format!("{at}.name"),
                &Value::String(obstacle.name),
                "a name no other obstacle has",
            ));
        }
        out.push(obstacle);
    }
    Ok(out)
}

fn one(t: &Table, file: &str, at: &str) -> Result<ObstacleBox, ConfigError> {
    if let Some(key) = t.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(ConfigError::UnknownKey {
            key: format!("{file}: {at}.{key} (allowed: {})", KEYS.join(", ")),
        });
    }
    let key = |k: &str| format!("{at}.{k}");
    let name = match t.get("name") {
        Some(Value::String(s)) if !s.trim().is_empty() && s.len() <= 32 => s.clone(),
        Some(v) => {
            return Err(invalid(
                file,
                &key("name"),
                v,
                "a text of 1..=32 characters",
            ));
        }
        None => return Err(missing(file, &key("name"), "a text of 1..=32 characters")),
    };
    let centre = numbers(t, file, &key("centre_mm"), -20_000.0, 20_000.0)?
        .ok_or_else(|| missing(file, &key("centre_mm"), "[x, y, z], each within +-20000"))?;
    let size = numbers(t, file, &key("size_mm"), 1.0, 40_000.0)?
        .ok_or_else(|| missing(file, &key("size_mm"), "[x, y, z], each 1..=40000"))?;
    let abc = numbers(t, file, &key("abc_deg"), -360.0, 360.0)?.unwrap_or([0.0; 3]);
    let mounting_face = match t.get("mounting_face") {
        None => false,
        Some(Value::Boolean(b)) => *b,
        Some(v) => return Err(invalid(file, &key("mounting_face"), v, "true or false")),
    };
    let v = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]) / 1000.0;
    Ok(ObstacleBox {
        name,
        base_from_box: Isometry3::from_parts(
            Translation3::from(v(centre)),
            featherlift_core::rotation_from_abc_deg(abc[0], abc[1], abc[2]),
        ),
        half_extents_m: v(size) * 0.5,
        mounting_face,
    })
}

fn numbers(
    t: &Table,
    file: &str,
    key: &str,
    min: f64,
    max: f64,
) -> Result<Option<[f64; 3]>, ConfigError> {
    let Some(value) = t.get(key.rsplit('.').next().unwrap_or(key)) else {
        return Ok(None);
    };
    let allowed = format!("[x, y, z], each finite within {min}..={max}");
    let Value::Array(items) = value else {
        return Err(invalid(file, key, value, &allowed));
    };
    let parsed: Vec<f64> = items
        .iter()
        .filter_map(|v| match v {
            Value::Float(f) => Some(*f),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        })
        .collect();
    if parsed.len() != 3
        || items.len() != 3
        || !parsed
            .iter()
            .all(|x| x.is_finite() && *x >= min && *x <= max)
    {
        return Err(invalid(file, key, value, &allowed));
    }
    Ok(Some([parsed[0], parsed[1], parsed[2]]))
}

fn invalid(file: &str, key: &str, value: &Value, allowed: &str) -> ConfigError {
    ConfigError::Invalid {
        key: format!("{file}: {key}"),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

fn missing(file: &str, key: &str, allowed: &str) -> ConfigError {
    ConfigError::Invalid {
        key: format!("{file}: {key}"),
        value: "(missing)".into(),
        allowed: allowed.into(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    const FLOOR: &str = "[[obstacle]]\nname = \"floor\"\ncentre_mm = [0.0, 0.0, -250.0]\nsize_mm = [10000.0, 10000.0, 500.0]\n";

    #[test]
    fn a_box_is_read_in_metres_with_half_extents() {
        let list = parse(FLOOR, "obstacles.toml").unwrap();
        assert_eq!(list.len(), 1);
        assert_eq!(list[0].name, "floor");
        assert!((list[0].half_extents_m - Vector3::new(5.0, 5.0, 0.25)).norm() < 1e-12);
        assert!((list[0].base_from_box.translation.z + 0.25).abs() < 1e-12);
    }

    #[test]
    fn bad_input_names_file_key_value_and_what_is_allowed() {
        for (text, key, value) in [
            (
                FLOOR.replace("size_mm = [10000.0", "size_mm = [-1.0"),
                "obstacle[0].size_mm",
                "-1.0",
            ),
            (
                FLOOR.replace("centre_mm = [0.0", "centre_mm = [nan"),
                "obstacle[0].centre_mm",
                "nan",
            ),
            (
                format!("{FLOOR}colour = \"red\"\n"),
                "obstacle[0].colour",
                "",
            ),
            (format!("radius = 3\n{FLOOR}"), "radius", ""),
            (format!("{FLOOR}{FLOOR}"), "obstacle[1].name", "floor"),
        ] {
            let e = parse(&text, "config/cell/obstacles.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("config/cell/obstacles.toml"), "{e}");
            assert!(e.contains(key), "{key}: {e}");
            assert!(e.contains(value), "{value}: {e}");
        }
    }
}
