//! The embedded SQLite store: users, settings history, loads, calibrations with their raw
//! samples, the keyed, chained audit trail and the assembly records.
//!
//! ```text
//!   handlers ──Store::write(job)──▶ bounded queue ──▶ writer thread (the only writer):
//!                                                      BEGIN; job; COMMIT (synchronous=FULL)
//!            ◀──── oneshot: the job's result, sent only after COMMIT returned ───┘
//!   handlers ──Store::read(job)──▶ blocking pool, reader connection (WAL: never waits for writes)
//! ```
//! A full queue is an integrity failure: the write is refused (and so is what it was for), the
//! store reports unhealthy, nothing is ever dropped silently. A failed write (the database turned
//! read-only, the disk is full) also marks the store unhealthy: the server then refuses new
//! motion and stops motion in progress (fail closed). When no job came for [`PROBE_INTERVAL`]
//! (and, while unhealthy, at least that often anyway), the writer commits a probe row, so a
//! database that stopped taking writes is noticed even while nothing needs recording, and one
//! that takes writes again is healthy again without a restart, audited (`store_recovered`; see
//! [`health`]: latched stops stay latched until reset and re-arm). The cell thread never
//! touches the store. At open: a database newer than this build is refused untouched
//! ([`StoreError::NewerSchema`]), then WAL, synchronous=FULL, foreign keys, busy timeout,
//! `PRAGMA integrity_check`, migrations, and a verification of the whole audit chain under its
//! key ([`audit_key`]).

pub mod audit;
pub mod audit_key;
pub mod health;
pub mod records;
mod schema;

use audit_key::AuditKey;
use featherlift_protocol::AuditHead;
use health::Health;
use rusqlite::{Connection, OpenFlags, Transaction};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::oneshot;

/// The writer commits a probe row when it had no job for this long.
pub const PROBE_INTERVAL: Duration = Duration::from_millis(500);

/// Why the store could not do something.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite refused.
    #[error("database error: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// `PRAGMA integrity_check` did not say ok.
    #[error("database {path} failed its integrity check: {report}")]
    Integrity {
        /// The file.
        path: PathBuf,
        /// SQLite's report.
        report: String,
    },
    /// The audit chain does not verify.
    #[error("the audit trail's hash chain is broken at sequence {seq}: {reason}")]
    AuditChain {
        /// The first bad row.
        seq: i64,
        /// What did not match.
        reason: String,
    },
    /// The database file could not be created or restricted to its owner.
    #[error("database file {path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The database was written by a newer build: its schema version is beyond the newest this
    /// build knows. Refused at open, before anything touches the file.
    #[error(
        "database {path} has schema version {found}, newer than version {known}, the newest this \
         build knows: refusing to open it, nothing was changed; run the build that wrote it, or \
         point store.path at a database of version {known} or older"
    )]
    NewerSchema {
        /// The file.
        path: PathBuf,
        /// Its `PRAGMA user_version`.
        found: i64,
        /// The newest version this build migrates to.
        known: i64,
    },
    /// An assembly session is open already (one at a time, enforced in the store).
    #[error("assembly session {id} is open; finish it first")]
    AssemblyOpen {
        /// The open record.
        id: i64,
    },
    /// The writer's queue is full (an integrity failure: nothing was written).
    #[error("the store's write queue is full ({capacity} jobs); the write was refused")]
    QueueFull {
        /// The queue's capacity.
        capacity: usize,
    },
    /// The writer thread has stopped.
    #[error("the store's writer has stopped")]
    WriterGone,
    /// A stored JSON column did not decode.
    #[error("stored record {what} does not decode: {message}")]
    Corrupt {
        /// Which record.
        what: String,
        /// The decoder's message.
        message: String,
    },
    /// The trail holds keyed rows and its key file is missing.
    #[error(
        "the audit trail of {db} is keyed and its key file {key} is missing: the trail cannot be \
         verified; restore the key file (store.audit_key_path), nothing was changed"
    )]
    AuditKeyMissing {
        /// The database.
        db: PathBuf,
        /// Where its key was looked for.
        key: PathBuf,
    },
}

