//! Soak bench: the release `featherlift` server with `config/emulator.toml`
//! against the `featherlift-emulator` binary (KUKA RSI `<Rob>` every 4 ms, ATI Net F/T RDT at
//! 7 kHz, the 100 kg panel on the simulated arm), both child processes on 127.0.0.1, with
//! `--viewers` telemetry WebSocket clients, for `--duration` seconds after a warm-up.
//!
//! ```text
//! cargo build --release -p featherlift-emulator
//! cargo bench -p featherlift --bench soak -- --duration 600 --viewers 100 --rate 30
//! ```
//! The cell thread and both device threads run at SCHED_FIFO `--realtime-priority` (80, as
//! `config/kuka-rsi.toml`; 0: normal scheduling); the header line says what the cell got.
//! Prints one row a minute (server RSS, cycle-time percentiles of that minute, late replies the
//! emulated controller counted, the server's late cycles, frames delivered) and a summary table:
//! late replies, cycle time p50/p99/p99.9/max, RSS at start (after warm-up) and end.
//!
//! Ports: the listen addresses of `config/emulator.toml` are replaced by free loopback ports (so
//! the soak never collides with a server or test using the defaults); everything else is that
//! file. The emulated controller's `Timeout` is raised to 2500 late replies (10 s) only so the
//! session survives the server's start-up (the emulator must run first: the server reads the
//! sensor's calibration at start); every late reply is counted and reported all the same.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a bench binary: a failure should stop it loudly"
)]

use futures_util::{SinkExt, StreamExt};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// Soak: the release server against the emulator binary, with telemetry viewers.
#[derive(Debug, clap::Parser)]
struct Args {
    /// Seconds measured after the warm-up.
    #[arg(long = "duration", value_name = "SECONDS", default_value_t = 600)]
    duration_s: u64,
    /// Telemetry WebSocket clients.
    #[arg(long, value_name = "N", default_value_t = 100)]
    viewers: usize,
    /// Frame rate each viewer asks for, Hz.
    #[arg(long = "rate", value_name = "HZ", default_value_t = 30.0)]
    rate_hz: f64,
    /// Seconds of warm-up before measuring.
    #[arg(long = "warmup", value_name = "SECONDS", default_value_t = 15)]
    warmup_s: u64,
    /// SCHED_FIFO for the cell thread and both device threads, 0..=99 (0: normal scheduling).
    #[arg(long, value_name = "0..99", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    realtime_priority: u8,
    /// Passed by `cargo bench`; ignored.
    #[arg(long = "bench", hide = true)]
    _bench: bool,
}

fn args() -> Args {
    clap::Parser::parse()
}

/// A child process, ended when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if matches!(self.0.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn emulator_bin() -> PathBuf {
    if let Ok(path) = std::env::var("FEATHERLIFT_EMULATOR_BIN") {
        return PathBuf::from(path);
    }
    // The bench runs from target/release/deps; the emulator binary sits in target/release.
    let exe = std::env::current_exe().unwrap();
    let path = exe
        .parent()
        .and_then(Path::parent)
        .unwrap()
        .join("featherlift-emulator");
    assert!(
        path.exists(),
        "{} is missing: build it first with `cargo build --release -p featherlift-emulator` \
         (or set FEATHERLIFT_EMULATOR_BIN)",
        path.display()
    );
    path
}

/// `VmRSS` of `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    let field = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    field(11) + field(12) // utime + stime
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// The emulated controller's counters, from its periodic `kuka: N cycles, N on time, N late`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rsi {
    pub cycles: u64,
    pub on_time: u64,
    pub late: u64,
}

#[derive(Default)]
struct EmulatorLog {
    latest: Option<Rsi>,
    ended: Option<String>,
}

fn parse_rsi(line: &str) -> Option<Rsi> {
    let rest = line.strip_prefix("kuka: ")?;
    let numbers: Vec<u64> = rest
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .filter_map(|s| s.parse().ok())
        .collect();
    (numbers.len() == 3 && rest.contains("on time")).then(|| Rsi {
        cycles: numbers[0],
        on_time: numbers[1],
        late: numbers[2],
    })
}

