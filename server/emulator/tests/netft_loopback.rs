//! The Net F/T driver against the emulated box over real loopback sockets: calibration from
//! READCALINFO and netftapi2.xml, exact readings, buffered mode, bias, and every fault knob —
//! the driver's counters match what the box injected, and a lost, duplicate, reordered or
//! stalled sample is never delivered as fresh. Each test streams for a fraction of a second.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use featherlift_cell::driver::{WrenchSample, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::{
    BiasMode, CountsPerUnit, CountsSource, NetFtConfig, NetFtCounters, NetFtError, NetFtSensor,
    StatusWord,
};
use featherlift_core::Wrench;
use featherlift_emulator::netft::{
    ConstantWrench, NetFtEmulator, NetFtEmulatorConfig, NetFtEmulatorStats,
};
use nalgebra::Vector3;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Exactly representable at 16 counts/N and 1000 counts/N·m.
fn load() -> Wrench {
    Wrench::new(
        Vector3::new(10.0, -20.5, -981.0625),
        Vector3::new(1.5, -2.25, 0.125),
    )
}

fn start(mutate_box: impl FnOnce(&mut NetFtEmulatorConfig)) -> NetFtEmulator {
    let mut config = NetFtEmulatorConfig::default();
    mutate_box(&mut config);
    NetFtEmulator::spawn(config, Box::new(ConstantWrench(load()))).unwrap()
}

fn sensor_config(emulator: &NetFtEmulator) -> NetFtConfig {
    let mut config = NetFtConfig::new(emulator.rdt_addr());
    config.local_address = "127.0.0.1:0".parse().unwrap();
    config.counts = CountsSource::Readcalinfo {
        port: emulator.tcp_addr().unwrap().port(),
    };
    config
}

fn connect(config: NetFtConfig) -> NetFtSensor {
    NetFtSensor::connect(config, Arc::new(MonotonicClock::new())).unwrap()
}

