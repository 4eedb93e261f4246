//! kill -9 during writes: every acknowledged record survives, and the restarted store passes
//! its integrity check and the audit-chain verification.
//!
//! The writer is a child process: this same test binary, running the ignored `crash_child`
//! helper, which writes assembly records through the real `Store` and prints `ACK <n> <id> <seq>`
//! after each acknowledged (committed) write.

use featherlift::store::audit::AuditEvent;
use featherlift::store::audit_key::default_path;
use featherlift::store::{Store, check_file, records};
use featherlift_protocol::assembly::AssemblyRecord;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHILD_ENV: &str = "FEATHERLIFT_CRASH_CHILD_DB";

fn record(n: u64) -> AssemblyRecord {
    AssemblyRecord {
        id: 0,
        operator: "operator".into(),
        structure_serial: "SAT-1".into(),
        part_number: "PNL".into(),
        part_serial: format!("SN-{n}"),
        started_at_unix_ms: 0,
        finished_at_unix_ms: None,
        result: None,
        remarks: String::new(),
        calibration_id: None,
        settings: featherlift::api::library::wire_settings(&featherlift_core::Thresholds::default()),
        settings_checksum: String::new(),
        peak_force_n: 0.0,
        peak_torque_nm: 0.0,
        unload_curve: Vec::new(),
        events: Vec::new(),
        software_version: "test".into(),
        audit_head: None,
    }
}

#[tokio::test]
#[ignore = "helper: the child process of acknowledged_records_survive_kill_9"]
async fn crash_child() {
    let path = std::env::var(CHILD_ENV).expect("run by the parent test");
    let path = std::path::Path::new(&path);
    let store = Store::open(path, &default_path(path), 64).unwrap();
    let mut out = std::io::stdout().lock();
    for n in 0.. {
        let (id, seq) = store
            .write(move |tx| {
                let id = records::insert_assembly(tx, &record(n))?;
                records::insert_assembly_event(tx, id, "step", &format!("step of {n}"))?;
                let head = featherlift::store::audit::append_head(
                    tx,
                    &AuditEvent::system("assembly", "assembly_finish", format!("{{\"n\":{n}}}")),
                )?;
                // One session is open at a time: each is finished before the next opens.
                let end = records::AssemblyEnd {
                    result: featherlift_protocol::assembly::AssemblyResult::Completed,
                    remarks: "",
                    peaks: (0.0, 0.0),
                    unload_curve: &[],
                    audit_head: &head,
                };
                records::finish_assembly(tx, id, &end)?;
                let seq = head.seq;
                Ok((id, seq))
            })
            .await
            .unwrap();
        writeln!(out, "ACK {n} {id} {seq}").unwrap();
        out.flush().unwrap();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn acknowledged_records_survive_kill_9() {
    let dir = crate::common::temp_dir("crash");
    let db = dir.join("crash.db");
    // The helper's test name is its module path inside this test binary (the crate's own name
    // is not part of it).
    let (_, module) = module_path!().split_once("::").unwrap();
    let helper = format!("{module}::crash_child");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            helper.as_str(),
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &db)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut acks = Vec::new();
        let start = Instant::now();
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let parts: Vec<&str> = line.split_whitespace().collect();
            if parts.len() == 4 && parts[0] == "ACK" {
                acks.push((
                    parts[1].parse::<u64>().unwrap(),
                    parts[2].parse::<i64>().unwrap(),
                    parts[3].parse::<i64>().unwrap(),
                ));
            }
            if acks.len() >= 150 || start.elapsed() > Duration::from_secs(20) {
                break;
            }
        }
        acks
    });
    let acks = reader.join().unwrap();
    child.kill().unwrap(); // SIGKILL, mid-write: the child never stops writing by itself
    child.wait().unwrap();
    assert!(
        acks.len() >= 20,
        "the child acknowledged only {} writes",
        acks.len()
    );
    check_file(&db, &default_path(&db)).expect("integrity check and audit chain after kill -9");
    let store = Store::open(&db, &default_path(&db), 8).expect("the store reopens after kill -9");
    let rows = store
        .read(|c| records::list_assemblies(c, 1_000_000))
        .await
        .unwrap();
    let audit = store
        .read(|c| featherlift::store::audit::recent(c, 1_000_000))
        .await
        .unwrap();
    for (n, id, seq) in &acks {
        let row = rows
            .iter()
            .find(|r| r.id == *id)
            .unwrap_or_else(|| panic!("acknowledged record {id} (n = {n}) lost"));
        assert_eq!(row.part_serial, format!("SN-{n}"));
        assert!(
            audit
                .iter()
                .any(|a| a.seq == *seq && a.detail == format!("{{\"n\":{n}}}")),
            "audit row {seq} lost"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
