//! Recording: every run of the cell into an MCAP file, off the cell thread, so that a session can
//! be looked at in Foxglove or PlotJuggler, exported as CSV, and replayed through the controller.
//!
//! ```text
//!  cell thread ─▶ tape rings (bounded; full: dropped, counted, a Lost entry)
//!      ─▶ recorder thread (drains every 20 ms) ─▶ RunWriter ─▶ <recordings_dir>/run-<unix ms>.mcap
//!  API: assembly open / finish ─▶ Recorder::mark ─▶ session marks in the same stream
//!  GET /api/assembly/{id}/recording.mcap|.csv ─▶ Recorder::flush ─▶ export (the run up to the
//!      session's end: a replay needs the run from its start)
//! ```
//! The file's `featherlift` metadata keeps the configuration document, the thresholds the cell
//! started with and the robot cycle: what `featherlift replay` builds its controller from.

pub mod channels;
pub mod export;
pub mod file;

use channels::SessionMark;
use featherlift_cell::control::CellHandle;
use featherlift_cell::control::tape::TapeRecord;
use file::{RecordingError, RunWriter};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often the recorder drains the tape.
const DRAIN_EVERY: Duration = Duration::from_millis(20);

/// How long a flush is waited for.
const FLUSH_WAIT: Duration = Duration::from_secs(5);

enum Control {
    Mark(SessionMark),
    Flush(SyncSender<()>),
    Stop,
}

/// What the recorder has done, for health and metrics.
#[derive(Debug, Default)]
pub struct RecorderStats {
    /// Messages written.
    pub messages: AtomicU64,
    /// Tape entries read but not written (after a write error).
    pub discarded: AtomicU64,
    /// Writing failed (the file ends at the failure).
    pub failed: AtomicBool,
}

/// The recorder of this run.
#[derive(Debug)]
pub struct Recorder {
    controls: Mutex<Sender<Control>>,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
    path: PathBuf,
    /// Its counters.
    pub stats: Arc<RecorderStats>,
}

/// The run's recorder, when `[store] recording` is on: its file's metadata is what a replay
/// builds the cell from (the configuration document, the thresholds the cell started with,
/// the robot cycle).
pub fn start_for_run(
    config: &crate::config::Config,
    handle: &CellHandle,
    thresholds: &featherlift_core::Thresholds,
) -> Result<Option<Recorder>, RecordingError> {
    if !config.store.recording {
        return Ok(None);
    }
    let metadata = BTreeMap::from([
        ("version".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
        ("config_toml".to_owned(), config.document.to_string()),
        (
            "thresholds_at_start".to_owned(),
            serde_json::to_string(thresholds).unwrap_or_default(),
        ),
        ("cycle_ns".to_owned(), handle.cycle().as_nanos().to_string()),
        (
            "started_unix_ms".to_owned(),
            crate::store::now_unix_ms().to_string(),
        ),
    ]);
    let recorder = Recorder::start(&config.store.recordings_dir(), handle.clone(), metadata)?;
    tracing::info!(file = %recorder.path().display(), "recording the cell's run");
    Ok(Some(recorder))
}

/// The name of the run file started at `unix_ms`.
pub fn run_file_name(unix_ms: u64) -> String {
    format!("run-{unix_ms:013}.mcap")
}

impl Recorder {
    /// Starts recording `handle`'s tape into a new run file in `dir`, with `metadata`.
    pub fn start(
        dir: &Path,
        handle: CellHandle,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self, RecordingError> {
        let path = dir.join(run_file_name(crate::store::now_unix_ms()));
        let writer = file::create_file(&path, metadata)?;
        let (controls, rx) = std::sync::mpsc::channel();
        let stats = Arc::new(RecorderStats::default());
        let thread_stats = stats.clone();
        let thread_path = path.clone();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || run(handle, writer, rx, &thread_stats, &thread_path))
            .map_err(|e| RecordingError::File {
                path: path.display().to_string(),
                message: format!("cannot start the recorder thread: {e}"),
            })?;
        Ok(Self {
            controls: Mutex::new(controls),
            thread: Mutex::new(Some(thread)),
            path,
            stats,
        })
    }

    /// The run file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Marks a session event at this point of the stream.
    pub fn mark(&self, mark: SessionMark) {
        let _ = crate::state::lock(&self.controls).send(Control::Mark(mark));
    }

    /// Ends the current chunk so that a reader sees everything recorded so far (blocks up to
    /// a few seconds: call off the async runtime).
    pub fn flush(&self) -> bool {
        let (reply, done) = std::sync::mpsc::sync_channel(1);
        if crate::state::lock(&self.controls)
            .send(Control::Flush(reply))
            .is_err()
        {
            return false;
        }
        done.recv_timeout(FLUSH_WAIT).is_ok()
    }

    /// Drains what is left, completes the file and stops the thread (after the cell stopped).
    pub fn stop(&self) {
        let _ = crate::state::lock(&self.controls).send(Control::Stop);
        if let Some(thread) = crate::state::lock(&self.thread).take() {
            let _ = thread.join();
        }
    }
}

fn run(
    handle: CellHandle,
    mut writer: RunWriter<BufWriter<File>>,
    controls: Receiver<Control>,
    stats: &RecorderStats,
    path: &Path,
) {
    let mut tape: Vec<TapeRecord> = Vec::with_capacity(8192);
    loop {
        let control = controls.recv_timeout(DRAIN_EVERY);
        drain(&handle, &mut tape, &mut writer, stats, path);
        let result = match control {
            Ok(Control::Mark(mark)) => writer.mark(&mark),
            Ok(Control::Flush(reply)) => {
                let flushed = writer.flush();
                let _ = reply.try_send(());
                flushed
            }
            Ok(Control::Stop) | Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => Ok(()),
        };
        note(result, stats, path);
    }
    drain(&handle, &mut tape, &mut writer, stats, path);
    if !stats.failed.load(Ordering::Relaxed) {
        let finished = writer.finish().map(|_| ());
        note(finished, stats, path);
    }
}

fn drain(
    handle: &CellHandle,
    tape: &mut Vec<TapeRecord>,
    writer: &mut RunWriter<BufWriter<File>>,
    stats: &RecorderStats,
    path: &Path,
) {
    loop {
        tape.clear();
        if handle.drain_tape(tape, 4096) == 0 {
            return;
        }
        if stats.failed.load(Ordering::Relaxed) {
            stats
                .discarded
                .fetch_add(tape.len() as u64, Ordering::Relaxed);
            continue;
        }
        for record in tape.iter() {
            if let Err(e) = writer.write(record) {
                note(Err(e), stats, path);
                break;
            }
        }
        stats.messages.store(writer.messages, Ordering::Relaxed);
    }
}

/// A failed write ends the file there (logged once); the cell runs on unaffected.
fn note(result: Result<(), RecordingError>, stats: &RecorderStats, path: &Path) {
    if let Err(e) = result
        && !stats.failed.swap(true, Ordering::Relaxed)
    {
        tracing::error!(file = %path.display(), error = %e, "recording stopped: the file ends here");
    }
}