/// One write transaction with the audit key: derefs to the SQLite transaction, and
/// [`audit::append`] keys its rows with it and notes the new head, published on commit.
#[allow(missing_debug_implementations)]
pub struct Tx<'c> {
    tx: Transaction<'c>,
    key: &'c AuditKey,
    head: RefCell<Option<AuditHead>>,
}

impl<'c> std::ops::Deref for Tx<'c> {
    type Target = Transaction<'c>;
    fn deref(&self) -> &Transaction<'c> {
        &self.tx
    }
}

impl<'c> Tx<'c> {
    /// A transaction on `conn`, keyed with `key`.
    pub fn new(conn: &'c mut Connection, key: &'c AuditKey) -> Result<Self, StoreError> {
        Ok(Tx {
            tx: conn.transaction()?,
            key,
            head: RefCell::new(None),
        })
    }

    /// The audit key.
    pub fn key(&self) -> &AuditKey {
        self.key
    }

    /// Notes the audit row just appended as the head.
    pub fn appended(&self, head: AuditHead) {
        *self.head.borrow_mut() = Some(head);
    }

    /// Commits; returns the head this transaction appended, if any.
    pub fn commit(self) -> Result<Option<AuditHead>, StoreError> {
        let head = self.head.into_inner();
        self.tx.commit()?;
        Ok(head)
    }
}

/// What the writer thread owns beside its connection.
struct Writer {
    key: AuditKey,
    head: Arc<Mutex<Option<AuditHead>>>,
}

type Job = Box<dyn FnOnce(&mut Connection, &Writer) + Send>;

/// The handle on the store. Cheap to clone.
#[derive(Clone)]
pub struct Store {
    jobs: SyncSender<Job>,
    reader: Arc<Mutex<Connection>>,
    capacity: usize,
    health: Arc<Health>,
    writes: Arc<AtomicU64>,
    refused: Arc<AtomicU64>,
    head: Arc<Mutex<Option<AuditHead>>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store")
            .field("capacity", &self.capacity)
            .field("healthy", &self.is_healthy())
            .finish()
    }
}

/// The key of the trail in `conn`: read from `key_path`, or created there when the trail holds
/// no keyed row yet.
fn audit_key(conn: &Connection, db: &Path, key_path: &Path) -> Result<AuditKey, StoreError> {
    match AuditKey::load(key_path)? {
        Some(key) => Ok(key),
        None if audit::has_keyed_rows(conn)? => Err(StoreError::AuditKeyMissing {
            db: db.to_owned(),
            key: key_path.to_owned(),
        }),
        None => AuditKey::create(key_path),
    }
}

fn configure(conn: &Connection) -> Result<(), StoreError> {
    conn.pragma_update(None, "journal_mode", "WAL")?;
    conn.pragma_update(None, "synchronous", "FULL")?;
    conn.pragma_update(None, "foreign_keys", "ON")?;
    conn.busy_timeout(std::time::Duration::from_secs(5))?;
    Ok(())
}

fn integrity_check(conn: &Connection, path: &Path) -> Result<(), StoreError> {
    let mut stmt = conn.prepare("PRAGMA integrity_check")?;
    let rows: Vec<String> = stmt
        .query_map([], |r| r.get(0))?
        .collect::<Result<_, _>>()?;
    if rows.len() == 1 && rows[0] == "ok" {
        Ok(())
    } else {
        Err(StoreError::Integrity {
            path: path.to_owned(),
            report: rows.join("; "),
        })
    }
}

