//! The audit trail: append-only and chained. Each row carries a MAC (HMAC-SHA256 under the
//! cell's [`AuditKey`], kept outside the database) over its fields and the previous row's MAC,
//! so editing, removing or inserting a row breaks verification from there on, and a trail
//! rewritten without the key does not verify. The newest row's sequence number and MAC (the
//! head, [`AuditHead`]) are exported on `/api/health` and in every finished assembly record:
//! a trail cut back to an earlier row no longer holds the head a copy kept elsewhere names.
//!
//! Rows written before the trail was keyed carry a plain SHA-256 (`mac = 'sha256'`); they
//! verify as such, and are covered by the first keyed row's MAC. No unkeyed row may follow a
//! keyed one.

use super::audit_key::AuditKey;
use super::{StoreError, Tx, now_unix_ms};
use featherlift_protocol::AuditHead;
use hmac::{Hmac, Mac};
use rusqlite::{Connection, OptionalExtension, params};
use sha2::{Digest, Sha256};

/// The hash before the first row.
pub const GENESIS: &str = "0000000000000000000000000000000000000000000000000000000000000000";

/// The `mac` column of a keyed row.
pub const KEYED: &str = "hmac-sha256";
/// The `mac` column of a row written before the trail was keyed.
pub const LEGACY: &str = "sha256";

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

/// Feeds a row's fields to a MAC or a hash, each followed by a unit separator.
fn feed<H: sha2::digest::Update>(h: &mut H, parts: &[&str; 10]) {
    for part in parts {
        h.update(part.as_bytes());
        h.update(&[0x1f]);
    }
}

/// The MAC of a row's fields (`key`), or the plain SHA-256 of a legacy row (`None`).
fn mac_parts(key: Option<&AuditKey>, parts: [&str; 10]) -> String {
    match key {
        Some(key) => {
            // HMAC takes a key of any length: new_from_slice never fails.
            let Ok(mut mac) = <Hmac<Sha256> as Mac>::new_from_slice(key.bytes()) else {
                unreachable!("HMAC-SHA256 refused a {}-byte key", key.bytes().len())
            };
            feed(&mut mac, &parts);
            hex::encode(mac.finalize().into_bytes())
        }
        None => {
            let mut h = Sha256::new();
            feed(&mut h, &parts);
            hex::encode(h.finalize())
        }
    }
}

/// The MAC of `e` as row `seq` after `prev` (`None`: a legacy row's plain SHA-256).
fn mac_row(key: Option<&AuditKey>, prev: &str, seq: i64, at: i64, e: &AuditEvent) -> String {
    mac_parts(
        key,
        [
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
        ],
    )
}

/// Appends `event` in `tx`, keyed with the store's key; returns its sequence number. The
/// store publishes the new head once `tx` commits.
pub fn append(tx: &Tx<'_>, event: &AuditEvent) -> Result<i64, StoreError> {
    Ok(append_head(tx, event)?.seq)
}

/// [`append`], returning the new row's sequence number and MAC.
pub fn append_head(tx: &Tx<'_>, event: &AuditEvent) -> Result<AuditHead, StoreError> {
    let (seq, prev) = match head(tx)? {
        Some(h) => (h.seq + 1, h.hash),
        None => (1, GENESIS.to_owned()),
    };
    let at = now_unix_ms() as i64;
    let hash = mac_row(Some(tx.key()), &prev, seq, at, event);
    tx.execute(
        "INSERT INTO audit (seq, at_unix_ms, username, role, source, category, event, result, detail, prev_hash, hash, mac)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
        params![seq, at, event.username, event.role, event.source, event.category, event.event, event.result, event.detail, prev, hash, KEYED],
    )?;
    let head = AuditHead { seq, hash };
    tx.appended(head.clone());
    Ok(head)
}

