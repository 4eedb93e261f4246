//! The schema and its migrations, numbered by `PRAGMA user_version` (the number of migrations
//! applied). A database whose version is beyond the migrations this build knows was written by
//! a newer build: it is refused before anything touches it.
//!
//! Append-only tables (audit, assembly events, calibration samples) refuse UPDATE and DELETE by
//! trigger; an assembly record can only be changed while it is open (its finish is one update).
//! `store_probe` holds one row that the writer rewrites when idle, to find out that the database
//! stopped taking writes before a command needs it.

use super::StoreError;
use rusqlite::Connection;
use std::path::Path;

const MIGRATIONS: &[&str] = &[
    r#"
CREATE TABLE users (
    id INTEGER PRIMARY KEY,
    username TEXT NOT NULL UNIQUE,
    role TEXT NOT NULL CHECK (role IN ('operator', 'supervisor', 'engineer')),
    password_hash TEXT NOT NULL,
    enabled INTEGER NOT NULL DEFAULT 1,
    demo INTEGER NOT NULL DEFAULT 0,
    created_unix_ms INTEGER NOT NULL
);
CREATE TABLE settings_history (
    id INTEGER PRIMARY KEY,
    at_unix_ms INTEGER NOT NULL,
    username TEXT NOT NULL,
    old_json TEXT NOT NULL,
    new_json TEXT NOT NULL
);
CREATE TABLE loads (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    spec_json TEXT NOT NULL,
    updated_unix_ms INTEGER NOT NULL
);
CREATE TABLE calibrations (
    id INTEGER PRIMARY KEY,
    at_unix_ms INTEGER NOT NULL,
    stage TEXT NOT NULL,
    result_json TEXT NOT NULL,
    decision TEXT NOT NULL DEFAULT 'pending',
    decided_by TEXT,
    decided_unix_ms INTEGER
);
CREATE TABLE calibration_samples (
    calibration_id INTEGER NOT NULL REFERENCES calibrations(id),
    samples_json TEXT NOT NULL
);
CREATE TABLE audit (
    seq INTEGER PRIMARY KEY,
    at_unix_ms INTEGER NOT NULL,
    username TEXT NOT NULL,
    role TEXT NOT NULL,
    source TEXT NOT NULL,
    category TEXT NOT NULL,
    event TEXT NOT NULL,
    result TEXT NOT NULL,
    detail TEXT NOT NULL,
    prev_hash TEXT NOT NULL,
    hash TEXT NOT NULL
);
CREATE TABLE assembly (
    id INTEGER PRIMARY KEY,
    operator TEXT NOT NULL,
    structure_serial TEXT NOT NULL,
    part_number TEXT NOT NULL,
    part_serial TEXT NOT NULL,
    started_unix_ms INTEGER NOT NULL,
    finished_unix_ms INTEGER,
    result TEXT,
    remarks TEXT NOT NULL DEFAULT '',
    calibration_id INTEGER,
    settings_json TEXT NOT NULL,
    peak_force_n REAL NOT NULL DEFAULT 0,
    peak_torque_nm REAL NOT NULL DEFAULT 0,
    unload_curve_json TEXT NOT NULL DEFAULT '[]',
    software_version TEXT NOT NULL
);
CREATE TABLE assembly_events (
    id INTEGER PRIMARY KEY,
    assembly_id INTEGER NOT NULL REFERENCES assembly(id),
    at_unix_ms INTEGER NOT NULL,
    kind TEXT NOT NULL,
    text TEXT NOT NULL
);
CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;
CREATE TRIGGER audit_no_delete BEFORE DELETE ON audit BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;
CREATE TRIGGER events_no_update BEFORE UPDATE ON assembly_events BEGIN SELECT RAISE(ABORT, 'assembly events are append-only'); END;
CREATE TRIGGER events_no_delete BEFORE DELETE ON assembly_events BEGIN SELECT RAISE(ABORT, 'assembly events are append-only'); END;
CREATE TRIGGER assembly_no_delete BEFORE DELETE ON assembly BEGIN SELECT RAISE(ABORT, 'assembly records are append-only'); END;
CREATE TRIGGER assembly_closed BEFORE UPDATE ON assembly WHEN OLD.finished_unix_ms IS NOT NULL
    BEGIN SELECT RAISE(ABORT, 'a finished assembly record cannot change'); END;
CREATE TRIGGER samples_no_change BEFORE UPDATE ON calibration_samples BEGIN SELECT RAISE(ABORT, 'raw samples are append-only'); END;
"#,
    r#"
CREATE TABLE store_probe (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    at_unix_ms INTEGER NOT NULL
);
"#,
    r#"
UPDATE assembly SET finished_unix_ms = started_unix_ms, result = '"aborted"',
    remarks = remarks || '(closed by the store: left open when the server stopped)'
    WHERE finished_unix_ms IS NULL;
CREATE UNIQUE INDEX assembly_one_open ON assembly ((finished_unix_ms IS NULL)) WHERE finished_unix_ms IS NULL;
"#,
    r#"
ALTER TABLE audit ADD COLUMN mac TEXT NOT NULL DEFAULT 'sha256';
ALTER TABLE assembly ADD COLUMN audit_seq INTEGER;
ALTER TABLE assembly ADD COLUMN audit_hash TEXT;
"#,
];

