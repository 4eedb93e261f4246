//! The store's health: failed after a write the database refused (read-only medium, full disk)
//! or a full queue, and healthy again only when the writer's probe proves the database takes
//! writes once more.
//!
//! ```text
//!   failed write / full queue ─▶ Health::fail(cause)      (the server refuses new motion and
//!                                                           latches a sequence in progress)
//!   writer idle ≥ PROBE_INTERVAL, or a job while failed and the last probe that long ago
//!     ─▶ probe: BEGIN; probe row; [failed: audit row `store_recovered`]; COMMIT
//!        ok + failed ─▶ Health::recover (only the failure it audited)   error ─▶ Health::fail
//! ```
//! Recovery only lifts the fail-closed refusal: a protective stop latched meanwhile stays
//! latched until the lease holder resets it and re-arms (HG-7), nothing resumes by itself.

use super::audit::{self, AuditEvent};
use super::audit_key::AuditKey;
use super::{StoreError, Tx, now_unix_ms};
use featherlift_protocol::AuditHead;
use rusqlite::Connection;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

/// What made the store fail.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// The error, as text.
    pub cause: String,
    /// When it was first seen, ms since the Unix epoch.
    pub at_unix_ms: u64,
    /// When it was first seen, on the monotonic clock.
    at: Instant,
}

/// Healthy, or failed with the first failure's cause.
#[derive(Debug)]
pub struct Health {
    healthy: AtomicBool,
    failure: Mutex<Option<Failure>>,
}

impl Health {
    /// A healthy store.
    pub fn new() -> Self {
        Self {
            healthy: AtomicBool::new(true),
            failure: Mutex::new(None),
        }
    }

    /// True unless a failure is pending.
    pub fn is_healthy(&self) -> bool {
        self.healthy.load(Ordering::Relaxed)
    }

    /// The pending failure, if any.
    pub fn failure(&self) -> Option<Failure> {
        self.slot().clone()
    }

    fn slot(&self) -> std::sync::MutexGuard<'_, Option<Failure>> {
        self.failure.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Marks the store failed; true when it was healthy until now (the first failure is kept).
    pub fn fail(&self, cause: impl Into<String>) -> bool {
        let mut slot = self.slot();
        self.healthy.store(false, Ordering::Relaxed);
        if slot.is_some() {
            return false;
        }
        *slot = Some(Failure {
            cause: cause.into(),
            at_unix_ms: now_unix_ms(),
            at: Instant::now(),
        });
        true
    }

    /// Healthy again, if `failure` is still the pending one (a newer failure stays).
    fn recover(&self, failure: &Failure) -> bool {
        let mut slot = self.slot();
        if slot.as_ref() != Some(failure) {
            return false;
        }
        *slot = None;
        self.healthy.store(true, Ordering::Relaxed);
        true
    }
}

impl Default for Health {
    fn default() -> Self {
        Self::new()
    }
}

fn recovered_event(f: &Failure) -> AuditEvent {
    let detail = serde_json::json!({
        "cause": f.cause,
        "failed_at_unix_ms": f.at_unix_ms,
        "failed_for_ms": f.at.elapsed().as_millis() as u64,
        "motion": "a protective stop latched meanwhile stays latched: reset and re-arm",
    });
    AuditEvent::system("system", "store_recovered", detail.to_string())
}

/// Commits the probe row. While failed, the same transaction appends the `store_recovered`
/// audit row, and once it committed the store is healthy again. A failure marks the store
/// failed (logged once). Returns the audit head it appended, if any.
pub(super) fn probe(conn: &mut Connection, key: &AuditKey, health: &Health) -> Option<AuditHead> {
    let failed = health.failure();
    let result = (|| -> Result<Option<AuditHead>, StoreError> {
        let tx = Tx::new(conn, key)?;
        tx.execute(
            "INSERT OR REPLACE INTO store_probe (id, at_unix_ms) VALUES (1, ?1)",
            [now_unix_ms() as i64],
        )?;
        if let Some(f) = &failed {
            audit::append(&tx, &recovered_event(f))?;
        }
        tx.commit()
    })();
    let head = result.as_ref().ok().cloned().flatten();
    match (result, failed) {
        (Err(e), _) => {
            if health.fail(format!("probe: {e}")) {
                tracing::error!(error = %e, "the store stopped taking writes (probe failed): fail closed");
            }
        }
        (Ok(_), Some(f)) => {
            if health.recover(&f) {
                tracing::warn!(
                    cause = %f.cause,
                    "the store takes writes again (audited); latched stops stay latched"
                );
            }
        }
        (Ok(_), None) => {}
    }
    head
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_failure_is_kept_and_only_it_is_recovered() {
        let h = Health::new();
        assert!(h.is_healthy() && h.failure().is_none());
        assert!(h.fail("disk full"));
        assert!(!h.fail("again"), "already failed");
        let first = h.failure().unwrap();
        assert_eq!(first.cause, "disk full");
        assert!(!h.is_healthy());
        let other = Failure {
            cause: "other".into(),
            ..first.clone()
        };
        assert!(!h.recover(&other), "not the pending failure");
        assert!(!h.is_healthy());
        assert!(h.recover(&first));
        assert!(h.is_healthy() && h.failure().is_none());
    }
}
