//! Telemetry fan-out bench: the `featherlift` server on the simulated cell (a child process),
//! measured for `--duration` seconds without viewers, then with `--viewers` WebSocket clients
//! at `--rate` Hz. Prints the server's CPU use (from /proc) and the cell's cycle-time
//! percentiles (from the /metrics histogram, over each window), plus delivered frame rates.
//!
//! ```text
//! cargo bench -p featherlift --bench viewers -- --duration 10 --viewers 200 --rate 30
//! ```

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a bench binary: a failure should stop it loudly"
)]

use futures_util::{SinkExt, StreamExt};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// Telemetry fan-out: the server's CPU and cycle time without and with viewers.
#[derive(Debug, clap::Parser)]
struct Args {
    /// Seconds per window (without, then with viewers).
    #[arg(long = "duration", value_name = "SECONDS", default_value_t = 10)]
    duration_s: u64,
    /// Telemetry WebSocket clients.
    #[arg(long, value_name = "N", default_value_t = 200)]
    viewers: usize,
    /// Frame rate each viewer asks for, Hz.
    #[arg(long = "rate", value_name = "HZ", default_value_t = 30.0)]
    rate_hz: f64,
    /// Passed by `cargo bench`; ignored.
    #[arg(long = "bench", hide = true)]
    _bench: bool,
}

fn args() -> Args {
    clap::Parser::parse()
}

fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    // Fields after the command: state is 0, utime is 11, stime is 12.
    fields
        .get(11)
        .and_then(|u| u.parse::<u64>().ok())
        .unwrap_or(0)
        + fields
            .get(12)
            .and_then(|s| s.parse::<u64>().ok())
            .unwrap_or(0)
}

fn ticks_per_second() -> f64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100.0)
}

async fn histogram(client: &reqwest::Client, url: &str) -> (Vec<(f64, u64)>, u64) {
    let text = client
        .get(format!("{url}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let mut buckets = Vec::new();
    let mut late = 0;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("featherlift_cycle_seconds_bucket{le=\"") {
            let (le, count) = rest.split_once("\"} ").unwrap();
            let le = if le == "+Inf" {
                f64::INFINITY
            } else {
                le.parse::<f64>().unwrap() * 1e6
            };
            buckets.push((le, count.trim().parse().unwrap()));
        }
        if let Some(v) = line.strip_prefix("featherlift_late_cycles_total ") {
            late = v.trim().parse().unwrap();
        }
    }
    (buckets, late)
}

fn percentiles(before: &[(f64, u64)], after: &[(f64, u64)]) -> String {
    let delta: Vec<(f64, u64)> = after
        .iter()
        .zip(before)
        .map(|(a, b)| (a.0, a.1 - b.1))
        .collect();
    let total = delta.last().map_or(0, |d| d.1);
    let at = |q: f64| {
        let want = (q * total as f64).ceil() as u64;
        delta
            .iter()
            .find(|(_, c)| *c >= want)
            .map_or(f64::NAN, |(le, _)| *le)
    };
    let show = |v: f64| {
        if v.is_finite() {
            format!("<= {v} us")
        } else {
            "> 8000 us".to_owned()
        }
    };
    format!(
        "cycles {total}: p50 {}, p90 {}, p99 {}, p99.9 {}, p100 {}",
        show(at(0.5)),
        show(at(0.9)),
        show(at(0.99)),
        show(at(0.999)),
        show(at(1.0))
    )
}

fn start_server(root: &std::path::Path, db: &std::path::Path) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_featherlift"))
        .current_dir(root)
        .env("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0")
        .env("FEATHERLIFT_STORE_PATH", db)
        .env("FEATHERLIFT_TELEMETRY_MAX_CLIENTS", "1000")
        .env("FEATHERLIFT_ADMIN_PASSWORD", "bench-admin-password")
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the featherlift binary");
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let url = loop {
        let line = lines.next().expect("server output").unwrap();
        if let Some(i) = line.find("http://127.0.0.1:") {
            let rest = &line[i..];
            let end = rest[7..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == ':'))
                .map_or(rest.len(), |e| e + 7);
            break rest[..end].to_owned();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    (child, url)
}

async fn measure(
    label: &str,
    pid: u32,
    client: &reqwest::Client,
    url: &str,
    seconds: u64,
    frames: Option<&AtomicU64>,
) {
    let (h0, late0) = histogram(client, url).await;
    let c0 = cpu_ticks(pid);
    let f0 = frames.map_or(0, |f| f.load(Ordering::Relaxed));
    let t0 = Instant::now();
    tokio::time::sleep(Duration::from_secs(seconds)).await;
    let elapsed = t0.elapsed().as_secs_f64();
    let c1 = cpu_ticks(pid);
    let (h1, late1) = histogram(client, url).await;
    let cpu = (c1 - c0) as f64 / ticks_per_second() / elapsed * 100.0;
    println!(
        "[{label}] server CPU {cpu:.1} % of one core over {elapsed:.1} s; {}; late cycles +{}",
        percentiles(&h0, &h1),
        late1 - late0
    );
    if let Some(f) = frames {
        let delivered = (f.load(Ordering::Relaxed) - f0) as f64 / elapsed;
        println!("[{label}] telemetry frames delivered: {delivered:.0} /s in total");
    }
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let a = args();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("featherlift-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut child, url) = start_server(&root, &dir.join("bench.db"));
    let pid = child.id();
    let client = reqwest::Client::new();
    tokio::time::sleep(Duration::from_secs(2)).await;
    println!(
        "server {url} (pid {pid}); {} s per window, {} viewers at {} Hz",
        a.duration_s, a.viewers, a.rate_hz
    );
    measure("no viewers", pid, &client, &url, a.duration_s, None).await;

    let login: serde_json::Value = client
        .post(format!("{url}/api/session"))
        .json(&serde_json::json!({"username": "supervisor", "password": "supervisor-demo"}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let token = login["token"].as_str().unwrap().to_owned();
    let frames = Arc::new(AtomicU64::new(0));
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
    tokio::time::sleep(Duration::from_secs(2)).await;
    measure(
        &format!("{} viewers at {} Hz", a.viewers, a.rate_hz),
        pid,
        &client,
        &url,
        a.duration_s,
        Some(&frames),
    )
    .await;
    for t in tasks {
        t.abort();
    }
    let _ = Command::new("kill")
        .arg("-TERM")
        .arg(pid.to_string())
        .status();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
}
