//! The keyed audit trail: its head on `/api/health` and in every finished assembly record, a
//! trail cut back after a record refused at start, a rewritten trail refused without the key,
//! and a keyed trail without its key file refused.

use featherlift::store::check_file;
use serde_json::{Value, json};
use std::path::Path;

async fn call(
    state: &featherlift::state::AppState,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<Value>,
) -> Value {
    let reply = crate::common::router_call(state, method, path, token, None, body).await;
    assert!(reply.status.is_success(), "{method} {path}: {}", reply.body);
    reply.body
}

fn head_of(v: &Value) -> (i64, String) {
    (
        v["seq"].as_i64().expect("seq"),
        v["hash"].as_str().expect("hash").to_owned(),
    )
}

/// Starts a server on `dir`'s store, opens and finishes one assembly session; returns the head
/// `/api/health` showed before the finish, the record's head, and the head after shutdown.
async fn one_session(dir: &Path) -> ((i64, String), (i64, String)) {
    let running = featherlift::start(crate::common::config(dir, &[]))
        .await
        .unwrap();
    let state = running.state.clone();
    let before = head_of(&call(&state, "GET", "/api/health", None, None).await["audit_head"]);
    let login = call(
        &state,
        "POST",
        "/api/session",
        None,
        Some(json!({"username": "operator", "password": "operator-demo"})),
    )
    .await;
    let token = login["token"].as_str().unwrap().to_owned();
    let after_login = head_of(&call(&state, "GET", "/api/health", None, None).await["audit_head"]);
    assert!(
        after_login.0 > before.0 && after_login.1 != before.1,
        "the head moves with every audited event: {before:?} then {after_login:?}"
    );
    let start = json!({"structure_serial": "SAT-1", "part_number": "PNL", "part_serial": "SN-1"});
    let id = call(
        &state,
        "POST",
        "/api/assembly/start",
        Some(&token),
        Some(start),
    )
    .await["id"]
        .as_i64()
        .unwrap();
    let finish = json!({"result": "completed", "remarks": ""});
    let ack = call(
        &state,
        "POST",
        &format!("/api/assembly/{id}/finish"),
        Some(&token),
        Some(finish),
    )
    .await;
    let health = call(&state, "GET", "/api/health", None, None).await;
    let record = call(
        &state,
        "GET",
        &format!("/api/assembly/{id}"),
        Some(&token),
        None,
    )
    .await;
    let in_record = head_of(&record["audit_head"]);
    assert_eq!(
        in_record.0,
        ack["audit_seq"].as_i64().unwrap(),
        "the record names its own finish event"
    );
    assert_eq!(
        in_record,
        head_of(&health["audit_head"]),
        "right after the finish, health and the record show the same head"
    );
    assert_eq!(in_record.1.len(), 64);
    running.shutdown().await;
    (after_login, in_record)
}

fn sql(db: &Path, batch: &str) {
    rusqlite::Connection::open(db)
        .unwrap()
        .execute_batch(batch)
        .unwrap();
}

/// What the store holds: its schema version and every row of the audit trail and the assembly
/// records (the file's bytes change when SQLite folds its write-ahead log in, the content not).
fn contents(db: &Path) -> (i64, Vec<String>) {
    let conn = rusqlite::Connection::open(db).unwrap();
    let version = conn
        .pragma_query_value(None, "user_version", |r| r.get(0))
        .unwrap();
    let mut rows = Vec::new();
    for sql in [
        "SELECT seq || '|' || at_unix_ms || '|' || event || '|' || detail || '|' || hash FROM audit ORDER BY seq",
        "SELECT id || '|' || COALESCE(finished_unix_ms, '') || '|' || COALESCE(audit_hash, '') FROM assembly ORDER BY id",
    ] {
        let mut stmt = conn.prepare(sql).unwrap();
        let found = stmt.query_map([], |r| r.get::<_, String>(0)).unwrap();
        rows.extend(found.map(Result::unwrap));
    }
    (version, rows)
}

fn start_error(dir: &Path) -> String {
    let runtime = tokio::runtime::Handle::current();
    let config = crate::common::config(dir, &[]);
    match tokio::task::block_in_place(|| runtime.block_on(featherlift::start(config))) {
        Ok(_) => panic!("the start was not refused"),
        Err(e) => e.to_string(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_head_is_exported_and_a_trail_cut_back_after_a_record_is_refused() {
    let dir = crate::common::temp_dir("audit-head");
    let db = dir.join("featherlift.db");
    let key = dir.join("featherlift.db.audit-key");
    let (seen_on_health, in_record) = one_session(&dir).await;
    let on_disk = check_file(&db, &key).unwrap().expect("a head");
    assert!(on_disk.seq >= in_record.0, "{on_disk:?} vs {in_record:?}");

    // Cut the trail back to just before the record's finish event: what is left is a chain that
    // verifies, but it no longer holds the row the record names, and the start is refused.
    sql(
        &db,
        &format!(
            "DROP TRIGGER audit_no_delete; DELETE FROM audit WHERE seq >= {};",
            in_record.0
        ),
    );
    let err = start_error(&dir);
    assert!(
        err.contains(&format!("names audit row {}", in_record.0))
            && err.contains(&in_record.1)
            && err.contains("removed from its end"),
        "{err}"
    );
    // A head seen on /api/health earlier is still held by the shortened trail; one taken after
    // the cut is not: a copy kept elsewhere shows how far the trail was cut.
    let conn = rusqlite::Connection::open(&db).unwrap();
    let held = |(seq, hash): &(i64, String)| {
        featherlift::store::audit::holds(
            &conn,
            &featherlift_protocol::AuditHead {
                seq: *seq,
                hash: hash.clone(),
            },
        )
        .unwrap()
    };
    assert!(held(&seen_on_health) && !held(&in_record));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trail_rewritten_without_its_key_or_missing_its_key_is_refused() {
    let dir = crate::common::temp_dir("audit-key");
    let db = dir.join("featherlift.db");
    let key = dir.join("featherlift.db.audit-key");
    one_session(&dir).await;
    let mode =
        std::os::unix::fs::PermissionsExt::mode(&std::fs::metadata(&key).unwrap().permissions());
    assert_eq!(mode & 0o777, 0o600, "the key file is the owner's only");

    // Another key: the trail does not verify, and nothing is changed.
    let original = std::fs::read_to_string(&key).unwrap();
    std::fs::write(&key, format!("{}\n", "5a".repeat(32))).unwrap();
    let before = contents(&db);
    let err = start_error(&dir);
    assert!(
        err.contains("sequence 1") && err.contains("not the trail's audit key"),
        "{err}"
    );
    assert_eq!(contents(&db), before, "the database changed");

    // The right key again, but a row edited in place (the append-only trigger dropped first).
    std::fs::write(&key, &original).unwrap();
    sql(
        &db,
        "DROP TRIGGER audit_no_update; UPDATE audit SET detail = '{}' WHERE seq = 2;",
    );
    let err = start_error(&dir);
    assert!(
        err.contains("sequence 2") && err.contains("row MAC does not match"),
        "{err}"
    );

    // No key file at all: a keyed trail is never given a new key.
    std::fs::remove_file(&key).unwrap();
    let err = start_error(&dir);
    assert!(
        err.contains("is keyed and its key file") && err.contains("is missing"),
        "{err}"
    );
    assert!(!key.exists(), "no new key was made for a keyed trail");
}
