//! Typed reads and writes of the store's tables (called inside `Store::write` / `Store::read`
//! jobs). JSON columns hold the protocol's own types, so what is stored is what was shown.

use super::audit::{self, AuditEvent};
use super::{StoreError, Tx, now_unix_ms};
use featherlift_protocol::AuditHead;
use featherlift_protocol::assembly::{
    AssemblyEvent, AssemblyRecord, AssemblyResult, AssemblySummary, UnloadPoint,
};
use featherlift_protocol::auth::{Role, UserInfo};
use featherlift_protocol::calibration::{CalibrationResult, Decision};
use featherlift_protocol::loads::{Load, LoadSpec};
use featherlift_protocol::settings::{Settings, SettingsChange};
use rusqlite::{Connection, OptionalExtension, params};

fn decode<T: serde::de::DeserializeOwned>(what: &str, text: &str) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt {
        what: what.to_owned(),
        message: e.to_string(),
    })
}

fn encode<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".to_owned())
}

/// A stored user with its password hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredUser {
    /// User name.
    pub username: String,
    /// Role.
    pub role: Role,
    /// PHC string (Argon2id).
    pub password_hash: String,
    /// Not disabled.
    pub enabled: bool,
    /// A demonstration account (signs in only while `auth.demo_accounts` is on).
    pub demo: bool,
}

/// Number of users.
pub fn user_count(conn: &Connection) -> Result<i64, StoreError> {
    Ok(conn.query_row("SELECT COUNT(*) FROM users", [], |r| r.get(0))?)
}

/// Inserts a user.
pub fn insert_user(
    conn: &Connection,
    username: &str,
    role: Role,
    hash: &str,
    demo: bool,
) -> Result<(), StoreError> {
    conn.execute(
        "INSERT INTO users (username, role, password_hash, enabled, demo, created_unix_ms) VALUES (?1, ?2, ?3, 1, ?4, ?5)",
        params![username, role.as_str(), hash, demo, now_unix_ms() as i64],
    )?;
    Ok(())
}

/// Finds a user by name.
pub fn find_user(conn: &Connection, username: &str) -> Result<Option<StoredUser>, StoreError> {
    let row = conn
        .query_row(
            "SELECT username, role, password_hash, enabled, demo FROM users WHERE username = ?1",
            [username],
            |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, bool>(3)?,
                    r.get::<_, bool>(4)?,
                ))
            },
        )
        .optional()?;
    row.map(|(username, role, password_hash, enabled, demo)| {
        let role = Role::parse(&role).ok_or_else(|| StoreError::Corrupt {
            what: format!("user {username}"),
            message: format!("role {role}"),
        })?;
        Ok(StoredUser {
            username,
            role,
            password_hash,
            enabled,
            demo,
        })
    })
    .transpose()
}

/// Every user.
pub fn list_users(conn: &Connection) -> Result<Vec<UserInfo>, StoreError> {
    let mut stmt = conn.prepare("SELECT username, role, enabled FROM users ORDER BY username")?;
    let rows = stmt.query_map([], |r| {
        Ok((
            r.get::<_, String>(0)?,
            r.get::<_, String>(1)?,
            r.get::<_, bool>(2)?,
        ))
    })?;
    let mut out = Vec::new();
    for row in rows {
        let (username, role, enabled) = row?;
        let role = Role::parse(&role).ok_or_else(|| StoreError::Corrupt {
            what: format!("user {username}"),
            message: role.clone(),
        })?;
        out.push(UserInfo {
            username,
            role,
            enabled,
        });
    }
    Ok(out)
}

/// Enables or disables a user; false when there is no such user.
pub fn set_user_enabled(
    conn: &Connection,
    username: &str,
    enabled: bool,
) -> Result<bool, StoreError> {
    Ok(conn.execute(
        "UPDATE users SET enabled = ?2 WHERE username = ?1",
        params![username, enabled],
    )? == 1)
}

/// Replaces the password hash of `username`, and with `enable` enables the account; false when
/// there is no such user.
pub fn set_user_password(
    conn: &Connection,
    username: &str,
    hash: &str,
    enable: bool,
) -> Result<bool, StoreError> {
    Ok(conn.execute(
        "UPDATE users SET password_hash = ?2, enabled = (enabled OR ?3) WHERE username = ?1",
        params![username, hash, enable],
    )? == 1)
}

