//! A session's recording for download: as MCAP (the run from its start up to the session's end,
//! so that it replays; the session's marks inside) or as CSV (one row per cycle of the session).
//! Both read the run file twice as a stream (memory: one chunk), never whole.
//!
//! ```text
//!  run file ─▶ window(assembly id): the message indices of its marks
//!  run file ─▶ write_mcap (messages before the window's end) | write_csv (cycles inside it)
//! ```

use super::channels::{self, Decoded, SessionMark};
use super::file::{self, RecordingError, RunWriter};
use serde_json::Value;
use std::io::{Read, Seek, Write};

/// Where a session sits in a run's messages (indices in file order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// The index of its open mark.
    pub open: u64,
    /// One past its last message: after its finish mark, or the end while it is open.
    pub end: u64,
    /// Whether it was finished.
    pub finished: bool,
}

/// The window of session `assembly_id` in the run read from `input` (None: not in this run).
pub fn window<R: Read>(input: R, assembly_id: i64) -> Result<Option<Window>, RecordingError> {
    let (mut open, mut finish) = (None, None);
    let visit = file::visit(input, |seen, m| {
        if m.topic == channels::EVENT
            && let Ok(Some(Decoded::Mark(mark))) = channels::decode(m.topic, m.data)
        {
            match mark {
                SessionMark::AssemblyOpen { assembly_id: id } if id == assembly_id => {
                    open = Some(seen.messages);
                }
                SessionMark::AssemblyFinished { assembly_id: id } if id == assembly_id => {
                    finish = Some(seen.messages);
                    return Ok(false);
                }
                _ => {}
            }
        }
        Ok(true)
    })?;
    Ok(open.map(|open| Window {
        open,
        end: finish.map_or(visit.messages, |i| i + 1),
        finished: finish.is_some(),
    }))
}

/// Writes the run's messages before `window.end` as a complete MCAP file on `out`.
pub fn write_mcap<R: Read, W: Write + Seek>(
    input: R,
    window: Window,
    out: W,
) -> Result<W, RecordingError> {
    let mut writer: Option<RunWriter<W>> = None;
    let mut out = Some(out);
    file::visit(input, |seen, m| {
        if seen.messages >= window.end {
            return Ok(false);
        }
        if writer.is_none()
            && let Some(out) = out.take()
        {
            writer = Some(RunWriter::new(out, seen.metadata.clone())?);
        }
        if let Some(w) = writer.as_mut() {
            w.put_raw(m.topic, m.log_time, m.data)?;
        }
        Ok(true)
    })?;
    match (writer, out) {
        (Some(writer), _) => writer.finish(),
        (None, Some(out)) => RunWriter::new(out, Default::default())?.finish(),
        (None, None) => Err(RecordingError::Message {
            topic: "export".into(),
            message: "no output".into(),
        }),
    }
}

/// The CSV columns.
pub const CSV_HEADER: &str = "t_s,ipoc,mode,a1_deg,a2_deg,a3_deg,a4_deg,a5_deg,a6_deg,\
x_mm,y_mm,z_mm,a_deg,b_deg,c_deg,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm,commanded_speed_mm_per_s";

/// Writes one row per answered cycle of the session (time from its open mark); returns the
/// rows written.
pub fn write_csv<R: Read, W: Write>(
    input: R,
    window: Window,
    mut out: W,
) -> Result<usize, RecordingError> {
    let io = |e: std::io::Error| RecordingError::File {
        path: "csv export".into(),
        message: e.to_string(),
    };
    writeln!(out, "{CSV_HEADER}").map_err(io)?;
    let mut start_ns = None;
    let mut rows = 0;
    file::visit(input, |seen, m| {
        if seen.messages >= window.end {
            return Ok(false);
        }
        if seen.messages < window.open {
            return Ok(true);
        }
        let start = *start_ns.get_or_insert(m.log_time);
        if m.topic == channels::CYCLE {
            let cycle: Value =
                serde_json::from_slice(m.data).map_err(|e| RecordingError::Message {
                    topic: m.topic.into(),
                    message: e.to_string(),
                })?;
            writeln!(out, "{}", csv_row(&cycle, start)).map_err(io)?;
            rows += 1;
        }
        Ok(true)
    })?;
    out.flush().map_err(io)?;
    Ok(rows)
}

fn csv_row(cycle: &Value, start_ns: u64) -> String {
    let t_s = cycle["timestamp_ns"]
        .as_u64()
        .map(|t| t.saturating_sub(start_ns) as f64 * 1e-9);
    let mut cells = vec![
        t_s.map_or(String::new(), |t| format!("{t:.4}")),
        cycle["ipoc"]
            .as_u64()
            .map_or(String::new(), |i| i.to_string()),
        cycle["mode"]["kind"].as_str().unwrap_or("").to_owned(),
    ];
    cells.extend(numbers(&cycle["joints_deg"], 6, 4));
    let pose = &cycle["tool_pose"];
    for key in ["x_mm", "y_mm", "z_mm", "a_deg", "b_deg", "c_deg"] {
        cells.push(number(&pose[key], 4));
    }
    cells.extend(numbers(&cycle["external_force_n"], 3, 3));
    cells.extend(numbers(&cycle["external_torque_nm"], 3, 4));
    cells.push(number(&cycle["commanded_speed_mm_per_s"], 3));
    cells.join(",")
}

fn numbers(v: &Value, n: usize, decimals: usize) -> Vec<String> {
    (0..n).map(|i| number(&v[i], decimals)).collect()
}

fn number(v: &Value, decimals: usize) -> String {
    v.as_f64()
        .map_or(String::new(), |x| format!("{x:.decimals$}"))
}