/// The newest schema version this build knows (the number of migrations).
pub fn known_version() -> i64 {
    MIGRATIONS.len() as i64
}

/// The schema version of the database at `path` (`PRAGMA user_version`, a read); refuses one
/// newer than [`known_version`].
pub fn check_version(conn: &Connection, path: &Path) -> Result<i64, StoreError> {
    let found: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0))?;
    let known = known_version();
    if found > known {
        return Err(StoreError::NewerSchema {
            path: path.to_owned(),
            found,
            known,
        });
    }
    Ok(found)
}

/// Brings the schema to the newest version, one transaction per migration; refuses a database
/// newer than this build ([`check_version`]) without changing it.
pub fn migrate(conn: &mut Connection, path: &Path) -> Result<(), StoreError> {
    let version = check_version(conn, path)?;
    for (index, sql) in MIGRATIONS.iter().enumerate().skip(version.max(0) as usize) {
        let tx = conn.transaction()?;
        tx.execute_batch(sql)?;
        tx.pragma_update(None, "user_version", (index + 1) as i64)?;
        tx.commit()?;
        tracing::info!(version = index + 1, "store schema migrated");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    fn temp_db(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("featherlift-schema-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("featherlift.db")
    }

    #[test]
    fn a_database_newer_than_the_build_is_refused_and_left_unchanged() {
        let path = temp_db("newer");
        {
            let mut conn = Connection::open(&path).unwrap();
            conn.pragma_update(None, "journal_mode", "WAL").unwrap();
            migrate(&mut conn, &path).unwrap();
            conn.pragma_update(None, "user_version", known_version() + 1)
                .unwrap();
        }
        let before = std::fs::read(&path).unwrap();
        let key = crate::store::audit_key::default_path(&path);
        let err = Store::open(&path, &key, 8).unwrap_err();
        let StoreError::NewerSchema { found, known, .. } = &err else {
            panic!("not NewerSchema: {err}");
        };
        assert_eq!((*found, *known), (known_version() + 1, known_version()));
        let text = err.to_string();
        assert!(
            text.contains(&format!("schema version {}", known_version() + 1))
                && text.contains(&format!("newer than version {}", known_version()))
                && text.contains(&path.display().to_string()),
            "{text}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), before, "the file changed");
        let conn = Connection::open(&path).unwrap();
        let version: i64 = conn
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .unwrap();
        assert_eq!(version, known_version() + 1);
    }

    #[test]
    fn a_database_of_this_build_or_older_opens() {
        let path = temp_db("older");
        {
            let mut conn = Connection::open(&path).unwrap();
            migrate(&mut conn, &path).unwrap();
            conn.pragma_update(None, "user_version", known_version() - 1)
                .unwrap();
        }
        let conn = Connection::open(&path).unwrap();
        assert_eq!(
            check_version(&conn, &path).unwrap(),
            known_version() - 1,
            "an older database is migrated, not refused"
        );
    }
}