/// The newest stored settings, if any change was ever stored.
pub fn latest_settings(conn: &Connection) -> Result<Option<Settings>, StoreError> {
    let text: Option<String> = conn
        .query_row(
            "SELECT new_json FROM settings_history ORDER BY id DESC LIMIT 1",
            [],
            |r| r.get(0),
        )
        .optional()?;
    text.map(|t| decode("settings", &t)).transpose()
}

/// Records a settings change.
pub fn insert_settings_change(
    conn: &Connection,
    username: &str,
    old: &Settings,
    new: &Settings,
) -> Result<i64, StoreError> {
    conn.execute(
        "INSERT INTO settings_history (at_unix_ms, username, old_json, new_json) VALUES (?1, ?2, ?3, ?4)",
        params![now_unix_ms() as i64, username, encode(old), encode(new)],
    )?;
    Ok(conn.last_insert_rowid())
}

/// The newest `limit` settings changes.
pub fn settings_history(conn: &Connection, limit: i64) -> Result<Vec<SettingsChange>, StoreError> {
    let mut stmt =
        conn.prepare("SELECT id, at_unix_ms, username, old_json, new_json FROM settings_history ORDER BY id DESC LIMIT ?1")?;
    let rows = stmt.query_map([limit], |r| {
        Ok((
            r.get::<_, i64>(0)?,
            r.get::<_, i64>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, String>(3)?,
            r.get::<_, String>(4)?,
        ))
    })?;
    let mut out = Vec::new();
    for row in rows {
        let (id, at, username, old, new) = row?;
        out.push(SettingsChange {
            id,
            at_unix_ms: at as u64,
            username,
            old: decode("settings", &old)?,
            new: decode("settings", &new)?,
        });
    }
    Ok(out)
}

/// Inserts a load; returns its id.
pub fn insert_load(conn: &Connection, spec: &LoadSpec) -> Result<u32, StoreError> {
    conn.execute(
        "INSERT INTO loads (name, spec_json, updated_unix_ms) VALUES (?1, ?2, ?3)",
        params![spec.name, encode(spec), now_unix_ms() as i64],
    )?;
    Ok(conn.last_insert_rowid() as u32)
}

/// Replaces a load; false when there is no such load.
pub fn update_load(conn: &Connection, id: u32, spec: &LoadSpec) -> Result<bool, StoreError> {
    Ok(conn.execute(
        "UPDATE loads SET name = ?2, spec_json = ?3, updated_unix_ms = ?4 WHERE id = ?1",
        params![id, spec.name, encode(spec), now_unix_ms() as i64],
    )? == 1)
}

/// Every load.
pub fn list_loads(conn: &Connection) -> Result<Vec<Load>, StoreError> {
    let mut stmt = conn.prepare("SELECT id, spec_json FROM loads ORDER BY id")?;
    let rows = stmt.query_map([], |r| Ok((r.get::<_, u32>(0)?, r.get::<_, String>(1)?)))?;
    let mut out = Vec::new();
    for row in rows {
        let (id, spec) = row?;
        out.push(Load {
            id,
            spec: decode(&format!("load {id}"), &spec)?,
        });
    }
    Ok(out)
}

/// Stores a calibration result with its raw samples; returns its id.
pub fn insert_calibration(
    conn: &Connection,
    result: &CalibrationResult,
    samples_json: &str,
) -> Result<i64, StoreError> {
    conn.execute(
        "INSERT INTO calibrations (at_unix_ms, stage, result_json, decision) VALUES (?1, ?2, ?3, 'pending')",
        params![result.at_unix_ms as i64, encode(&result.stage), encode(result)],
    )?;
    let id = conn.last_insert_rowid();
    conn.execute(
        "INSERT INTO calibration_samples (calibration_id, samples_json) VALUES (?1, ?2)",
        params![id, samples_json],
    )?;
    Ok(id)
}

/// Records the decision on a pending calibration; false when it is not pending.
pub fn decide_calibration(
    conn: &Connection,
    id: i64,
    decision: Decision,
    by: &str,
) -> Result<bool, StoreError> {
    let text = match decision {
        Decision::Accepted => "accepted",
        Decision::Rejected => "rejected",
        Decision::Pending => "pending",
    };
    Ok(conn.execute(
        "UPDATE calibrations SET decision = ?2, decided_by = ?3, decided_unix_ms = ?4 WHERE id = ?1 AND decision = 'pending'",
        params![id, text, by, now_unix_ms() as i64],
    )? == 1)
}

