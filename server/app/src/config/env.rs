//! Environment overrides: `FEATHERLIFT_<SECTION>_<KEY>=value` replaces `key` in `[section]`.
//!
//! The section is the text up to the first `_` after the prefix, the key is the rest, both
//! lower-cased (`FEATHERLIFT_HTTP_STATIC_DIR` → `[http] static_dir`). The value keeps the type
//! of the value it replaces (a string stays a string even if it looks like a number); for a key
//! the file does not set, a TOML literal (`4`, `true`, `[1, 2]`) is taken as such, anything else
//! as a string. Variables that name no configuration section (such as
//! `FEATHERLIFT_ADMIN_PASSWORD`) are not configuration and are left alone.

use super::{ConfigError, SECTIONS};
use toml::{Table, Value};

/// The prefix of every override.
pub const PREFIX: &str = "FEATHERLIFT_";

/// Applies every override in `vars` to `doc`; returns the keys overridden (for the log).
pub fn apply(
    doc: &mut Table,
    vars: impl IntoIterator<Item = (String, String)>,
) -> Result<Vec<String>, ConfigError> {
    let mut applied = Vec::new();
    for (name, text) in vars {
        let Some(rest) = name.strip_prefix(PREFIX) else {
            continue;
        };
        let Some((section, key)) = rest.split_once('_') else {
            continue;
        };
        let section = section.to_ascii_lowercase();
        let key = key.to_ascii_lowercase();
        if !SECTIONS.contains(&section.as_str()) || key.is_empty() {
            continue;
        }
        let table = doc
            .entry(section.clone())
            .or_insert_with(|| Value::Table(Table::new()));
        let Value::Table(table) = table else {
            return Err(ConfigError::invalid(&section, table, "a table ([section])"));
        };
        let value = typed(table.get(&key), &text).map_err(|allowed| {
            ConfigError::invalid(
                &format!("{section}.{key} (from {name})"),
                &Value::String(text.clone()),
                &allowed,
            )
        })?;
        table.insert(key.clone(), value);
        applied.push(format!("{section}.{key}"));
    }
    Ok(applied)
}

fn typed(existing: Option<&Value>, text: &str) -> Result<Value, String> {
    match existing {
        Some(Value::String(_)) => Ok(Value::String(text.to_owned())),
        Some(Value::Integer(_)) => text
            .trim()
            .parse()
            .map(Value::Integer)
            .map_err(|_| "an integer".to_owned()),
        Some(Value::Float(_)) => text
            .trim()
            .parse()
            .map(Value::Float)
            .map_err(|_| "a number".to_owned()),
        Some(Value::Boolean(_)) => match text.trim() {
            "true" | "1" => Ok(Value::Boolean(true)),
            "false" | "0" => Ok(Value::Boolean(false)),
            _ => Err("true or false".to_owned()),
        },
        Some(_) | None => Ok(literal(text).unwrap_or_else(|| Value::String(text.to_owned()))),
    }
}

fn literal(text: &str) -> Option<Value> {
    let doc: Table = toml::from_str(&format!("v = {text}")).ok()?;
    doc.get("v").cloned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    }

    #[test]
    fn overrides_keep_the_type_of_the_file() {
        let mut doc: Table = toml::from_str(
            "[http]\nlisten = \"127.0.0.1:8080\"\n[lease]\ntimeout_ms = 2000\n[auth]\nx = \"a\"",
        )
        .unwrap();
        let applied = apply(
            &mut doc,
            vars(&[
                ("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0"),
                ("FEATHERLIFT_LEASE_TIMEOUT_MS", "1500"),
                ("FEATHERLIFT_AUTH_X", "1234"),
                ("FEATHERLIFT_ADMIN_PASSWORD", "secret"),
                ("FEATHERLIFT_STORE_PATH", "/tmp/x.db"),
                ("OTHER", "1"),
            ]),
        )
        .unwrap();
        assert_eq!(applied.len(), 4);
        assert_eq!(doc["http"]["listen"].as_str(), Some("127.0.0.1:0"));
        assert_eq!(doc["lease"]["timeout_ms"].as_integer(), Some(1500));
        assert_eq!(doc["auth"]["x"].as_str(), Some("1234"));
        assert_eq!(doc["store"]["path"].as_str(), Some("/tmp/x.db"));
        assert!(doc.get("admin").is_none());
    }

    #[test]
    fn a_bad_override_names_the_variable_and_what_is_allowed() {
        let mut doc: Table = toml::from_str("[lease]\ntimeout_ms = 2000").unwrap();
        let err = apply(&mut doc, vars(&[("FEATHERLIFT_LEASE_TIMEOUT_MS", "soon")]))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("lease.timeout_ms") && err.contains("soon") && err.contains("integer"),
            "{err}"
        );
    }
}