fn spawn_emulator(root: &Path, config: &Path, priority: u8) -> (Proc, Arc<Mutex<EmulatorLog>>) {
    let realtime = (priority > 0)
        .then(|| ["--realtime-priority".to_owned(), priority.to_string()])
        .into_iter()
        .flatten();
    let mut child = Command::new(emulator_bin())
        .current_dir(root)
        .arg("--config")
        .arg(config)
        .args(["--payload", "config/loads/cabin_panel_100kg.toml"])
        .args(realtime)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the featherlift-emulator binary");
    let log = Arc::new(Mutex::new(EmulatorLog::default()));
    let (lines, shared) = (
        BufReader::new(child.stdout.take().unwrap()).lines(),
        log.clone(),
    );
    std::thread::spawn(move || {
        for line in lines.map_while(Result::ok) {
            if line.contains("device thread on") {
                println!("emulator: {line}");
            }
            let mut log = shared.lock().unwrap();
            if line.contains("session ended") {
                log.ended = Some(line);
            } else if let Some(rsi) = parse_rsi(&line) {
                log.latest = Some(rsi);
            }
        }
    });
    (Proc(child), log)
}

fn spawn_server(root: &Path, config: &Path, db: &Path, priority: u8) -> (Proc, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_featherlift"))
        .current_dir(root)
        .arg("--config")
        .arg(config)
        .env("FEATHERLIFT_STORE_PATH", db)
        .env("FEATHERLIFT_CELL_REALTIME_PRIORITY", priority.to_string())
        .env("FEATHERLIFT_ADMIN_PASSWORD", "soak-admin-password")
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the featherlift binary");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let url = loop {
        let line = lines
            .next()
            .expect("server output (did it start?)")
            .unwrap();
        if line.contains("Featherlift is running")
            && let Some(i) = line.find("http://127.0.0.1:")
        {
            let rest = &line[i..];
            let end = rest[7..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == ':'))
                .map_or(rest.len(), |e| e + 7);
            break rest[..end].to_owned();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    (Proc(child), url)
}

/// Writes the emulator's and the server's configuration with free loopback ports.
fn write_configs(root: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let (rsi, rdt, tcp, http) = (
        free_udp_port(),
        free_udp_port(),
        free_tcp_port(),
        free_tcp_port(),
    );
    let emulator = dir.join("soak-emulator.toml");
    std::fs::write(
        &emulator,
        format!(
            "[kuka]\ntarget = \"127.0.0.1:{rsi}\"\ntimeout_cycles = 2500\n\n[netft]\n\
             rdt_bind = \"127.0.0.1:{rdt}\"\ntcp_bind = \"127.0.0.1:{tcp}\"\nhttp_bind = \"127.0.0.1:{http}\"\n"
        ),
    )
    .unwrap();
    let text = std::fs::read_to_string(root.join("config/emulator.toml")).unwrap();
    let replace = |text: String, from: &str, to: String| {
        assert!(text.contains(from), "config/emulator.toml has no {from:?}");
        text.replacen(from, &to, 1)
    };
    let text = replace(
        text,
        "listen = \"127.0.0.1:8080\"",
        "listen = \"127.0.0.1:0\"".into(),
    );
    let text = replace(
        text,
        "listen = \"127.0.0.1:59152\"",
        format!("listen = \"127.0.0.1:{rsi}\""),
    );
    let text = replace(
        text,
        "address = \"127.0.0.1:49152\"",
        format!("address = \"127.0.0.1:{rdt}\""),
    );
    let text = replace(
        text,
        "source = \"readcalinfo\"",
        format!("source = \"readcalinfo\"\nport = {tcp}"),
    );
    let text = replace(text, "max_clients = 64", "max_clients = 400".into());
    let server = dir.join("soak-server.toml");
    std::fs::write(&server, text).unwrap();
    (emulator, server)
}