/// The newest `limit` calibrations, newest first, with their decisions.
pub fn calibration_history(
    conn: &Connection,
    limit: i64,
) -> Result<Vec<CalibrationResult>, StoreError> {
    let mut stmt = conn.prepare(
        "SELECT id, result_json, decision, decided_by FROM calibrations ORDER BY id DESC LIMIT ?1",
    )?;
    let rows = stmt.query_map([limit], |r| {
        Ok((
            r.get::<_, i64>(0)?,
            r.get::<_, String>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, Option<String>>(3)?,
        ))
    })?;
    let mut out = Vec::new();
    for row in rows {
        let (id, json, decision, decided_by) = row?;
        let mut result: CalibrationResult = decode(&format!("calibration {id}"), &json)?;
        result.id = id;
        result.decision = match decision.as_str() {
            "accepted" => Decision::Accepted,
            "rejected" => Decision::Rejected,
            _ => Decision::Pending,
        };
        result.decided_by = decided_by;
        out.push(result);
    }
    Ok(out)
}

/// The id of the newest accepted calibration.
pub fn latest_accepted_calibration(conn: &Connection) -> Result<Option<i64>, StoreError> {
    Ok(conn
        .query_row(
            "SELECT id FROM calibrations WHERE decision = 'accepted' ORDER BY id DESC LIMIT 1",
            [],
            |r| r.get(0),
        )
        .optional()?)
}

/// Opens an assembly record; returns its id.
pub fn insert_assembly(conn: &Connection, record: &AssemblyRecord) -> Result<i64, StoreError> {
    let open: Option<i64> = conn
        .query_row(
            "SELECT id FROM assembly WHERE finished_unix_ms IS NULL",
            [],
            |r| r.get(0),
        )
        .optional()?;
    if let Some(id) = open {
        return Err(StoreError::AssemblyOpen { id });
    }
    conn.execute(
        "INSERT INTO assembly (operator, structure_serial, part_number, part_serial, started_unix_ms, calibration_id, settings_json, software_version)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
        params![
            record.operator,
            record.structure_serial,
            record.part_number,
            record.part_serial,
            record.started_at_unix_ms as i64,
            record.calibration_id,
            encode(&record.settings),
            record.software_version
        ],
    )?;
    Ok(conn.last_insert_rowid())
}

/// Closes records left open by an earlier run (the server stopped while a session was open)
/// as aborted, each with an event and an audit row saying so; returns their ids.
pub fn close_interrupted_assemblies(tx: &Tx<'_>) -> Result<Vec<i64>, StoreError> {
    let ids: Vec<i64> = tx
        .prepare("SELECT id FROM assembly WHERE finished_unix_ms IS NULL")?
        .query_map([], |r| r.get(0))?
        .collect::<Result<_, _>>()?;
    for id in &ids {
        let text = "closed as aborted at start-up: the server stopped while the session was open";
        insert_assembly_event(tx, *id, "finish", text)?;
        let detail = serde_json::json!({ "id": id, "result": "aborted", "why": text });
        let head = audit::append_head(
            tx,
            &AuditEvent::system("assembly", "assembly_finish", detail.to_string()),
        )?;
        tx.execute(
            "UPDATE assembly SET finished_unix_ms = ?2, result = ?3, audit_seq = ?4, audit_hash = ?5 WHERE id = ?1",
            params![id, now_unix_ms() as i64, encode(&AssemblyResult::Aborted), head.seq, head.hash],
        )?;
    }
    Ok(ids)
}

/// Appends an event to an assembly record.
pub fn insert_assembly_event(
    conn: &Connection,
    id: i64,
    kind: &str,
    text: &str,
) -> Result<(), StoreError> {
    conn.execute(
        "INSERT INTO assembly_events (assembly_id, at_unix_ms, kind, text) VALUES (?1, ?2, ?3, ?4)",
        params![id, now_unix_ms() as i64, kind, text],
    )?;
    Ok(())
}

/// Puts calibration `calibration_id` in force for the open record `id` (one accepted while the
/// session is open), with an event saying so; false when the record is not open.
pub fn set_assembly_calibration(
    conn: &Connection,
    id: i64,
    calibration_id: i64,
    decided_by: &str,
) -> Result<bool, StoreError> {
    let changed = conn.execute(
        "UPDATE assembly SET calibration_id = ?2 WHERE id = ?1 AND finished_unix_ms IS NULL",
        params![id, calibration_id],
    )? == 1;
    if changed {
        let text =
            format!("calibration {calibration_id} accepted by {decided_by}, in force from here");
        insert_assembly_event(conn, id, "calibration", &text)?;
    }
    Ok(changed)
}