impl Store {
    /// Opens (or creates) the database at `path`, checks it, migrates it, verifies the audit
    /// chain under the key at `key_path` (created when the trail holds no keyed row) and starts
    /// the writer thread. Needs a tokio runtime for `write`/`read`.
    pub fn open(path: &Path, key_path: &Path, queue_capacity: usize) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::create_dir_all(dir);
        }
        owner_only(path)?;
        let mut writer = Connection::open(path)?;
        // Before anything writes to the file (the journal mode is recorded in it).
        schema::check_version(&writer, path)?;
        configure(&writer)?;
        integrity_check(&writer, path)?;
        schema::migrate(&mut writer, path)?;
        let key = audit_key(&writer, path, key_path)?;
        let head = Arc::new(Mutex::new(audit::verify_chain(&writer, &key)?));
        audit::check_records(&writer)?;
        let reader = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )?;
        reader.busy_timeout(std::time::Duration::from_secs(5))?;
        let (jobs, queue) = mpsc::sync_channel::<Job>(queue_capacity.max(1));
        let health = Arc::new(Health::new());
        let probe_health = health.clone();
        let state = Writer {
            key,
            head: head.clone(),
        };
        std::thread::Builder::new()
            .name("store-writer".into())
            .spawn(move || run_writer(&mut writer, &state, &queue, &probe_health))
            .map_err(|e| {
                StoreError::Sqlite(rusqlite::Error::ToSqlConversionFailure(Box::new(e)))
            })?;
        Ok(Store {
            jobs,
            reader: Arc::new(Mutex::new(reader)),
            capacity: queue_capacity,
            health,
            writes: Arc::new(AtomicU64::new(0)),
            refused: Arc::new(AtomicU64::new(0)),
            head,
        })
    }

    /// The audit trail's newest row, as of the last commit.
    pub fn audit_head(&self) -> Option<AuditHead> {
        lock(&self.head).clone()
    }

    /// Fault injection: from now on the writer's connection refuses every write with
    /// `SQLITE_READONLY` (`PRAGMA query_only`), as SQLite does for a database on a medium that
    /// turned read-only. For fault-matrix tests and drills; nothing in the server calls it.
    /// Returns once the writer has switched (jobs queued before it still commit).
    pub async fn inject_read_only(&self) -> Result<(), StoreError> {
        let (reply, answer) = oneshot::channel();
        let job: Job = Box::new(move |conn: &mut Connection, _: &Writer| {
            let _ = reply.send(conn.pragma_update(None, "query_only", true));
        });
        self.jobs.try_send(job).map_err(|_| StoreError::QueueFull {
            capacity: self.capacity,
        })?;
        Ok(answer.await.map_err(|_| StoreError::WriterGone)??)
    }

    /// Fault injection: undoes [`Store::inject_read_only`] (the medium takes writes again).
    /// The store stays unhealthy until its next probe commits (within [`PROBE_INTERVAL`] or so).
    pub async fn inject_writable(&self) -> Result<(), StoreError> {
        let (reply, answer) = oneshot::channel();
        let job: Job = Box::new(move |conn: &mut Connection, _: &Writer| {
            let _ = reply.send(conn.pragma_update(None, "query_only", false));
        });
        self.jobs.try_send(job).map_err(|_| StoreError::QueueFull {
            capacity: self.capacity,
        })?;
        Ok(answer.await.map_err(|_| StoreError::WriterGone)??)
    }

    /// Runs `job` in one transaction on the writer thread; returns its result once COMMIT has
    /// returned (durable with synchronous=FULL). A failing job rolls back.
    pub async fn write<T, F>(&self, job: F) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&Tx<'_>) -> Result<T, StoreError> + Send + 'static,
    {
        let (reply, answer) = oneshot::channel();
        let writes = self.writes.clone();
        let health = self.health.clone();
        let boxed: Job = Box::new(move |conn: &mut Connection, writer: &Writer| {
            let result = (|| {
                let tx = Tx::new(conn, &writer.key)?;
                let value = job(&tx)?;
                if let Some(head) = tx.commit()? {
                    *lock(&writer.head) = Some(head);
                }
                Ok(value)
            })();
            match &result {
                Ok(_) => {
                    writes.fetch_add(1, Ordering::Relaxed);
                }
                Err(StoreError::Sqlite(e)) if !is_constraint(e) => {
                    tracing::error!(error = %e, "store write failed");
                    health.fail(format!("write: {e}"));
                }
                Err(_) => {}
            }
            let _ = reply.send(result);
        });
        if let Err(e) = self.jobs.try_send(boxed) {
            self.refused.fetch_add(1, Ordering::Relaxed);
            return Err(match e {
                TrySendError::Full(_) => {
                    self.health
                        .fail(format!("write queue full ({} jobs)", self.capacity));
                    tracing::error!(
                        capacity = self.capacity,
                        "store queue full: write refused (integrity alarm)"
                    );
                    StoreError::QueueFull {
                        capacity: self.capacity,
                    }
                }
                TrySendError::Disconnected(_) => StoreError::WriterGone,
            });
        }
        answer.await.map_err(|_| StoreError::WriterGone)?
    }

    /// Runs `job` on the reader connection, on the blocking pool.
    pub async fn read<T, F>(&self, job: F) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&Connection) -> Result<T, StoreError> + Send + 'static,
    {
        let reader = self.reader.clone();
        tokio::task::spawn_blocking(move || {
            let conn = reader
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            job(&conn)
        })
        .await
        .map_err(|_| StoreError::WriterGone)?
    }

    /// False after a failed write or a full queue (new motion is then refused), until the
    /// writer's probe commits again.
    pub fn is_healthy(&self) -> bool {
        self.health.is_healthy()
    }

    /// What made the store unhealthy (None while healthy).
    pub fn failure(&self) -> Option<health::Failure> {
        self.health.failure()
    }

    /// Committed writes and refused writes since start.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.writes.load(Ordering::Relaxed),
            self.refused.load(Ordering::Relaxed),
        )
    }
}

