//! `/metrics` on the emulated cell (`[sim] over_the_wire`), read by third-party parsers: the
//! OpenMetrics text (what Prometheus asks for) by `openmetrics-parser`, the Prometheus text 0.0.4
//! by `prometheus-parse`. Both carry the cycle histogram with `_sum` and `_count`, the RSI and
//! Net F/T driver counters and the RSI reply-latency histogram, build info and HTTP metrics by
//! route template, and every metric name the soak bench, the tests and the docs read.

use openmetrics_parser::{MetricNumber, OpenMetricsType, OpenMetricsValue};
use std::time::{Duration, Instant};

/// Names other code and docs read (sample names, Prometheus text).
const KEPT_NAMES: [&str; 29] = [
    "featherlift_cycle_seconds_bucket",
    "featherlift_cycle_seconds_count",
    "featherlift_cycle_max_seconds",
    "featherlift_cycles_total",
    "featherlift_late_cycles_total",
    "featherlift_robot_gaps_total",
    "featherlift_robot_late_holds_total",
    "featherlift_sensor_stale_cycles_total",
    "featherlift_sensor_samples_total",
    "featherlift_sensor_lost_total",
    "featherlift_sensor_out_of_order_total",
    "featherlift_sensor_empty_windows_total",
    "featherlift_netft_unstamped_datagrams_total",
    "featherlift_recording_drops_total",
    "featherlift_tape_lost_total",
    "featherlift_recording_messages_total",
    "featherlift_recording_active",
    "featherlift_protective_stops_total",
    "featherlift_cell_commands_total",
    "featherlift_cell_refusals_total",
    "featherlift_cell_fifo_priority",
    "featherlift_telemetry_clients",
    "featherlift_telemetry_frames_sent_total",
    "featherlift_telemetry_clients_dropped_total",
    "featherlift_logins_failed_total",
    "featherlift_store_writes_total",
    "featherlift_store_refused_total",
    "featherlift_store_healthy",
    "featherlift_rsi_foreign_dropped_total",
];

async fn scrape(client: &reqwest::Client, url: &str, openmetrics: bool) -> (String, String) {
    let mut request = client.get(format!("{url}/metrics"));
    if openmetrics {
        request = request.header(
            "accept",
            "application/openmetrics-text;version=1.0.0,text/plain;version=0.0.4;q=0.5",
        );
    }
    let response = request.send().await.unwrap();
    assert_eq!(response.status(), 200);
    let content_type = response.headers()["content-type"]
        .to_str()
        .unwrap()
        .to_owned();
    (content_type, response.text().await.unwrap())
}

fn number(n: &MetricNumber) -> f64 {
    match n {
        MetricNumber::Float(f) => *f,
        MetricNumber::Int(i) => *i as f64,
    }
}

/// The single sample of an unlabelled OpenMetrics family.
fn only_value<'a>(
    families: &'a std::collections::HashMap<
        String,
        openmetrics_parser::MetricFamily<OpenMetricsType, OpenMetricsValue>,
    >,
    name: &str,
) -> &'a OpenMetricsValue {
    let family = families.get(name).unwrap_or_else(|| panic!("no {name}"));
    &family.iter_samples().next().unwrap().value
}

fn counter(value: &OpenMetricsValue) -> f64 {
    match value {
        OpenMetricsValue::Counter(c) => number(&c.value),
        other => panic!("not a counter: {other:?}"),
    }
}

/// (count, sum, cumulative bucket counts) of a histogram.
fn histogram(value: &OpenMetricsValue) -> (u64, f64, Vec<f64>) {
    match value {
        OpenMetricsValue::Histogram(h) => (
            h.count.unwrap(),
            number(h.sum.as_ref().unwrap()),
            h.buckets.iter().map(|b| number(&b.count)).collect(),
        ),
        other => panic!("not a histogram: {other:?}"),
    }
}

/// `promtool`: `$TOOLS/bin/promtool`, `$TOOLS` as in `scripts/tools.sh`.
fn promtool() -> std::path::PathBuf {
    crate::common::tools_dir().join("bin/promtool")
}

