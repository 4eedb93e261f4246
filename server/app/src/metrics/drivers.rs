//! The wire drivers' metrics (`featherlift_rsi_*`, `featherlift_netft_*`), from the counters the
//! drivers publish after every reply and every poll (read at scrape time). Present when the cell
//! runs the real drivers: on hardware and over the wire to the emulators.

use super::encode::{ConstHistogram, counter, gauge, gauge_f64, histogram};
use featherlift_cell::drivers::netft::NetFtCounters;
use featherlift_cell::drivers::published::{LATENCY_BUCKET_UPPER_NS, StatsReader};
use featherlift_cell::drivers::rsi::RsiStats;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::DescriptorEncoder;

/// Readers of the two drivers' published counters.
#[derive(Debug, Clone)]
pub struct DriverStats {
    /// The KUKA RSI driver.
    pub rsi: StatsReader<RsiStats>,
    /// The ATI Net F/T driver.
    pub netft: StatsReader<NetFtCounters>,
}

/// The drivers' counters as read at scrape time.
#[derive(Debug)]
pub struct DriverCollector {
    rsi: RsiStats,
    netft: NetFtCounters,
}

impl DriverCollector {
    /// Reads both drivers' newest published counters.
    pub fn read(stats: &DriverStats) -> Self {
        Self {
            rsi: stats.rsi.read(),
            netft: stats.netft.read(),
        }
    }
}

fn seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