/// How an assembly session ended.
#[derive(Debug)]
pub struct AssemblyEnd<'a> {
    /// The outcome.
    pub result: AssemblyResult,
    /// The operator's remarks.
    pub remarks: &'a str,
    /// Peak external force and torque, N and N·m.
    pub peaks: (f64, f64),
    /// The unload curve.
    pub unload_curve: &'a [UnloadPoint],
    /// The audit trail's head after the finish event.
    pub audit_head: &'a AuditHead,
}

/// Closes an open record with its result, measurements and the audit head; false when not open.
pub fn finish_assembly(
    conn: &Connection,
    id: i64,
    end: &AssemblyEnd<'_>,
) -> Result<bool, StoreError> {
    Ok(conn.execute(
        "UPDATE assembly SET finished_unix_ms = ?2, result = ?3, remarks = ?4, peak_force_n = ?5, peak_torque_nm = ?6, unload_curve_json = ?7,
                audit_seq = ?8, audit_hash = ?9
         WHERE id = ?1 AND finished_unix_ms IS NULL",
        params![id, now_unix_ms() as i64, encode(&end.result), end.remarks, end.peaks.0, end.peaks.1, encode(&end.unload_curve),
                end.audit_head.seq, end.audit_head.hash],
    )? == 1)
}

/// One full record with its events.
pub fn get_assembly(conn: &Connection, id: i64) -> Result<Option<AssemblyRecord>, StoreError> {
    let row = conn
        .query_row(
            "SELECT operator, structure_serial, part_number, part_serial, started_unix_ms, finished_unix_ms, result, remarks,
                    calibration_id, settings_json, peak_force_n, peak_torque_nm, unload_curve_json, software_version,
                    audit_seq, audit_hash
             FROM assembly WHERE id = ?1",
            [id],
            |r| {
                Ok((
                    (r.get::<_, String>(0)?, r.get::<_, String>(1)?, r.get::<_, String>(2)?, r.get::<_, String>(3)?),
                    (r.get::<_, i64>(4)?, r.get::<_, Option<i64>>(5)?, r.get::<_, Option<String>>(6)?, r.get::<_, String>(7)?),
                    (r.get::<_, Option<i64>>(8)?, r.get::<_, String>(9)?, r.get::<_, f64>(10)?, r.get::<_, f64>(11)?),
                    (r.get::<_, String>(12)?, r.get::<_, String>(13)?),
                    (r.get::<_, Option<i64>>(14)?, r.get::<_, Option<String>>(15)?),
                ))
            },
        )
        .optional()?;
    let Some((
        (operator, structure_serial, part_number, part_serial),
        (started, finished, result, remarks),
        (calibration_id, settings, peak_force_n, peak_torque_nm),
        (curve, software_version),
        (audit_seq, audit_hash),
    )) = row
    else {
        return Ok(None);
    };
    let what = format!("assembly {id}");
    let mut stmt = conn.prepare(
        "SELECT at_unix_ms, kind, text FROM assembly_events WHERE assembly_id = ?1 ORDER BY id",
    )?;
    let events = stmt
        .query_map([id], |r| {
            Ok(AssemblyEvent {
                at_unix_ms: r.get::<_, i64>(0)? as u64,
                kind: r.get(1)?,
                text: r.get(2)?,
            })
        })?
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(AssemblyRecord {
        id,
        operator,
        structure_serial,
        part_number,
        part_serial,
        started_at_unix_ms: started as u64,
        finished_at_unix_ms: finished.map(|f| f as u64),
        result: result.map(|r| decode(&what, &r)).transpose()?,
        remarks,
        calibration_id,
        settings_checksum: decode::<featherlift_protocol::settings::Settings>(&what, &settings)?
            .checksum(),
        settings: decode(&what, &settings)?,
        peak_force_n,
        peak_torque_nm,
        unload_curve: decode(&what, &curve)?,
        events,
        software_version,
        audit_head: audit_seq
            .zip(audit_hash)
            .map(|(seq, hash)| AuditHead { seq, hash }),
    }))
}

