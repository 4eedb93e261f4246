//! Typed, checked access to one `[section]` of the TOML configuration.
//!
//! Every getter names the key, the value found and what is allowed when it refuses, and
//! [`Section::finish`] refuses keys nobody asked for (a typo never passes silently).

use super::ConfigError;
use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::PathBuf;
use toml::{Table, Value};

/// One section being read.
#[derive(Debug)]
pub struct Section {
    name: String,
    table: Table,
    used: BTreeSet<String>,
}

impl Section {
    /// Takes `[name]` out of `doc` (an absent section reads as empty).
    pub fn take(doc: &mut Table, name: &str) -> Result<Self, ConfigError> {
        let table = match doc.remove(name) {
            None => Table::new(),
            Some(Value::Table(table)) => table,
            Some(other) => {
                return Err(ConfigError::invalid(name, &other, "a table ([section])"));
            }
        };
        Ok(Self {
            name: name.to_owned(),
            table,
            used: BTreeSet::new(),
        })
    }

    fn key(&self, key: &str) -> String {
        format!("{}.{}", self.name, key)
    }

    /// True when the section sets `key`.
    pub fn has(&self, key: &str) -> bool {
        self.table.contains_key(key)
    }

    fn get(&mut self, key: &str) -> Option<Value> {
        self.used.insert(key.to_owned());
        self.table.get(key).cloned()
    }

    /// A string.
    pub fn string(&mut self, key: &str, default: &str) -> Result<String, ConfigError> {
        match self.get(key) {
            None => Ok(default.to_owned()),
            Some(Value::String(s)) => Ok(s),
            Some(other) => Err(ConfigError::invalid(&self.key(key), &other, "a string")),
        }
    }

    /// One of a fixed set of strings.
    pub fn choice(
        &mut self,
        key: &str,
        default: &str,
        allowed: &[&str],
    ) -> Result<String, ConfigError> {
        let value = self.string(key, default)?;
        if allowed.contains(&value.as_str()) {
            Ok(value)
        } else {
            let list: Vec<String> = allowed.iter().map(|a| format!("\"{a}\"")).collect();
            Err(ConfigError::invalid(
                &self.key(key),
                &Value::String(value),
                &format!("one of {}", list.join(", ")),
            ))
        }
    }

    /// An integer in `min..=max`.
    pub fn int(&mut self, key: &str, default: i64, min: i64, max: i64) -> Result<i64, ConfigError> {
        let allowed = format!("an integer in {min}..={max}");
        match self.get(key) {
            None => Ok(default),
            Some(Value::Integer(i)) if (min..=max).contains(&i) => Ok(i),
            Some(other) => Err(ConfigError::invalid(&self.key(key), &other, &allowed)),
        }
    }

    /// A finite number in `min..=max` (integers accepted).
    pub fn float(
        &mut self,
        key: &str,
        default: f64,
        min: f64,
        max: f64,
    ) -> Result<f64, ConfigError> {
        let allowed = format!("a finite number in {min}..={max}");
        let value = match self.get(key) {
            None => return Ok(default),
            Some(Value::Float(f)) => f,
            Some(Value::Integer(i)) => i as f64,
            Some(other) => return Err(ConfigError::invalid(&self.key(key), &other, &allowed)),
        };
        if value.is_finite() && (min..=max).contains(&value) {
            Ok(value)
        } else {
            Err(ConfigError::invalid(
                &self.key(key),
                &Value::Float(value),
                &allowed,
            ))
        }
    }

    /// Three finite numbers, each in `min..=max`.
    pub fn vec3(
        &mut self,
        key: &str,
        default: [f64; 3],
        min: f64,
        max: f64,
    ) -> Result<[f64; 3], ConfigError> {
        Ok(self.optional_numbers(key, min, max)?.unwrap_or(default))
    }

    /// `N` finite numbers, each in `min..=max`, or None when the key is absent.
    pub fn optional_numbers<const N: usize>(
        &mut self,
        key: &str,
        min: f64,
        max: f64,
    ) -> Result<Option<[f64; N]>, ConfigError> {
        let allowed = format!("an array of {N} finite numbers, each in {min}..={max}");
        let Some(value) = self.get(key) else {
            return Ok(None);
        };
        let bad = || ConfigError::invalid(&self.key(key), &value, &allowed);
        let Value::Array(items) = &value else {
            return Err(bad());
        };
        if items.len() != N {
            return Err(bad());
        }
        let mut out = [0.0; N];
        for (slot, item) in out.iter_mut().zip(items) {
            *slot = match item {
                Value::Float(f) => *f,
                Value::Integer(i) => *i as f64,
                _ => return Err(bad()),
            };
            if !(slot.is_finite() && (min..=max).contains(slot)) {
                return Err(bad());
            }
        }
        Ok(Some(out))
    }

    /// A boolean.
    pub fn boolean(&mut self, key: &str, default: bool) -> Result<bool, ConfigError> {
        match self.get(key) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(b),
            Some(other) => Err(ConfigError::invalid(
                &self.key(key),
                &other,
                "true or false",
            )),
        }
    }

    /// An `IP:port` socket address.
    pub fn socket_addr(
        &mut self,
        key: &str,
        default: Option<&str>,
    ) -> Result<Option<SocketAddr>, ConfigError> {
        let Some(value) = self
            .get(key)
            .or_else(|| default.map(|d| Value::String(d.to_owned())))
        else {
            return Ok(None);
        };
        match &value {
            Value::String(s) => match s.parse() {
                Ok(addr) => Ok(Some(addr)),
                Err(_) => Err(ConfigError::invalid(
                    &self.key(key),
                    &value,
                    "an IP:port socket address, e.g. \"127.0.0.1:8080\"",
                )),
            },
            _ => Err(ConfigError::invalid(
                &self.key(key),
                &value,
                "an IP:port socket address string",
            )),
        }
    }

    /// A non-empty path.
    pub fn path(&mut self, key: &str, default: &str) -> Result<PathBuf, ConfigError> {
        let text = self.string(key, default)?;
        if text.is_empty() {
            return Err(ConfigError::invalid(
                &self.key(key),
                &Value::String(text),
                "a non-empty path",
            ));
        }
        Ok(PathBuf::from(text))
    }

    /// A list of strings.
    pub fn strings(&mut self, key: &str) -> Result<Vec<String>, ConfigError> {
        let Some(value) = self.get(key) else {
            return Ok(Vec::new());
        };
        let bad = || ConfigError::invalid(&self.key(key), &value, "an array of strings");
        let Value::Array(items) = &value else {
            return Err(bad());
        };
        items
            .iter()
            .map(|i| i.as_str().map(str::to_owned).ok_or_else(bad))
            .collect()
    }

    /// The keys not read yet (for passing to a driver's own config type).
    pub fn rest(&mut self) -> Table {
        let mut rest = Table::new();
        for (key, value) in &self.table {
            if !self.used.contains(key) {
                rest.insert(key.clone(), value.clone());
            }
        }
        for key in rest.keys() {
            self.used.insert(key.clone());
        }
        rest
    }

    /// Refuses any key that was not read.
    pub fn finish(self) -> Result<(), ConfigError> {
        match self.table.keys().find(|k| !self.used.contains(*k)) {
            None => Ok(()),
            Some(key) => Err(ConfigError::UnknownKey {
                key: format!("{}.{}", self.name, key),
            }),
        }
    }
}
