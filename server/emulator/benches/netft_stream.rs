//! Net F/T streaming, driver against emulator on loopback at the full 7000 Hz.
//!
//! `cargo bench -p featherlift-emulator --bench netft_stream -- --duration-s 60 [--poll-ms 4]`
//!
//! The driver is polled every `--poll-ms` (the robot cycle, as the cell thread does). Prints the
//! records the box sent, what the driver delivered, and its lost / duplicate / reordered counts.
//! Target: no drop.

#![allow(clippy::unwrap_used, clippy::expect_used)] // bench binary

use featherlift_cell::driver::{CellClock, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor};
use featherlift_core::Wrench;
use featherlift_emulator::netft::{ConstantWrench, NetFtEmulator, NetFtEmulatorConfig};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Net F/T RDT stream, driver against emulator on loopback.
#[derive(Debug, clap::Parser)]
struct Args {
    /// Seconds to measure.
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    duration_s: u64,
    /// Driver poll period, ms (the robot cycle, as the cell thread polls).
    #[arg(long, value_name = "MS", default_value_t = 4)]
    poll_ms: u64,
    /// Passed by `cargo bench`; ignored.
    #[arg(long = "bench", hide = true)]
    _bench: bool,
}

fn main() {
    let Args {
        duration_s,
        poll_ms,
        ..
    } = clap::Parser::parse();
    let emulator = NetFtEmulator::spawn(
        NetFtEmulatorConfig::default(),
        Box::new(ConstantWrench(Wrench::ZERO)),
    )
    .unwrap();
    let mut config = NetFtConfig::new(emulator.rdt_addr());
    config.local_address = "127.0.0.1:0".parse().unwrap();
    config.counts = CountsSource::Readcalinfo {
        port: emulator.tcp_addr().unwrap().port(),
    };
    let clock = Arc::new(MonotonicClock::new());
    let mut sensor = NetFtSensor::connect(config, clock.clone()).unwrap();
    println!("netft_stream: 7000 Hz for {duration_s} s, polled every {poll_ms} ms, on loopback");
    let start = Instant::now();
    let end = start + Duration::from_secs(duration_s);
    let mut next = start;
    let mut max_batch = 0usize;
    // Age of the newest sample right after each poll: what the cell would see.
    let mut max_age_ns = 0u64;
    while Instant::now() < end {
        let n = sensor.poll(&mut |_| {}).unwrap();
        max_batch = max_batch.max(n);
        if let Some(last) = sensor.counters().last_sample_ns {
            max_age_ns = max_age_ns.max(clock.now_ns().saturating_sub(last));
        }
        next += Duration::from_millis(poll_ms);
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    sensor.stop().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    sensor.poll(&mut |_| {}).unwrap();
    let c = sensor.counters();
    let e = emulator.shutdown();
    let secs = start.elapsed().as_secs_f64();
    println!(
        "box sent {} records ({:.0}/s); driver delivered {} ({:.0}/s), lost={} duplicates={} reordered={} malformed={} max_batch={} max_sample_age={:.2}ms",
        e.records_sent,
        e.records_sent as f64 / secs,
        c.delivered,
        c.delivered as f64 / secs,
        c.lost,
        c.duplicates,
        c.reordered,
        c.malformed_datagrams,
        max_batch,
        max_age_ns as f64 / 1e6
    );
    println!(
        "drops (box sent - driver delivered) = {}",
        e.records_sent.saturating_sub(c.delivered)
    );
}