/// The newest `limit` records, newest first.
pub fn list_assemblies(conn: &Connection, limit: i64) -> Result<Vec<AssemblySummary>, StoreError> {
    let mut stmt = conn.prepare(
        "SELECT id, operator, structure_serial, part_number, part_serial, started_unix_ms, result FROM assembly ORDER BY id DESC LIMIT ?1",
    )?;
    let rows = stmt.query_map([limit], |r| {
        Ok((
            r.get::<_, i64>(0)?,
            r.get::<_, String>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, String>(3)?,
            r.get::<_, String>(4)?,
            r.get::<_, i64>(5)?,
            r.get::<_, Option<String>>(6)?,
        ))
    })?;
    let mut out = Vec::new();
    for row in rows {
        let (id, operator, structure_serial, part_number, part_serial, started, result) = row?;
        out.push(AssemblySummary {
            id,
            operator,
            structure_serial,
            part_number,
            part_serial,
            started_at_unix_ms: started as u64,
            result: result
                .map(|r| decode(&format!("assembly {id}"), &r))
                .transpose()?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::audit_key::AuditKey;

    fn record() -> AssemblyRecord {
        AssemblyRecord {
            id: 0,
            operator: "operator".into(),
            structure_serial: "SAT-1".into(),
            part_number: "PNL".into(),
            part_serial: "SN-1".into(),
            started_at_unix_ms: 1,
            finished_at_unix_ms: None,
            result: None,
            remarks: String::new(),
            calibration_id: Some(1),
            settings: crate::api::library::wire_settings(&featherlift_core::Thresholds::default()),
            settings_checksum: String::new(),
            peak_force_n: 0.0,
            peak_torque_nm: 0.0,
            unload_curve: Vec::new(),
            events: Vec::new(),
            software_version: "test".into(),
            audit_head: None,
        }
    }

    fn keyed_tx<'c>(conn: &'c mut Connection, key: &'c AuditKey) -> Tx<'c> {
        crate::store::schema::migrate(conn, std::path::Path::new(":memory:")).expect("schema");
        Tx::new(conn, key).expect("a transaction")
    }

    #[test]
    fn a_calibration_accepted_in_an_open_session_is_in_force_for_its_record_and_logged() {
        let mut conn = Connection::open_in_memory().expect("in-memory store");
        let key = AuditKey::for_tests();
        let conn = keyed_tx(&mut conn, &key);
        let id = insert_assembly(&conn, &record()).expect("insert");
        assert!(set_assembly_calibration(&conn, id, 2, "engineer").expect("update"));
        let stored = get_assembly(&conn, id).expect("read").expect("present");
        assert_eq!(stored.calibration_id, Some(2));
        let last = stored.events.last().expect("an event");
        assert_eq!(last.kind, "calibration");
        assert!(
            last.text.contains("calibration 2 accepted by engineer"),
            "{}",
            last.text
        );
        // A finished record keeps the calibration it finished with.
        let head = AuditHead {
            seq: 7,
            hash: "ab".repeat(32),
        };
        let end = AssemblyEnd {
            result: AssemblyResult::Completed,
            remarks: "",
            peaks: (0.0, 0.0),
            unload_curve: &[],
            audit_head: &head,
        };
        assert!(finish_assembly(&conn, id, &end).expect("finish"));
        assert!(!set_assembly_calibration(&conn, id, 3, "engineer").expect("no-op"));
        let stored = get_assembly(&conn, id).expect("read").expect("present");
        assert_eq!(stored.calibration_id, Some(2));
        assert_eq!(
            stored.audit_head,
            Some(head),
            "the record keeps the audit head"
        );
    }

    #[test]
    fn one_assembly_is_open_at_a_time_and_interrupted_ones_are_closed() {
        let mut conn = Connection::open_in_memory().expect("in-memory store");
        let key = AuditKey::for_tests();
        let conn = keyed_tx(&mut conn, &key);
        let id = insert_assembly(&conn, &record()).expect("insert");
        assert!(matches!(
            insert_assembly(&conn, &record()),
            Err(StoreError::AssemblyOpen { id: open }) if open == id
        ));
        let raw = conn.execute(
            "INSERT INTO assembly (operator, structure_serial, part_number, part_serial, started_unix_ms, settings_json, software_version)
             VALUES ('x', 's', 'p', 'q', 0, '{}', 'v')",
            [],
        );
        assert!(
            raw.is_err(),
            "the unique index refuses a second open record"
        );
        assert_eq!(
            close_interrupted_assemblies(&conn).expect("close"),
            vec![id]
        );
        let closed = get_assembly(&conn, id).expect("read").expect("present");
        assert_eq!(closed.result, Some(AssemblyResult::Aborted));
        assert_eq!(
            closed.audit_head,
            audit::head(&conn).expect("the head"),
            "closed with the audit row saying so as its head"
        );
        assert!(insert_assembly(&conn, &record()).is_ok());
    }
}
