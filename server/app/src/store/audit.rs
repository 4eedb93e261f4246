//! The audit trail: append-only, hash-chained (each row's hash covers its fields and the
//! previous row's hash, so editing or removing a row breaks verification from there on).

use super::{StoreError, now_unix_ms};
use rusqlite::{Connection, OptionalExtension, Transaction, params};
use sha2::{Digest, Sha256};

/// The hash before the first row.
pub const GENESIS: &str = "0000000000000000000000000000000000000000000000000000000000000000";

/// One auditable event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AuditEvent {
    /// Who (user name, or `system`).
    pub username: String,
    /// Their role (or `system`).
    pub role: String,
    /// Where from (client address).
    pub source: String,
    /// `auth`, `lease`, `command`, `stop`, `settings`, `loads`, `calibration`, `assembly`,
    /// `users`, `system`.
    pub category: &'static str,
    /// What, e.g. `login`, `lease_acquire`, `guiding_start`.
    pub event: String,
    /// `ok`, `refused:<code>`, `failed`.
    pub result: String,
    /// Details (JSON text: old → new values, causes).
    pub detail: String,
}

impl AuditEvent {
    /// A system event.
    pub fn system(category: &'static str, event: &str, detail: String) -> Self {
        AuditEvent {
            username: "system".into(),
            role: "system".into(),
            source: "server".into(),
            category,
            event: event.into(),
            result: "ok".into(),
            detail,
        }
    }
}

fn hash_parts(parts: [&str; 10]) -> String {
    let mut h = Sha256::new();
    for part in parts {
        h.update(part.as_bytes());
        h.update([0x1f]);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn hash_row(prev: &str, seq: i64, at: i64, e: &AuditEvent) -> String {
    hash_parts([
        prev,
        &seq.to_string(),
        &at.to_string(),
        &e.username,
        &e.role,
        &e.source,
        e.category,
        &e.event,
        &e.result,
        &e.detail,
    ])
}

/// Appends `event` in `tx`; returns its sequence number.
pub fn append(tx: &Transaction<'_>, event: &AuditEvent) -> Result<i64, StoreError> {
    let last: Option<(i64, String)> = tx
        .query_row(
            "SELECT seq, hash FROM audit ORDER BY seq DESC LIMIT 1",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let (seq, prev) = match last {
        Some((seq, hash)) => (seq + 1, hash),
        None => (1, GENESIS.to_owned()),
    };
    let at = now_unix_ms() as i64;
    let hash = hash_row(&prev, seq, at, event);
    tx.execute(
        "INSERT INTO audit (seq, at_unix_ms, username, role, source, category, event, result, detail, prev_hash, hash)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
        params![seq, at, event.username, event.role, event.source, event.category, event.event, event.result, event.detail, prev, hash],
    )?;
    Ok(seq)
}

/// A stored audit row.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
pub struct AuditRow {
    /// Sequence number.
    pub seq: i64,
    /// When, Unix ms.
    pub at_unix_ms: i64,
    /// Who.
    pub username: String,
    /// Role.
    pub role: String,
    /// Where from.
    pub source: String,
    /// Category.
    pub category: String,
    /// Event.
    pub event: String,
    /// Result.
    pub result: String,
    /// Detail.
    pub detail: String,
    /// This row's hash.
    pub hash: String,
}

/// Checks every row's hash and link, oldest first.
pub fn verify_chain(conn: &Connection) -> Result<(), StoreError> {
    let mut stmt = conn.prepare(
        "SELECT seq, at_unix_ms, username, role, source, category, event, result, detail, prev_hash, hash FROM audit ORDER BY seq",
    )?;
    let mut rows = stmt.query([])?;
    let mut prev = GENESIS.to_owned();
    let mut expected_seq = 1;
    while let Some(r) = rows.next()? {
        let seq: i64 = r.get(0)?;
        let fields: Vec<String> = (1..=8)
            .map(|i| {
                if i == 1 {
                    r.get::<_, i64>(1).map(|v| v.to_string())
                } else {
                    r.get::<_, String>(i)
                }
            })
            .collect::<Result<_, _>>()?;
        let prev_hash: String = r.get(9)?;
        let hash: String = r.get(10)?;
        if seq != expected_seq {
            return Err(StoreError::AuditChain {
                seq,
                reason: format!("sequence gap: expected {expected_seq}"),
            });
        }
        if prev_hash != prev {
            return Err(StoreError::AuditChain {
                seq,
                reason: "previous-hash link does not match".into(),
            });
        }
        let computed = hash_parts([
            &prev,
            &seq.to_string(),
            &fields[0],
            &fields[1],
            &fields[2],
            &fields[3],
            &fields[4],
            &fields[5],
            &fields[6],
            &fields[7],
        ]);
        if computed != hash {
            return Err(StoreError::AuditChain {
                seq,
                reason: "row hash does not match its contents".into(),
            });
        }
        prev = hash;
        expected_seq += 1;
    }
    Ok(())
}

/// The newest `limit` rows, newest first.
pub fn recent(conn: &Connection, limit: i64) -> Result<Vec<AuditRow>, StoreError> {
    let mut stmt = conn.prepare(
        "SELECT seq, at_unix_ms, username, role, source, category, event, result, detail, hash FROM audit ORDER BY seq DESC LIMIT ?1",
    )?;
    let rows = stmt.query_map([limit], |r| {
        Ok(AuditRow {
            seq: r.get(0)?,
            at_unix_ms: r.get(1)?,
            username: r.get(2)?,
            role: r.get(3)?,
            source: r.get(4)?,
            category: r.get(5)?,
            event: r.get(6)?,
            result: r.get(7)?,
            detail: r.get(8)?,
            hash: r.get(9)?,
        })
    })?;
    Ok(rows.collect::<Result<_, _>>()?)
}
