//! The soak bench's measurements and tables: a sample each minute (server RSS and CPU, the
//! `/metrics` cycle histogram and counters, the emulated controller's reply counters, frames
//! delivered), one row per minute from two samples, and the summary over the whole run.

use super::Rsi;

/// `/metrics`: the cycle compute-time histogram (upper bound µs, cumulative count) and counters.
#[derive(Debug, Clone, Default)]
pub struct Metrics {
    pub buckets: Vec<(f64, u64)>,
    pub cycles: u64,
    pub late_cycles: u64,
    pub cycle_max_s: f64,
}

/// One reading.
#[derive(Debug, Clone, Default)]
pub struct Sample {
    pub at_s: f64,
    pub rss_kib: u64,
    pub cpu_ticks: u64,
    pub metrics: Metrics,
    pub rsi: Rsi,
    pub frames: u64,
}

pub async fn scrape(client: &reqwest::Client, url: &str) -> Metrics {
    let text = client
        .get(format!("{url}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let mut m = Metrics::default();
    let number = |v: &str| v.trim().parse::<f64>().unwrap_or(f64::NAN);
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("featherlift_cycle_seconds_bucket{le=\"") {
            let (le, count) = rest.split_once("\"} ").unwrap();
            let le_us = if le == "+Inf" {
                f64::INFINITY
            } else {
                number(le) * 1e6
            };
            m.buckets.push((le_us, number(count) as u64));
        } else if let Some(v) = line.strip_prefix("featherlift_cycles_total ") {
            m.cycles = number(v) as u64;
        } else if let Some(v) = line.strip_prefix("featherlift_late_cycles_total ") {
            m.late_cycles = number(v) as u64;
        } else if let Some(v) = line.strip_prefix("featherlift_cycle_max_seconds ") {
            m.cycle_max_s = number(v);
        }
    }
    m
}

/// The bucket bound (µs) under which a fraction `q` of the cycles between `a` and `b` fell.
fn quantile_us(a: &Metrics, b: &Metrics, q: f64) -> f64 {
    let delta: Vec<(f64, u64)> = b
        .buckets
        .iter()
        .zip(&a.buckets)
        .map(|(b, a)| (b.0, b.1.saturating_sub(a.1)))
        .collect();
    let total = delta.last().map_or(0, |d| d.1);
    if total == 0 {
        return f64::NAN;
    }
    let want = ((q * total as f64).ceil() as u64).max(1);
    delta
        .iter()
        .find(|(_, c)| *c >= want)
        .map_or(f64::NAN, |(le, _)| *le)
}

/// The largest finite bucket bound of the cycle histogram, µs.
const TOP_BUCKET_US: f64 = 8000.0;

fn show_us(v: f64) -> String {
    if v.is_finite() {
        format!("<={v:.0}")
    } else if v.is_nan() {
        "-".to_owned()
    } else {
        format!(">{TOP_BUCKET_US:.0}")
    }
}

fn mib(kib: u64) -> f64 {
    kib as f64 / 1024.0
}

fn ticks_per_second() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100.0)
}

pub fn header() {
    println!(
        "{:>6} {:>9} {:>6} {:>9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "t_s",
        "rss_MiB",
        "cpu_%",
        "cycles",
        "p50_us",
        "p99_us",
        "p99.9_us",
        "srv_late",
        "rsi_late",
        "rsi_ontime",
        "frames/s"
    );
}

/// One row: the interval from `a` to `b`.
pub fn row(a: &Sample, b: &Sample) {
    let dt = (b.at_s - a.at_s).max(1e-9);
    let cpu = (b.cpu_ticks - a.cpu_ticks) as f64 / ticks_per_second() / dt * 100.0;
    println!(
        "{:>6.0} {:>9.1} {:>6.1} {:>9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9.0}",
        b.at_s,
        mib(b.rss_kib),
        cpu,
        b.metrics.cycles - a.metrics.cycles,
        show_us(quantile_us(&a.metrics, &b.metrics, 0.5)),
        show_us(quantile_us(&a.metrics, &b.metrics, 0.99)),
        show_us(quantile_us(&a.metrics, &b.metrics, 0.999)),
        b.metrics.late_cycles - a.metrics.late_cycles,
        b.rsi.late.saturating_sub(a.rsi.late),
        b.rsi.on_time.saturating_sub(a.rsi.on_time),
        (b.frames - a.frames) as f64 / dt,
    );
}

/// The whole run.
pub fn summary(samples: &[Sample], viewers: usize, load_start: &str, load_end: &str) {
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return;
    };
    let (a, b) = (&first.metrics, &last.metrics);
    let rss_min = samples.iter().map(|s| s.rss_kib).min().unwrap_or(0);
    let rss_max = samples.iter().map(|s| s.rss_kib).max().unwrap_or(0);
    let rsi_cycles = last.rsi.cycles.saturating_sub(first.rsi.cycles);
    let rsi_late = last.rsi.late.saturating_sub(first.rsi.late);
    println!();
    println!(
        "| soak ({:.0} s after warm-up, {viewers} viewers) | value |",
        last.at_s
    );
    println!("|---|---|");
    println!(
        "| robot cycles answered (server) | {} |",
        b.cycles - a.cycles
    );
    println!(
        "| late replies seen by the emulated controller | {rsi_late} of {rsi_cycles} cycles ({:.4} %) |",
        rsi_late as f64 * 100.0 / rsi_cycles.max(1) as f64
    );
    println!(
        "| server cycles over the compute budget (1 ms) | {} |",
        b.late_cycles - a.late_cycles
    );
    for (name, q) in [("p50", 0.5), ("p99", 0.99), ("p99.9", 0.999), ("p100", 1.0)] {
        println!(
            "| cycle compute time {name} (histogram bucket) | {} us |",
            show_us(quantile_us(a, b, q))
        );
    }
    println!(
        "| cycle compute time max since server start | {:.0} us |",
        b.cycle_max_s * 1e6
    );
    println!(
        "| server RSS at start (after warm-up) | {:.1} MiB |",
        mib(first.rss_kib)
    );
    println!("| server RSS at end | {:.1} MiB |", mib(last.rss_kib));
    println!(
        "| server RSS growth, end - start (min .. max seen) | {:+.1} MiB ({:.1} .. {:.1}) |",
        mib(last.rss_kib) - mib(first.rss_kib),
        mib(rss_min),
        mib(rss_max)
    );
    println!(
        "| telemetry frames delivered | {:.0} /s in total |",
        (last.frames - first.frames) as f64 / (last.at_s - first.at_s).max(1e-9)
    );
    println!("| load average (1, 5, 15 min) at start / end | {load_start} / {load_end} |");
}