/// The newest row's sequence number and MAC; `None` for an empty trail.
pub fn head(conn: &Connection) -> Result<Option<AuditHead>, StoreError> {
    Ok(conn
        .query_row(
            "SELECT seq, hash FROM audit ORDER BY seq DESC LIMIT 1",
            [],
            |r| {
                Ok(AuditHead {
                    seq: r.get(0)?,
                    hash: r.get(1)?,
                })
            },
        )
        .optional()?)
}

/// True when the trail holds row `head.seq` with MAC `head.hash` (a head seen earlier, on
/// `/api/health` or in a record, is still part of this trail).
pub fn holds(conn: &Connection, head: &AuditHead) -> Result<bool, StoreError> {
    Ok(conn
        .query_row(
            "SELECT 1 FROM audit WHERE seq = ?1 AND hash = ?2",
            params![head.seq, head.hash],
            |_| Ok(()),
        )
        .optional()?
        .is_some())
}

/// Refuses a trail that lacks the audit row the newest finished assembly record names (rows
/// cut from the end of the trail after that record was finished).
pub fn check_records(conn: &Connection) -> Result<(), StoreError> {
    let newest: Option<(i64, AuditHead)> = conn
        .query_row(
            "SELECT id, audit_seq, audit_hash FROM assembly WHERE audit_seq IS NOT NULL ORDER BY audit_seq DESC LIMIT 1",
            [],
            |r| {
                Ok((
                    r.get(0)?,
                    AuditHead {
                        seq: r.get(1)?,
                        hash: r.get(2)?,
                    },
                ))
            },
        )
        .optional()?;
    match newest {
        Some((id, head)) if !holds(conn, &head)? => Err(chain_error(
            head.seq,
            format!(
                "assembly record {id} names audit row {} with MAC {}, which the trail does not \
                 hold: rows were removed from its end",
                head.seq, head.hash
            ),
        )),
        _ => Ok(()),
    }
}

/// True when the trail holds a keyed row (its key must then be at hand).
pub fn has_keyed_rows(conn: &Connection) -> Result<bool, StoreError> {
    Ok(conn
        .query_row(
            "SELECT 1 FROM audit WHERE mac = ?1 LIMIT 1",
            [KEYED],
            |_| Ok(()),
        )
        .optional()?
        .is_some())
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
    /// This row's MAC.
    pub hash: String,
}

fn chain_error(seq: i64, reason: impl Into<String>) -> StoreError {
    StoreError::AuditChain {
        seq,
        reason: reason.into(),
    }
}

