//! The `featherlift` binary as a child process on 127.0.0.1:0, its stdout and stderr drained
//! into memory (so logging never blocks it), its address read from the start-up line.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

/// A running server process.
pub struct Spawned {
    child: Child,
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    /// Every line it wrote so far (stdout and stderr).
    pub lines: Arc<Mutex<Vec<String>>>,
}

/// The binary with the default configuration, its store at `dir/bin.db`.
pub fn command(dir: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_featherlift"));
    cmd.current_dir(super::root())
        .env("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0")
        .env("FEATHERLIFT_STORE_PATH", dir.join("bin.db"))
        .env("FEATHERLIFT_ADMIN_PASSWORD", "binary-test-password")
        .env("NO_COLOR", "1");
    cmd
}

fn drain(
    stream: impl std::io::Read + Send + 'static,
    lines: Arc<Mutex<Vec<String>>>,
    url: mpsc::Sender<String>,
) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if let Some(rest) = line.split("Featherlift is running: open ").nth(1) {
                let first = rest.split_whitespace().next().unwrap_or("");
                let _ = url.send(first.trim_end_matches('/').to_owned());
            }
            lines.lock().unwrap().push(line);
        }
    });
}

impl Spawned {
    /// Starts `cmd` and waits (up to 60 s) for it to say where it listens.
    pub fn start(mut cmd: Command) -> Spawned {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let (tx, rx) = mpsc::channel();
        drain(child.stdout.take().unwrap(), lines.clone(), tx.clone());
        drain(child.stderr.take().unwrap(), lines.clone(), tx);
        let url = rx
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| {
                let _ = child.kill();
                panic!("the server did not start: {:?}", lines.lock().unwrap())
            });
        Spawned { child, url, lines }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// A `/proc/PID/status` field in KiB (`VmRSS`, `VmHWM`).
    pub fn status_kib(&self, field: &str) -> u64 {
        let text = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).unwrap();
        text.lines()
            .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or_else(|| panic!("{field} in /proc/{}/status", self.pid()))
    }

    /// True when some line it wrote contains `text`.
    pub fn said(&self, text: &str) -> bool {
        self.lines.lock().unwrap().iter().any(|l| l.contains(text))
    }

    /// SIGTERM, then waits for it to exit; asserts a clean exit.
    pub fn terminate(mut self) {
        let sent = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let status = self.child.wait().unwrap();
        assert!(
            status.success(),
            "{status}: {:?}",
            self.lines.lock().unwrap()
        );
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The audit rows `(username, event, result, detail)` of the database at `path`, oldest first.
pub fn audit_rows(path: &PathBuf) -> Vec<(String, String, String, String)> {
    let conn =
        rusqlite::Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .unwrap();
    conn.prepare("SELECT username, event, result, detail FROM audit ORDER BY seq")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}