/// Prometheus's own checker finds nothing to say about the exposition (no error, no lint).
fn promtool_checks(text: &str) {
    use std::io::Write;
    let path = promtool();
    assert!(
        path.exists(),
        "{} is missing: run scripts/test.sh once (it installs promtool)",
        path.display()
    );
    let mut child = std::process::Command::new(&path)
        .args(["check", "metrics"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!(
        "promtool check metrics: exit {:?} {said:?}",
        out.status.code()
    );
    assert!(
        out.status.success() && said.trim().is_empty(),
        "promtool check metrics: {said}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_parse_as_openmetrics_and_prometheus_text_on_the_emulated_cell() {
    let (running, _dir) =
        crate::common::start("metrics", &[("FEATHERLIFT_SIM_OVER_THE_WIRE", "true")]).await;
    let url = running.url();
    let client = reqwest::Client::new();
    let start = Instant::now();
    while !scrape(&client, &url, false)
        .await
        .1
        .lines()
        .any(|l| l.starts_with("featherlift_rsi_replies_sent_total ") && !l.ends_with(" 0"))
    {
        assert!(start.elapsed() < Duration::from_secs(10), "no RSI replies");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let health = client
        .get(format!("{url}/api/health"))
        .send()
        .await
        .unwrap();
    assert_eq!(health.status(), 200);

    let (content_type, text) = scrape(&client, &url, true).await;
    assert!(
        content_type.starts_with("application/openmetrics-text"),
        "{content_type}"
    );
    let exposition = openmetrics_parser::openmetrics::parse_openmetrics(&text)
        .unwrap_or_else(|e| panic!("OpenMetrics parser refused /metrics: {e:?}\n{text}"));
    let families = &exposition.families;
    let (count, sum_s, buckets) = histogram(only_value(families, "featherlift_cycle_seconds"));
    let cycles = counter(only_value(families, "featherlift_cycles"));
    assert!(count > 0 && sum_s > 0.0, "count {count} sum {sum_s}");
    assert_eq!(count as f64, cycles, "histogram count against cycles_total");
    assert_eq!(buckets.last().copied(), Some(count as f64), "+Inf bucket");
    assert!(buckets.windows(2).all(|w| w[0] <= w[1]), "{buckets:?}");
    let (latency_count, latency_sum_s, _) = histogram(only_value(
        families,
        "featherlift_rsi_reply_latency_seconds",
    ));
    assert!(latency_count > 0 && latency_sum_s > 0.0);
    let replies = counter(only_value(families, "featherlift_rsi_replies_sent"));
    assert!(replies > 0.0);
    assert!(counter(only_value(families, "featherlift_rsi_states_delivered")) > 0.0);
    assert!(counter(only_value(families, "featherlift_netft_records")) > 0.0);
    assert!(counter(only_value(families, "featherlift_netft_delivered")) > 0.0);
    let build = &families["featherlift_build"];
    assert!(matches!(build.family_type, OpenMetricsType::Info));
    let http = &families["featherlift_http_requests"];
    assert!(
        http.iter_samples().any(|s| {
            let labels = s.get_labelset().unwrap();
            labels.get_label_value("route") == Some("/api/health")
                && labels.get_label_value("status") == Some("200")
                && labels.get_label_value("method") == Some("GET")
        }),
        "{text}"
    );

    let (content_type, text) = scrape(&client, &url, false).await;
    assert!(content_type.starts_with("text/plain; version=0.0.4"));
    promtool_checks(&text);
    let scrape = prometheus_parse::Scrape::parse(text.lines().map(|l| Ok(l.to_owned())))
        .unwrap_or_else(|e| panic!("Prometheus text parser refused /metrics: {e}\n{text}"));
    for name in KEPT_NAMES
        .iter()
        .chain(&["featherlift_cycle_seconds_sum", "featherlift_build_info"])
    {
        let base = name.strip_suffix("_bucket").unwrap_or(name);
        assert!(
            scrape
                .samples
                .iter()
                .any(|s| s.metric == *name || s.metric == base),
            "{name} missing from\n{text}"
        );
    }
    running.shutdown().await;
}