/// The writer thread: runs the jobs; probes when idle for [`PROBE_INTERVAL`] and, while the
/// store is unhealthy, also between jobs at least that often (so a busy store notices that it
/// takes writes again).
fn run_writer(conn: &mut Connection, writer: &Writer, queue: &Receiver<Job>, health: &Health) {
    let mut last_probe = Instant::now();
    loop {
        match queue.recv_timeout(PROBE_INTERVAL) {
            Ok(job) => {
                job(conn, writer);
                if health.is_healthy() || last_probe.elapsed() < PROBE_INTERVAL {
                    continue;
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if let Some(head) = health::probe(conn, &writer.key, health) {
            *lock(&writer.head) = Some(head);
        }
        last_probe = Instant::now();
    }
}

fn is_constraint(e: &rusqlite::Error) -> bool {
    matches!(e, rusqlite::Error::SqliteFailure(f, _) if f.code == rusqlite::ErrorCode::ConstraintViolation)
}

/// A file beside the database `db`, named after it with `suffix` appended
/// (`featherlift.db` → `featherlift.db<suffix>`).
pub fn beside(db: &Path, suffix: &str) -> PathBuf {
    let mut name = db
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "featherlift.db".into());
    name.push(suffix);
    db.with_file_name(name)
}

/// Milliseconds since the Unix epoch, now.
pub fn now_unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// Creates the database file readable and writable by its owner only (0600), or restricts an
/// existing one to that; SQLite gives its `-wal` and `-shm` files the same mode.
fn owner_only(path: &Path) -> Result<(), StoreError> {
    let fail = |e: std::io::Error| StoreError::File {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(false);
    #[cfg(unix)]
    {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        options.mode(0o600);
        let file = options.open(path).map_err(fail)?;
        let mode = file.metadata().map_err(fail)?.permissions().mode();
        if mode & 0o077 != 0 {
            tracing::warn!(path = %path.display(), mode = format!("{mode:o}"), "restricting the database file to its owner (0600)");
            file.set_permissions(std::fs::Permissions::from_mode(0o600))
                .map_err(fail)?;
        }
    }
    #[cfg(not(unix))]
    options.open(path).map_err(fail)?;
    Ok(())
}

/// Runs the integrity check and the audit-chain verification under the key at `key_path` on a
/// database file (used after a crash, and by tests); returns the trail's head.
pub fn check_file(path: &Path, key_path: &Path) -> Result<Option<AuditHead>, StoreError> {
    let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY)?;
    integrity_check(&conn, path)?;
    let key = AuditKey::load(key_path)?.ok_or_else(|| StoreError::AuditKeyMissing {
        db: path.to_owned(),
        key: key_path.to_owned(),
    })?;
    let head = audit::verify_chain(&conn, &key)?;
    audit::check_records(&conn)?;
    Ok(head)
}
