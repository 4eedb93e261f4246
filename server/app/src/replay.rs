//! `featherlift replay FILE.mcap`: a recording's robot states, samples and commands through a
//! fresh controller built from the recording's own configuration; reports every cycle where
//! this build decides otherwise (the command to the robot, the mode, a command's acceptance).
//!
//! ```text
//!  file ─▶ metadata (configuration document, thresholds at start, robot cycle)
//!       ─▶ Config ─▶ cellhost::replay_cell_config ─▶ Replayer
//!  messages in file order ─▶ channels::decode ─▶ Replayer::apply ─▶ compare with the recording
//! ```
//! Paths in the configuration (robot model, loads, obstacles) are read as they were written:
//! run it from the folder the server ran in.

use crate::config::Config;
use crate::recording::channels::{self, Decoded, SessionMark, json};
use crate::recording::file::{self, RecordingError};
use crate::telemetry::frame::wire_mode;
use featherlift_cell::control::replay::{Replayed, Replayer};
use featherlift_cell::control::tape::{TapeEntry, TapeRecord};
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// Differences listed in a report (all are counted).
const LISTED: usize = 20;

/// What a replay found.
#[derive(Debug, Default, Serialize)]
pub struct ReplayReport {
    /// Answered cycles replayed.
    pub cycles: u64,
    /// Commands replayed.
    pub commands: u64,
    /// Calibration fits taken.
    pub fits: u64,
    /// Raw force/torque samples fed.
    pub samples: u64,
    /// Assembly sessions marked in the recording.
    pub sessions: Vec<i64>,
    /// Decisions that differ.
    pub differences: u64,
    /// The first differences.
    pub listed: Vec<Difference>,
    /// Why the replay stopped before the end (entries lost in the recording), if it did.
    pub stopped: Option<String>,
    /// False when the file ended early (it was still being written, or cut).
    pub complete: bool,
}

/// One decision that differs.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// The robot's IPOC of the cycle.
    pub ipoc: Option<u64>,
    /// Which decision.
    pub what: &'static str,
    /// As recorded.
    pub recorded: Value,
    /// As replayed.
    pub replayed: Value,
}

/// Why a recording could not be replayed at all.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading it.
    #[error("{0}")]
    File(String),
    /// Its metadata.
    #[error("recording metadata `{key}`: {message}")]
    Metadata {
        /// Which key.
        key: &'static str,
        /// Why.
        message: String,
    },
}

/// Replays the recording at `path`.
pub fn replay_file(path: &Path) -> Result<ReplayReport, ReplayError> {
    let input = std::fs::File::open(path)
        .map_err(|e| ReplayError::File(format!("{}: {e}", path.display())))?;
    replay(std::io::BufReader::new(input))
}

/// Replays a recording read from `input` (as a stream: one chunk in memory at a time).
pub fn replay<R: std::io::Read>(input: R) -> Result<ReplayReport, ReplayError> {
    let mut replayer: Option<Replayer> = None;
    let mut report = ReplayReport::default();
    let mut ipoc = None;
    let visit = file::visit(input, |seen, m| {
        if report.stopped.is_some() {
            return Ok(false);
        }
        let replayer = match &mut replayer {
            Some(r) => r,
            None => {
                replayer.insert(build(&seen.metadata).map_err(|e| RecordingError::Message {
                    topic: "metadata".into(),
                    message: e.to_string(),
                })?)
            }
        };
        let decoded = channels::decode(m.topic, m.data).map_err(|e| RecordingError::Message {
            topic: m.topic.into(),
            message: e.to_string(),
        })?;
        let (record, recorded_mode) = match decoded {
            Some(Decoded::Tape(record, mode)) => (record, mode),
            Some(Decoded::Mark(SessionMark::AssemblyOpen { assembly_id })) => {
                report.sessions.push(assembly_id);
                return Ok(true);
            }
            Some(Decoded::Mark(_)) | None => return Ok(true),
        };
        if let TapeEntry::State(state) = record.entry {
            ipoc = Some(state.sequence);
        }
        match replayer.apply(&record) {
            Ok(replayed) => compare(&record, recorded_mode, replayed, ipoc, &mut report),
            Err(e) => report.stopped = Some(e.to_string()),
        }
        Ok(true)
    })
    .map_err(|e| ReplayError::File(e.to_string()))?;
    report.complete = visit.complete;
    Ok(report)
}

fn build(metadata: &BTreeMap<String, String>) -> Result<Replayer, ReplayError> {
    let meta = |key: &'static str| {
        metadata.get(key).ok_or_else(|| ReplayError::Metadata {
            key,
            message: "missing (not a Featherlift recording?)".into(),
        })
    };
    let bad = |key: &'static str| move |e: String| ReplayError::Metadata { key, message: e };
    let (mut config, _) = Config::from_toml_with_env(
        meta("config_toml")?,
        Path::new("<recording>"),
        std::iter::empty(),
    )
    .map_err(|e| bad("config_toml")(e.to_string()))?;
    config.thresholds = serde_json::from_str(meta("thresholds_at_start")?)
        .map_err(|e| bad("thresholds_at_start")(e.to_string()))?;
    let cycle_ns: u64 = meta("cycle_ns")?
        .parse()
        .map_err(|e: std::num::ParseIntError| bad("cycle_ns")(e.to_string()))?;
    let cell_config = crate::cellhost::replay_cell_config(&config)
        .map_err(|e| bad("config_toml")(e.to_string()))?;
    Replayer::new(&cell_config, Duration::from_nanos(cycle_ns))
        .map_err(|e| bad("config_toml")(e.to_string()))
}

fn compare(
    record: &TapeRecord,
    recorded_mode: Option<Value>,
    replayed: Replayed,
    ipoc: Option<u64>,
    report: &mut ReplayReport,
) {
    let mut differ = |what, recorded: Value, replayed: Value| {
        report.differences += 1;
        if report.listed.len() < LISTED {
            report.listed.push(Difference {
                ipoc,
                what,
                recorded,
                replayed,
            });
        }
    };
    match (record.entry, replayed) {
        (TapeEntry::Sample(_), _) => report.samples += 1,
        (TapeEntry::Command { accepted, .. }, Replayed::Command { accepted: again }) => {
            report.commands += 1;
            if accepted != again {
                differ("command accepted", accepted.into(), again.into());
            }
        }
        (TapeEntry::Step(step), Replayed::Step { command, mode, .. }) => {
            report.cycles += 1;
            report.fits += u64::from(step.fit_taken);
            if command != step.command {
                differ("command to the robot", json(&step.command), json(&command));
            }
            let mode = json(&wire_mode(&mode));
            if let Some(recorded) = recorded_mode
                && recorded != mode
            {
                differ("mode", recorded, mode);
            }
        }
        _ => {}
    }
}

impl ReplayReport {
    /// The report for a person.
    pub fn summary(&self) -> String {
        let mut out = format!(
            "replayed {} cycles, {} commands, {} raw samples, {} calibration fits; sessions {:?}\n",
            self.cycles, self.commands, self.samples, self.fits, self.sessions
        );
        if !self.complete {
            out.push_str("the file ends early (still being written, or cut)\n");
        }
        if let Some(why) = &self.stopped {
            out.push_str(&format!("stopped: {why}\n"));
        }
        out.push_str(&format!(
            "{} decisions differ from the recording\n",
            self.differences
        ));
        for d in &self.listed {
            out.push_str(&format!(
                "  ipoc {:?}: {}: recorded {} replayed {}\n",
                d.ipoc, d.what, d.recorded, d.replayed
            ));
        }
        out
    }
}