/// Checks every row's MAC and link under `key`, oldest first; returns the head.
pub fn verify_chain(conn: &Connection, key: &AuditKey) -> Result<Option<AuditHead>, StoreError> {
    let mut stmt = conn.prepare(
        "SELECT seq, at_unix_ms, username, role, source, category, event, result, detail, prev_hash, hash, mac FROM audit ORDER BY seq",
    )?;
    let mut rows = stmt.query([])?;
    let mut prev = GENESIS.to_owned();
    let mut expected_seq = 1;
    let mut keyed_seen = false;
    while let Some(r) = rows.next()? {
        let seq: i64 = r.get(0)?;
        let at = r.get::<_, i64>(1)?.to_string();
        let fields: Vec<String> = (2..=8).map(|i| r.get(i)).collect::<Result<_, _>>()?;
        let (prev_hash, hash, mac): (String, String, String) = (r.get(9)?, r.get(10)?, r.get(11)?);
        if seq != expected_seq {
            return Err(chain_error(
                seq,
                format!("sequence gap: expected {expected_seq}"),
            ));
        }
        if prev_hash != prev {
            return Err(chain_error(seq, "previous-MAC link does not match"));
        }
        let row_key = match mac.as_str() {
            KEYED => Some(key),
            LEGACY if !keyed_seen => None,
            LEGACY => return Err(chain_error(seq, "an unkeyed row after a keyed one")),
            other => return Err(chain_error(seq, format!("unknown MAC scheme {other:?}"))),
        };
        keyed_seen |= row_key.is_some();
        let parts = [
            prev.as_str(),
            &seq.to_string(),
            &at,
            &fields[0],
            &fields[1],
            &fields[2],
            &fields[3],
            &fields[4],
            &fields[5],
            &fields[6],
        ];
        if mac_parts(row_key, parts) != hash {
            return Err(chain_error(
                seq,
                "row MAC does not match its contents (the row was changed, or this is not the \
                 trail's audit key)",
            ));
        }
        prev = hash;
        expected_seq += 1;
    }
    Ok((expected_seq > 1).then(|| AuditHead {
        seq: expected_seq - 1,
        hash: prev,
    }))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn event(n: u32) -> AuditEvent {
        AuditEvent::system("system", "test", format!("{{\"n\":{n}}}"))
    }

    fn store() -> Connection {
        let mut conn = Connection::open_in_memory().expect("in-memory store");
        crate::store::schema::migrate(&mut conn, std::path::Path::new(":memory:")).expect("schema");
        conn
    }

    /// A row as a build before the keyed trail wrote it: plain SHA-256, `mac = 'sha256'`.
    fn append_legacy(conn: &Connection, e: &AuditEvent) {
        let (seq, prev) = match head(conn).unwrap() {
            Some(h) => (h.seq + 1, h.hash),
            None => (1, GENESIS.to_owned()),
        };
        let at = 1_000 + seq;
        let hash = mac_row(None, &prev, seq, at, e);
        conn.execute(
            "INSERT INTO audit (seq, at_unix_ms, username, role, source, category, event, result, detail, prev_hash, hash, mac)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
            params![seq, at, e.username, e.role, e.source, e.category, e.event, e.result, e.detail, prev, hash, LEGACY],
        )
        .unwrap();
    }

    fn append_keyed(conn: &mut Connection, key: &AuditKey, e: &AuditEvent) -> AuditHead {
        let tx = Tx::new(conn, key).unwrap();
        append(&tx, e).unwrap();
        tx.commit().unwrap().expect("a head")
    }

    #[test]
    fn keyed_rows_verify_under_their_key_only_and_legacy_rows_only_before_them() {
        let key = AuditKey::for_tests();
        let mut conn = store();
        append_legacy(&conn, &event(1));
        append_legacy(&conn, &event(2));
        assert!(!has_keyed_rows(&conn).unwrap());
        append_keyed(&mut conn, &key, &event(3));
        let last = append_keyed(&mut conn, &key, &event(4));
        assert_eq!(last.seq, 4);
        assert_eq!(verify_chain(&conn, &key).unwrap(), Some(last.clone()));
        assert!(holds(&conn, &last).unwrap() && has_keyed_rows(&conn).unwrap());

        let other = AuditKey::load_hex(&"11".repeat(32));
        let err = verify_chain(&conn, &other).unwrap_err().to_string();
        assert!(
            err.contains("sequence 3") && err.contains("not the trail's audit key"),
            "{err}"
        );

        append_legacy(&conn, &event(5));
        let err = verify_chain(&conn, &key).unwrap_err().to_string();
        assert!(
            err.contains("sequence 5") && err.contains("an unkeyed row after a keyed one"),
            "{err}"
        );
    }

    #[test]
    fn a_changed_legacy_row_breaks_the_first_keyed_link() {
        let key = AuditKey::for_tests();
        let mut conn = store();
        append_legacy(&conn, &event(1));
        append_keyed(&mut conn, &key, &event(2));
        // Rewrite row 1 and its plain hash consistently: row 1 verifies, row 2's link breaks.
        conn.execute_batch("DROP TRIGGER audit_no_update").unwrap();
        let forged = mac_parts(
            None,
            [
                GENESIS, "1", "1001", "system", "system", "server", "system", "test", "ok", "{}",
            ],
        );
        conn.execute(
            "UPDATE audit SET detail = '{}', hash = ?1 WHERE seq = 1",
            [&forged],
        )
        .unwrap();
        let err = verify_chain(&conn, &key).unwrap_err().to_string();
        assert!(
            err.contains("sequence 2") && err.contains("previous-MAC link"),
            "{err}"
        );
    }
}