/// Polls every millisecond for `duration`, then stops the stream and drains what is in flight.
fn collect(sensor: &mut NetFtSensor, duration: Duration) -> Vec<WrenchSample> {
    let mut samples = Vec::new();
    let end = Instant::now() + duration;
    while Instant::now() < end {
        sensor.poll(&mut |s| samples.push(*s)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    sensor.stop().unwrap();
    std::thread::sleep(Duration::from_millis(30));
    sensor.poll(&mut |s| samples.push(*s)).unwrap();
    samples
}

fn assert_fresh_only(samples: &[WrenchSample]) {
    for pair in samples.windows(2) {
        let gap = pair[1].sequence.wrapping_sub(pair[0].sequence) as i32;
        assert!(
            gap >= 1,
            "sample {} delivered after {}",
            pair[1].sequence,
            pair[0].sequence
        );
        assert!(pair[1].timestamp_ns >= pair[0].timestamp_ns);
    }
}

fn run(
    box_faults: impl FnOnce(&mut NetFtEmulatorConfig),
    ms: u64,
) -> (NetFtCounters, NetFtEmulatorStats, Vec<WrenchSample>) {
    let emulator = start(|c| {
        c.faults.packets.seed = 7;
        box_faults(c);
    });
    let mut sensor = connect(sensor_config(&emulator));
    let samples = collect(&mut sensor, Duration::from_millis(ms));
    let counters = sensor.counters();
    drop(sensor);
    (counters, emulator.shutdown(), samples)
}

#[test]
fn readcalinfo_scale_gives_exact_readings_at_7000_hz() {
    let (c, e, samples) = run(|_| {}, 300);
    assert!(samples.len() > 1000, "{} samples in 300 ms", samples.len());
    assert_fresh_only(&samples);
    assert!(
        samples
            .iter()
            .all(|s| s.wrench_in_sensor == load() && s.status == 0)
    );
    assert_eq!(
        (c.lost, c.duplicates, c.reordered, c.malformed_datagrams),
        (0, 0, 0, 0)
    );
    assert_eq!(c.delivered, samples.len() as u64);
    assert_eq!(c.delivered, e.records_sent);
    assert_eq!(samples[0].sequence, 1);
}

#[test]
fn netftapi2_over_http_gives_the_same_scale() {
    let emulator = start(|c| {
        c.counts_per_force = 1_000_000;
        c.counts_per_torque = 1_000_000;
    });
    let mut config = sensor_config(&emulator);
    config.counts = CountsSource::Http {
        port: emulator.http_addr().unwrap().port(),
    };
    let sensor = connect(config);
    assert_eq!(
        sensor.counts_per_unit(),
        CountsPerUnit {
            counts_per_newton: 1e6,
            counts_per_newton_metre: 1e6
        }
    );
}

#[test]
fn lost_records_are_counted_from_sequence_gaps() {
    let (c, e, samples) = run(|c| c.faults.packets.loss_percent = 5.0, 300);
    assert!(e.records_lost > 20, "{e:?}");
    assert_fresh_only(&samples);
    // Every sequence number up to the last one received was either delivered or counted lost.
    assert_eq!(
        c.delivered + c.lost,
        u64::from(c.last_rdt_sequence.unwrap())
    );
    // Losses after the last received record cannot be seen.
    assert!(
        c.lost <= e.records_lost && c.lost + 3 >= e.records_lost,
        "{c:?} {e:?}"
    );
}

#[test]
fn duplicates_are_counted_and_dropped() {
    let (c, e, samples) = run(|c| c.faults.packets.duplicate_percent = 5.0, 300);
    assert!(e.records_duplicated > 20, "{e:?}");
    assert_eq!(c.duplicates, e.records_duplicated);
    assert_fresh_only(&samples);
    assert_eq!(c.lost, 0);
}

#[test]
fn reordered_records_are_counted_and_dropped() {
    let (c, e, samples) = run(|c| c.faults.packets.reorder_percent = 5.0, 300);
    assert!(e.records_reordered > 20, "{e:?}");
    // A record still held back when the stream stopped never arrives.
    assert!(
        c.reordered <= e.records_reordered && c.reordered + 1 >= e.records_reordered,
        "{c:?} {e:?}"
    );
    // A record that arrives after its successor is dropped, so it reads as lost.
    assert_eq!(c.lost, c.reordered);
    assert_fresh_only(&samples);
}

#[test]
fn a_stalled_sensor_delivers_nothing_until_it_resumes() {
    let (c, e, samples) = run(
        |c| {
            c.faults.stall_after_records = Some(700);
            c.faults.stall_ms = 120;
        },
        400,
    );
    assert_eq!(e.stalls, 1);
    assert_eq!(c.lost, 0);
    assert_fresh_only(&samples);
    let widest = samples
        .windows(2)
        .map(|p| p[1].timestamp_ns - p[0].timestamp_ns)
        .max()
        .unwrap();
    assert!(
        widest >= 100_000_000,
        "widest gap between samples {widest} ns"
    );
    let resumed = samples
        .windows(2)
        .find(|p| p[1].timestamp_ns - p[0].timestamp_ns == widest)
        .unwrap();
    assert_eq!(resumed[1].sequence, resumed[0].sequence + 1);
}

#[test]
fn saturation_is_reported_in_the_status_word() {
    let (c, _, samples) = run(|c| c.faults.saturate = true, 100);
    assert!(!samples.is_empty());
    assert!(samples.iter().all(|s| StatusWord(s.status).is_saturated()));
    assert_eq!(c.saturated, c.delivered);
    assert_eq!(c.first_fault_status, Some(0x8002_0000));
    // A load beyond the calibrated range saturates by itself.
    let (c, _, samples) = run(|c| c.force_range_n = 500.0, 100);
    assert_eq!(c.saturated, c.delivered);
    assert!(samples.iter().all(|s| s.wrench_in_sensor.force.z == -500.0));
}

#[test]
fn buffered_mode_carries_several_records_per_datagram() {
    let emulator = start(|c| c.buffered_records = 10);
    let mut config = sensor_config(&emulator);
    config.buffered = true;
    let mut sensor = connect(config);
    let samples = collect(&mut sensor, Duration::from_millis(200));
    let c = sensor.counters();
    assert_fresh_only(&samples);
    assert_eq!(c.lost, 0);
    assert_eq!(c.records, c.datagrams * 10, "{c:?}");
    assert!(samples.iter().all(|s| s.wrench_in_sensor == load()));
}

#[test]
fn software_bias_on_start_zeroes_the_constant_load() {
    let emulator = start(|_| {});
    let mut config = sensor_config(&emulator);
    config.bias = BiasMode::OnStart;
    config.bias_samples = 50;
    let mut sensor = connect(config);
    assert_eq!(sensor.bias(), Some(load()));
    let samples = collect(&mut sensor, Duration::from_millis(50));
    assert!(!samples.is_empty());
    assert!(samples.iter().all(|s| s.wrench_in_sensor == Wrench::ZERO));
}

#[test]
fn dropping_the_sensor_stops_the_stream() {
    let emulator = start(|_| {});
    let sensor = connect(sensor_config(&emulator));
    assert!(emulator.stats().streaming);
    drop(sensor);
    let end = Instant::now() + Duration::from_secs(1);
    while emulator.stats().streaming && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(!emulator.stats().streaming);
}

#[test]
fn no_sensor_means_no_data_after_the_retries() {
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut config = NetFtConfig::new(silent.local_addr().unwrap());
    config.counts = CountsSource::Config {
        counts_per_newton: 16.0,
        counts_per_newton_metre: 1000.0,
    };
    config.start_attempts = 3;
    config.start_wait_ms = 20;
    let err = NetFtSensor::connect(config, Arc::new(MonotonicClock::new())).unwrap_err();
    assert!(
        matches!(err, NetFtError::NoData { attempts: 3, .. }),
        "{err}"
    );
    let mut buf = [0u8; 16];
    // All three start requests reached the (silent) sensor.
    for _ in 0..3 {
        assert_eq!(silent.recv(&mut buf).unwrap(), 8);
    }
}

#[test]
fn a_restarted_stream_is_followed_not_dropped_as_reordered() {
    let emulator = start(|_| {});
    let mut sensor = connect(sensor_config(&emulator));
    let mut samples = Vec::new();
    let poll_for = |sensor: &mut NetFtSensor, samples: &mut Vec<WrenchSample>, ms: u64| {
        let end = Instant::now() + Duration::from_millis(ms);
        while Instant::now() < end {
            sensor.poll(&mut |s| samples.push(*s)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    poll_for(&mut sensor, &mut samples, 200);
    let before = samples.len();
    assert!(before > 1100, "{before}");
    sensor.restart().unwrap();
    poll_for(&mut sensor, &mut samples, 100);
    let c = sensor.counters();
    assert_eq!(
        (c.stream_restarts, c.reordered, c.duplicates),
        (1, 0, 0),
        "{c:?}"
    );
    let restart = samples.iter().rposition(|s| s.sequence == 1).unwrap();
    assert!(
        restart >= before - 5,
        "the new stream began at sample {restart} of {}",
        samples.len()
    );
    assert_fresh_only(&samples[restart..]);
    assert!(samples.len() - restart > 400);
}