#[path = "soak/report.rs"]
mod report;

async fn take_sample(
    t0: Instant,
    pid: u32,
    client: &reqwest::Client,
    url: &str,
    log: &Mutex<EmulatorLog>,
    frames: &AtomicU64,
) -> report::Sample {
    report::Sample {
        at_s: t0.elapsed().as_secs_f64(),
        rss_kib: rss_kib(pid),
        cpu_ticks: cpu_ticks(pid),
        metrics: report::scrape(client, url).await,
        rsi: log.lock().unwrap().latest.unwrap_or_default(),
        frames: frames.load(Ordering::Relaxed),
    }
}

async fn connect_viewers(
    url: &str,
    token: &str,
    a: &Args,
    frames: &Arc<AtomicU64>,
) -> Vec<tokio::task::JoinHandle<()>> {
    let mut tasks = Vec::new();
    for _ in 0..a.viewers {
        let mut req = format!("{}/api/telemetry", url.replace("http://", "ws://"))
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
        let (mut ws, _) = tokio_tungstenite::connect_async(req).await.unwrap();
        ws.send(Message::Text(
            format!("{{\"rate_hz\": {}}}", a.rate_hz).into(),
        ))
        .await
        .unwrap();
        let frames = frames.clone();
        tasks.push(tokio::spawn(async move {
            while let Some(Ok(msg)) = ws.next().await {
                if matches!(msg, Message::Text(_)) {
                    frames.fetch_add(1, Ordering::Relaxed);
                }
            }
        }));
    }
    tasks
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let a = args();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap();
    let dir = std::env::temp_dir().join(format!("featherlift-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (emulator_toml, server_toml) = write_configs(&root, &dir);
    let load_at_start = load_average();
    let (emulator, emulator_log) = spawn_emulator(&root, &emulator_toml, a.realtime_priority);
    std::thread::sleep(Duration::from_millis(300)); // the Net F/T box answers before the server asks
    let (server, url) = spawn_server(
        &root,
        &server_toml,
        &dir.join("soak.db"),
        a.realtime_priority,
    );
    let pid = server.0.id();
    let client = reqwest::Client::new();
    let health: serde_json::Value = client
        .get(format!("{url}/api/health"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let login: serde_json::Value = client
        .post(format!("{url}/api/session"))
        .json(&serde_json::json!({"username": "admin", "password": "soak-admin-password"}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let token = login["token"].as_str().expect("admin sign-in").to_owned();
    let frames = Arc::new(AtomicU64::new(0));
    let viewers = connect_viewers(&url, &token, &a, &frames).await;
    println!(
        "soak: server {url} (pid {pid}, cell thread SCHED_FIFO {}), emulator pid {}, {} viewers at {} Hz, warm-up {} s, then {} s; load average {load_at_start}",
        health["cell_fifo_priority"],
        emulator.0.id(),
        a.viewers,
        a.rate_hz,
        a.warmup_s,
        a.duration_s
    );
    tokio::time::sleep(Duration::from_secs(a.warmup_s)).await;
    let t0 = Instant::now();
    let sample = || take_sample(t0, pid, &client, &url, &emulator_log, &frames);
    let mut samples = vec![sample().await];
    report::header();
    let end = Duration::from_secs(a.duration_s);
    while t0.elapsed() < end {
        let next = Duration::from_secs(60 * samples.len() as u64).min(end);
        tokio::time::sleep(next.saturating_sub(t0.elapsed())).await;
        samples.push(sample().await);
        let n = samples.len();
        report::row(&samples[n - 2], &samples[n - 1]);
        if let Some(ended) = &emulator_log.lock().unwrap().ended {
            println!("the RSI session ended early: {ended}");
            break;
        }
    }
    report::summary(&samples, a.viewers, &load_at_start, &load_average());
    for v in viewers {
        v.abort();
    }
    drop(server);
    drop(emulator);
    let _ = std::fs::remove_dir_all(&dir);
}