fn to_i64(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

fn encode_rsi(enc: &mut DescriptorEncoder, s: &RsiStats) -> std::fmt::Result {
    let c = &s.counters;
    for (name, help, value) in [
        (
            "datagrams_received",
            "Datagrams read from the RSI socket, any sender",
            c.datagrams_received,
        ),
        (
            "foreign_dropped",
            "Datagrams from an address other than the robot's, dropped",
            c.foreign_dropped,
        ),
        (
            "malformed",
            "Datagrams that did not decode as a usable <Rob>",
            c.malformed,
        ),
        (
            "duplicate_ipoc",
            "<Rob> with the previous IPOC, not delivered again",
            c.duplicate_ipoc,
        ),
        (
            "stale_ipoc",
            "<Rob> with an IPOC below the previous one, not delivered",
            c.stale_ipoc,
        ),
        (
            "ipoc_step_irregular",
            "IPOC steps differing from the first step seen",
            c.ipoc_step_irregular,
        ),
        (
            "states_delivered",
            "Robot states handed to the cell",
            c.states_delivered,
        ),
        ("replies_sent", "<Sen> replies sent", c.replies_sent),
        (
            "unanswered_states",
            "States followed by a new <Rob> before they were answered",
            c.unanswered_states,
        ),
        ("send_errors", "Replies whose send failed", c.send_errors),
        (
            "inter_arrival_off_cycle",
            "Inter-arrival times outside cycle +- tolerance",
            c.inter_arrival_off_cycle,
        ),
        (
            "robot_delay_nonzero_cycles",
            "Cycles in which the robot reported a non-zero Delay",
            c.robot_delay_nonzero_cycles,
        ),
        ("stops_sent", "Stop replies sent", c.stops_sent),
    ] {
        counter(enc, &format!("featherlift_rsi_{name}"), help, value)?;
    }
    for (name, help, value) in [
        (
            "inter_arrival_max_seconds",
            "Longest inter-arrival time of robot states",
            c.inter_arrival_max_ns,
        ),
        (
            "reply_latency_last_seconds",
            "Last reply latency (receive to send)",
            c.reply_latency_last_ns,
        ),
        (
            "reply_latency_max_seconds",
            "Longest reply latency (receive to send)",
            c.reply_latency_max_ns,
        ),
    ] {
        gauge_f64(
            enc,
            &format!("featherlift_rsi_{name}"),
            help,
            seconds(value),
        )?;
    }
    for (name, help, value) in [
        (
            "ipoc_step",
            "The first IPOC step seen (4 on a KR C4 at 4 ms; 0: none yet)",
            c.ipoc_step.unwrap_or(0),
        ),
        (
            "robot_delay_last",
            "The robot's last reported Delay (late cycles at the controller)",
            c.robot_delay_last.unwrap_or(0),
        ),
        (
            "robot_delay_max",
            "The largest Delay the robot reported",
            c.robot_delay_max,
        ),
    ] {
        gauge(enc, &format!("featherlift_rsi_{name}"), help, to_i64(value))?;
    }
    let latency = ConstHistogram {
        buckets: LATENCY_BUCKET_UPPER_NS
            .iter()
            .map(|b| seconds(*b))
            .chain(std::iter::once(f64::INFINITY))
            .zip(s.reply_latency.counts.iter().copied())
            .collect(),
        sum: s.reply_latency.sum_ns as f64 / 1e9,
    };
    histogram(
        enc,
        "featherlift_rsi_reply_latency_seconds",
        "Reply latency, from the <Rob> received to the <Sen> sent",
        &latency,
    )
}

fn encode_netft(enc: &mut DescriptorEncoder, c: &NetFtCounters) -> std::fmt::Result {
    for (name, help, value) in [
        (
            "datagrams",
            "Datagrams received from the sensor",
            c.datagrams,
        ),
        (
            "malformed_datagrams",
            "Datagrams not a multiple of 36 bytes, dropped",
            c.malformed_datagrams,
        ),
        ("records", "RDT records decoded", c.records),
        ("delivered", "Records handed to the cell", c.delivered),
        (
            "lost",
            "Records missing from the sequence (sum of gaps)",
            c.lost,
        ),
        (
            "duplicates",
            "Records repeating the last rdt_sequence, dropped",
            c.duplicates,
        ),
        (
            "reordered",
            "Records older than the last one, dropped",
            c.reordered,
        ),
        (
            "nonzero_status",
            "Records with a non-zero status word",
            c.nonzero_status,
        ),
        ("saturated", "Records flagged saturated", c.saturated),
        (
            "start_requests",
            "RDT start requests sent",
            c.start_requests,
        ),
        (
            "stream_restarts",
            "Times the sequence started again from 1",
            c.stream_restarts,
        ),
        (
            "socket_errors",
            "Receive errors other than nothing-yet",
            c.socket_errors,
        ),
        (
            "unstamped_datagrams",
            "Datagrams without a kernel receive timestamp, stamped with the read's time",
            c.unstamped_datagrams,
        ),
    ] {
        counter(enc, &format!("featherlift_netft_{name}"), help, value)?;
    }
    for (name, help, value) in [
        (
            "first_fault_status",
            "The first non-zero status word seen (latched; 0: none)",
            u64::from(c.first_fault_status.unwrap_or(0)),
        ),
        (
            "last_rdt_sequence",
            "The last rdt_sequence accepted",
            u64::from(c.last_rdt_sequence.unwrap_or(0)),
        ),
        (
            "receive_buffer_bytes",
            "The socket receive buffer the kernel granted (0: unknown)",
            c.receive_buffer_bytes.unwrap_or(0),
        ),
    ] {
        gauge(
            enc,
            &format!("featherlift_netft_{name}"),
            help,
            to_i64(value),
        )?;
    }
    Ok(())
}

impl Collector for DriverCollector {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        encode_rsi(&mut enc, &self.rsi)?;
        encode_netft(&mut enc, &self.netft)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prometheus_client::registry::Registry;

    #[test]
    fn foreign_datagrams_dropped_on_the_rsi_socket_are_exported_by_name() {
        let mut rsi = RsiStats::default();
        rsi.counters.foreign_dropped = 17;
        rsi.counters.datagrams_received = 20;
        let mut registry = Registry::default();
        registry.register_collector(Box::new(DriverCollector {
            rsi,
            netft: NetFtCounters::default(),
        }));
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &registry).expect("encodes");
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines.contains(&"featherlift_rsi_foreign_dropped_total 17"),
            "{text}"
        );
        assert!(
            lines.contains(&"# TYPE featherlift_rsi_foreign_dropped counter"),
            "{text}"
        );
        assert!(
            lines.contains(&"featherlift_rsi_datagrams_received_total 20"),
            "{text}"
        );
    }
}
