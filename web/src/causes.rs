//! Causes and refusals in the operator's language, written from the server's data.
//!
//! The server sends a cause (`featherlift_protocol::telemetry::Cause`) or a refusal
//! (`ErrorDetail`) as a stable `code` (a refusal also its `reason` and `field`), its typed
//! `params` and an English `message`. The sentence comes from [`crate::cause_texts`] by reason,
//! then by code, filled from the params in both languages; the message is never read. When no
//! row fits, or a row's value is missing from the params, the server's message is shown
//! unchanged: a cause is never hidden or guessed.

use crate::cause_texts::{Arg, CAUSES, CODES, REASONS, Row};
use crate::i18n::{Lang, T, tr, tr_args};
use featherlift_protocol::Params;
use featherlift_protocol::telemetry::Cause;

/// A refusal as the server sent it.
#[derive(Debug, Clone, Copy)]
pub struct Refusal<'a> {
    /// The stable code.
    pub code: &'a str,
    /// The precise rule, if the server named one.
    pub reason: Option<&'a str>,
    /// The field it is about.
    pub field: Option<&'a str>,
    /// The values.
    pub params: &'a Params,
    /// The server's English sentence.
    pub message: &'a str,
}

/// A number as people read it: integers whole, others to at most two decimals.
pub fn number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

fn arg(a: Arg, p: &Params, field: Option<&str>) -> Option<String> {
    let n = |v: Option<f64>| v.map(number);
    let s = |v: &Option<String>| v.clone();
    match a {
        Arg::Value => n(p.value),
        Arg::Limit => n(p.limit),
        Arg::Min => n(p.min),
        Arg::Max => n(p.max),
        Arg::Unit => s(&p.unit),
        Arg::Value2 => n(p.value2),
        Arg::Limit2 => n(p.limit2),
        Arg::Unit2 => s(&p.unit2),
        Arg::Target => n(p.target),
        Arg::Axis => s(&p.axis),
        Arg::Count => p.count.map(|c| c.to_string()),
        Arg::Index => p.index.map(|i| i.to_string()),
        Arg::Index1 => p.index.map(|i| (i + 1).to_string()),
        Arg::From => p.from.map(|v| v.to_string()),
        Arg::To => p.to.map(|v| v.to_string()),
        Arg::Window => n(p.window_ms),
        Arg::Status => p.status.map(|w| format!("0x{w:08x}")),
        Arg::Bits => (!p.bits.is_empty()).then(|| p.bits.join(", ")),
        Arg::Name => s(&p.name),
        Arg::Other => s(&p.other),
        Arg::Field => field.map(str::to_owned),
    }
}

/// The row's sentence in `lang`, or None when a value it needs is missing.
fn fill(lang: Lang, row: &Row, p: &Params, field: Option<&str>) -> Option<String> {
    let (_, args, en, zh) = row;
    let values: Vec<String> = args
        .iter()
        .map(|a| arg(*a, p, field))
        .collect::<Option<_>>()?;
    let mut out = String::new();
    let mut rest = if lang == Lang::En { *en } else { *zh };
    let mut values = values.iter();
    while let Some(at) = rest.find("{}") {
        out.push_str(&rest[..at]);
        out.push_str(values.next()?);
        rest = &rest[at + 2..];
    }
    out.push_str(rest);
    Some(out)
}

fn row<'t>(table: &'t [Row], code: &str) -> Option<&'t Row> {
    table.iter().find(|r| r.0 == code)
}

fn sequence(mode: &str) -> Option<T> {
    Some(match mode {
        "calibrating" => T::ModeCalibrating,
        "verifying" => T::ModeVerifying,
        "hand_guiding" => T::ModeHandGuiding,
        "unloading" => T::ModeUnloading,
        _ => return None,
    })
}

/// The cause as the operator reads it in `lang`: the sequence it ended, the cause under it,
/// and who asked for it when the server says.
pub fn text(lang: Lang, cause: &Cause) -> String {
    let mut what = row(CAUSES, &cause.code)
        .and_then(|r| fill(lang, r, &cause.params, None))
        .unwrap_or_else(|| cause.message.clone());
    if let Some(key) = cause.params.mode.as_deref().and_then(sequence) {
        what = tr_args(lang, T::CauseJoin, &[tr(lang, key), &what]);
    }
    if let Some(under) = &cause.under {
        what = tr_args(lang, T::CauseJoin, &[&what, &text(lang, under)]);
    }
    match &cause.by {
        Some(by) => tr_args(lang, T::CauseBy, &[&what, by]),
        None => what,
    }
}

/// A refusal as the operator reads it in `lang` (without the "Refused:" prefix).
pub fn refusal(lang: Lang, r: &Refusal<'_>) -> String {
    let by_reason = r.reason.and_then(|reason| row(REASONS, reason));
    [by_reason, row(CODES, r.code), row(REASONS, r.code)]
        .into_iter()
        .flatten()
        .find_map(|row| fill(lang, row, r.params, r.field))
        .unwrap_or_else(|| r.message.to_owned())
}

#[cfg(test)]
#[path = "causes_tests.rs"]
mod tests;
