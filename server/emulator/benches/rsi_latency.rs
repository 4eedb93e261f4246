//! RSI reply latency, driver against emulator on loopback, as the robot sees it.
//!
//! `cargo bench -p featherlift-emulator --bench rsi_latency -- --duration-s 60 [--cycle-ms 4]`
//!
//! The emulated controller sends `<Rob>` every cycle; the driver (this thread, the way the cell
//! thread runs it) answers each with a small joint correction. Prints the send → reply latency
//! measured by the emulator (p50, p99, p99.9, max), its late count, and the driver's own
//! receive → send latency. Targets: p99.9 within 200 µs, no late reply.

#![allow(clippy::unwrap_used, clippy::expect_used)] // bench binary

use featherlift_cell::driver::{RobotCommand, RobotLink};
use featherlift_cell::drivers::rsi::{RsiConfig, RsiDriver};
use featherlift_cell::drivers::{LatencySummary, MonotonicClock};
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig, ServoPlant};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// RSI reply latency, driver against emulator on loopback, as the robot sees it.
#[derive(Debug, clap::Parser)]
struct Args {
    /// Seconds to measure.
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    duration_s: u64,
    /// Robot cycle, ms (4 or 12).
    #[arg(long, value_name = "MS", default_value_t = 4)]
    cycle_ms: u64,
    /// Passed by `cargo bench`; ignored.
    #[arg(long = "bench", hide = true)]
    _bench: bool,
}

fn print(label: &str, s: &LatencySummary) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "{label}: n={} p50={:.1}us p99={:.1}us p99.9={:.1}us max={:.1}us mean={:.1}us",
        s.count,
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.p999_ns),
        us(s.max_ns),
        us(s.mean_ns)
    );
}

fn main() {
    let Args {
        duration_s,
        cycle_ms,
        ..
    } = clap::Parser::parse();
    let config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), cycle_ms);
    let mut driver = RsiDriver::bind(config, Arc::new(MonotonicClock::new()), None).unwrap();
    let cycles = duration_s * 1000 / cycle_ms;
    let mut emu_config = KukaEmulatorConfig::new(driver.local_addr().unwrap());
    emu_config.cycle_ms = cycle_ms;
    emu_config.max_cycles = Some(cycles);
    emu_config.timeout_cycles = u32::MAX;
    let home = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];
    let emulator = KukaEmulator::spawn(emu_config, Box::new(ServoPlant::new(home, 0.008))).unwrap();
    println!("rsi_latency: {cycles} cycles of {cycle_ms} ms ({duration_s} s) on loopback");
    let start = Instant::now();
    let mut timeout = Duration::from_secs(2);
    let mut n = 0u64;
    while let Ok(state) = driver.wait_state(timeout) {
        let mut target = state.setpoint_joints_rad.unwrap_or(state.joints_rad);
        target[0] += 1e-3 * ((n as f64) * 0.01).sin();
        driver
            .send_command(&RobotCommand::JointTarget(target))
            .unwrap();
        n += 1;
        timeout = Duration::from_millis(200);
    }
    let stats = emulator.shutdown();
    let c = driver.counters();
    println!(
        "elapsed {:.1} s, outcome {:?}",
        start.elapsed().as_secs_f64(),
        stats.outcome
    );
    print("emulator send->reply", &stats.latency.summary());
    print("driver receive->send", &driver.reply_latency().summary());
    println!(
        "late={} max_late_consecutive={} stale_replies={} on_time={} cycles={} | driver: off_cycle_arrivals={} max_inter_arrival={:.2}ms",
        stats.late,
        stats.max_late_consecutive,
        stats.stale_replies,
        stats.replies_on_time,
        stats.cycles,
        c.inter_arrival_off_cycle,
        c.inter_arrival_max_ns as f64 / 1e6
    );
}
