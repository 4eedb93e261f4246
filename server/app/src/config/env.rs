//! Environment overrides: `FEATHERLIFT_<SECTION>__<TABLE>__<KEY>=value` replaces `key` in
//! `[section.table]`, and `FEATHERLIFT_<SECTION>_<KEY>=value` replaces `key` in `[section]`.
//!
//! A double underscore `__` separates the levels: the section, then the nested table(s), then the
//! key (`FEATHERLIFT_ROBOT__TAGS__STOP` → `[robot.tags] stop`, `FEATHERLIFT_HTTP__STATIC_DIR` →
//! `[http] static_dir`). A name without `__` names a key of the section itself: the section is
//! the text up to the first `_` after the prefix, the key is the rest (`FEATHERLIFT_HTTP_STATIC_DIR`
//! → `[http] static_dir`). Every level is lower-cased. A nested table must be one the section has
//! ([`NESTED`]) or one the file sets; any other is refused naming the variable. The value keeps
//! the type of the value it replaces (a string stays a string even if it looks like a number);
//! for a key the file does not set, a TOML literal (`4`, `true`, `[1, 2]`) is taken as such,
//! anything else as a string. Variables that name no configuration section (such as
//! `FEATHERLIFT_ADMIN_PASSWORD`) are not configuration and are left alone.

use super::{ConfigError, SECTIONS};
use toml::{Table, Value};

/// The prefix of every override.
pub const PREFIX: &str = "FEATHERLIFT_";

/// The level separator of a nested override.
pub const SEPARATOR: &str = "__";

/// The tables nested in a section that its readers know (the drivers' `[robot.tags]`,
/// `[robot.axis_mapping]`, `[robot.kuka_tool]`, `[robot.kuka_base]` and `[sensor.counts]`).
pub const NESTED: &[(&str, &[&str])] = &[
    ("robot", &["axis_mapping", "kuka_base", "kuka_tool", "tags"]),
    ("sensor", &["counts"]),
];

/// Applies every override in `vars` to `doc`; returns the keys overridden (for the log).
pub fn apply(
    doc: &mut Table,
    vars: impl IntoIterator<Item = (String, String)>,
) -> Result<Vec<String>, ConfigError> {
    let mut applied = Vec::new();
    for (name, text) in vars {
        let Some((tables, key)) = levels(&name) else {
            continue;
        };
        let table = table_at(doc, &tables, &name)?;
        let dotted = format!("{}.{key}", tables.join("."));
        let value = typed(table.get(&key), &text).map_err(|allowed| {
            ConfigError::invalid(
                &format!("{dotted} (from {name})"),
                &Value::String(text.clone()),
                &allowed,
            )
        })?;
        table.insert(key, value);
        applied.push(dotted);
    }
    Ok(applied)
}

/// The tables (section first) and the key `name` names, lower-cased; None when `name` is not
/// configuration.
fn levels(name: &str) -> Option<(Vec<String>, String)> {
    let rest = name.strip_prefix(PREFIX)?;
    let mut levels: Vec<String> = if rest.contains(SEPARATOR) {
        rest.split(SEPARATOR).map(str::to_ascii_lowercase).collect()
    } else {
        let (section, key) = rest.split_once('_')?;
        vec![section.to_ascii_lowercase(), key.to_ascii_lowercase()]
    };
    if !SECTIONS.contains(&levels[0].as_str()) || levels.iter().any(String::is_empty) {
        return None;
    }
    let key = levels.pop().filter(|_| !levels.is_empty())?;
    Some((levels, key))
}

/// The table at `tables` (section first), made when absent; a nested table must be known
/// ([`NESTED`]) or set by the file.
fn table_at<'a>(
    doc: &'a mut Table,
    tables: &[String],
    name: &str,
) -> Result<&'a mut Table, ConfigError> {
    let mut table = doc;
    for (depth, level) in tables.iter().enumerate() {
        let path = tables[..=depth].join(".");
        let known = nested(&tables[0]);
        let absent = !table.contains_key(level);
        if depth > 0 && absent && !(depth == 1 && known.contains(&level.as_str())) {
            return Err(unknown_table(table, &path, depth, known, name));
        }
        let entry = table
            .entry(level.clone())
            .or_insert_with(|| Value::Table(Table::new()));
        let Value::Table(inner) = entry else {
            return Err(ConfigError::invalid(
                &format!("{path} (from {name})"),
                entry,
                "a table ([section] or [section.table])",
            ));
        };
        table = inner;
    }
    Ok(table)
}

/// The nested tables [`NESTED`] names for `section`.
fn nested(section: &str) -> &'static [&'static str] {
    NESTED
        .iter()
        .find(|(s, _)| *s == section)
        .map_or(&[], |(_, tables)| tables)
}

fn unknown_table(
    parent: &Table,
    path: &str,
    depth: usize,
    known: &[&str],
    name: &str,
) -> ConfigError {
    let mut tables: Vec<&str> = parent
        .iter()
        .filter(|(_, v)| v.is_table())
        .map(|(k, _)| k.as_str())
        .collect();
    if depth == 1 {
        tables.extend(known);
    }
    tables.sort_unstable();
    tables.dedup();
    ConfigError::UnknownTable {
        variable: name.to_owned(),
        table: path.to_owned(),
        known: if tables.is_empty() {
            "none".to_owned()
        } else {
            tables.join(", ")
        },
    }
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
