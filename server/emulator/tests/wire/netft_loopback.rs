//! The Net F/T driver against the emulated box over real loopback sockets: calibration from
//! READCALINFO and netftapi2.xml, exact readings, buffered mode, bias, and every fault knob —
//! the driver's counters match what the box injected, and a lost, duplicate, reordered or
//! stalled sample is never delivered as fresh. Each test streams for a fraction of a second.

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

/// Polls every millisecond for `duration`, then stops the stream, waits until the box has
/// stopped sending and drains what is in flight.
fn collect(
    sensor: &mut NetFtSensor,
    emulator: &NetFtEmulator,
    duration: Duration,
) -> Vec<WrenchSample> {
    let mut samples = Vec::new();
    let end = Instant::now() + duration;
    while Instant::now() < end {
        sensor.poll(&mut |s| samples.push(*s)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    sensor.stop().unwrap();
    let end = Instant::now() + Duration::from_secs(2);
    while emulator.stats().streaming && Instant::now() < end {
        sensor.poll(&mut |s| samples.push(*s)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(!emulator.stats().streaming, "the box ignored the stop");
    // Loopback delivery may finish in a deferred softirq: drain until quiet for 20 ms.
    let mut quiet_since = Instant::now();
    while quiet_since.elapsed() < Duration::from_millis(20) {
        if sensor.poll(&mut |s| samples.push(*s)).unwrap() > 0 {
            quiet_since = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    samples
}

/// Datagrams the kernel dropped at the sensor's socket (receive buffer full), from the `drops`
/// column of /proc/net/udp: the only loss a loopback link has besides the box's fault knobs.
fn kernel_drops(sensor: &NetFtSensor) -> u64 {
    let port = sensor.local_addr().unwrap().port();
    let local = format!("0100007F:{port:04X}");
    let table = std::fs::read_to_string("/proc/net/udp").unwrap();
    let line = table
        .lines()
        .find(|l| l.split_whitespace().nth(1) == Some(local.as_str()))
        .unwrap_or_else(|| panic!("no socket {local} in /proc/net/udp"));
    line.split_whitespace().last().unwrap().parse().unwrap()
}

/// What one streaming run left behind.
struct Run {
    c: NetFtCounters,
    e: NetFtEmulatorStats,
    samples: Vec<WrenchSample>,
    /// Datagrams dropped by the kernel at the sensor's socket.
    drops: u64,
}

impl Run {
    /// Records the box produced after the last one the driver saw: no later record reveals
    /// their gap.
    fn unseen_tail(&self) -> u64 {
        self.e.records - u64::from(self.c.last_rdt_sequence.unwrap())
    }

    /// The identities that hold whatever the scheduler does (one record per datagram): every
    /// datagram on the wire was received or dropped by the kernel; every received record was
    /// delivered or counted as a duplicate or reordered; every sequence number up to the last
    /// one seen was delivered or counted lost; nothing stale was delivered.
    fn assert_accounted(&self, wire_datagrams: u64) {
        let (c, e) = (&self.c, &self.e);
        assert_eq!(c.records + self.drops, wire_datagrams, "{c:?} {e:?}");
        assert_eq!(c.delivered + c.duplicates + c.reordered, c.records, "{c:?}");
        assert_eq!(
            c.delivered + c.lost,
            u64::from(c.last_rdt_sequence.unwrap()),
            "{c:?}"
        );
        assert_eq!(c.delivered, self.samples.len() as u64);
        assert_eq!(self.samples[0].sequence, 1);
        assert_fresh_only(&self.samples);
        if self.drops > 0 {
            eprintln!(
                "kernel dropped {} datagrams at the sensor socket",
                self.drops
            );
        }
    }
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

fn run(box_faults: impl FnOnce(&mut NetFtEmulatorConfig), ms: u64) -> Run {
    let emulator = start(|c| {
        c.faults.packets.seed = 7;
        box_faults(c);
    });
    let mut sensor = connect(sensor_config(&emulator));
    let samples = collect(&mut sensor, &emulator, Duration::from_millis(ms));
    let drops = kernel_drops(&sensor);
    let c = sensor.counters();
    drop(sensor);
    Run {
        c,
        e: emulator.shutdown(),
        samples,
        drops,
    }
}

#[test]
fn readcalinfo_scale_gives_exact_readings_at_7000_hz() {
    let r = run(|_| {}, 300);
    let (c, e) = (&r.c, &r.e);
    assert!(
        r.samples.len() > 1000,
        "{} samples in 300 ms",
        r.samples.len()
    );
    assert!(
        r.samples
            .iter()
            .all(|s| s.wrench_in_sensor == load() && s.status == 0)
    );
    r.assert_accounted(e.records_sent);
    assert_eq!(e.records_sent, e.records);
    assert_eq!(
        (c.duplicates, c.reordered, c.malformed_datagrams),
        (0, 0, 0)
    );
    // The box lost nothing: every gap is a kernel drop, and with none every record arrived.
    assert_eq!(c.lost + r.unseen_tail(), r.drops, "{c:?} {e:?}");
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
    let r = run(|c| c.faults.packets.loss_percent = 5.0, 300);
    let (c, e) = (&r.c, &r.e);
    assert!(e.records_lost > 20, "{e:?}");
    r.assert_accounted(e.records_sent);
    // Every record the box or the kernel dropped is a gap, but for those after the last one seen.
    assert_eq!(
        c.lost + r.unseen_tail(),
        e.records_lost + r.drops,
        "{c:?} {e:?}"
    );
}

#[test]
fn duplicates_are_counted_and_dropped() {
    let r = run(|c| c.faults.packets.duplicate_percent = 5.0, 300);
    let (c, e) = (&r.c, &r.e);
    assert!(e.records_duplicated > 20, "{e:?}");
    r.assert_accounted(e.records_sent + e.records_duplicated);
    // A kernel drop takes a single record (a gap), or one copy of a pair (one duplicate fewer,
    // no gap), or both copies (one gap, one duplicate fewer, two drops).
    assert_eq!(
        c.lost + r.unseen_tail() + (e.records_duplicated - c.duplicates),
        r.drops,
        "{c:?} {e:?}"
    );
}

#[test]
fn reordered_records_are_counted_and_dropped() {
    let r = run(|c| c.faults.packets.reorder_percent = 5.0, 300);
    let (c, e) = (&r.c, &r.e);
    assert!(e.records_reordered > 20, "{e:?}");
    assert_eq!(e.records, e.records_sent + e.records_reordered);
    // A record still held back when the stream stopped never goes on the wire.
    let wire = c.records + r.drops;
    let held_at_stop = e.records - wire;
    assert!(held_at_stop <= 1, "{c:?} {e:?} drops {}", r.drops);
    r.assert_accounted(wire);
    // A record that arrives after its successor is dropped, so it reads as lost, as does
    // every record the kernel dropped and the one held back at the stop.
    assert_eq!(
        c.lost + r.unseen_tail(),
        c.reordered + r.drops + held_at_stop,
        "{c:?} {e:?}"
    );
}

#[test]
fn a_stalled_sensor_delivers_nothing_until_it_resumes() {
    let r = run(
        |c| {
            c.faults.stall_after_records = Some(700);
            c.faults.stall_ms = 120;
        },
        400,
    );
    let (c, e) = (&r.c, &r.e);
    assert_eq!(e.stalls, 1);
    r.assert_accounted(e.records_sent);
    // The stall itself skips no sequence number.
    assert_eq!(c.lost + r.unseen_tail(), r.drops, "{c:?} {e:?}");
    let widest = r
        .samples
        .windows(2)
        .map(|p| p[1].timestamp_ns - p[0].timestamp_ns)
        .max()
        .unwrap();
    assert!(
        widest >= 100_000_000,
        "widest gap between samples {widest} ns"
    );
    let resumed = r
        .samples
        .windows(2)
        .find(|p| p[1].timestamp_ns - p[0].timestamp_ns == widest)
        .unwrap();
    let skipped = u64::from(resumed[1].sequence - resumed[0].sequence - 1);
    assert!(skipped <= r.drops, "{skipped} skipped at the resumption");
}

#[test]
fn saturation_is_reported_in_the_status_word() {
    let r = run(|c| c.faults.saturate = true, 100);
    assert!(!r.samples.is_empty());
    assert!(
        r.samples
            .iter()
            .all(|s| StatusWord(s.status).is_saturated())
    );
    assert_eq!(r.c.saturated, r.c.delivered);
    assert_eq!(r.c.first_fault_status, Some(0x8002_0000));
    // A load beyond the calibrated range saturates by itself.
    let r = run(|c| c.force_range_n = 500.0, 100);
    assert_eq!(r.c.saturated, r.c.delivered);
    assert!(
        r.samples
            .iter()
            .all(|s| s.wrench_in_sensor.force.z == -500.0)
    );
}

#[test]
fn buffered_mode_carries_several_records_per_datagram() {
    let emulator = start(|c| c.buffered_records = 10);
    let mut config = sensor_config(&emulator);
    config.buffered = true;
    let mut sensor = connect(config);
    let samples = collect(&mut sensor, &emulator, Duration::from_millis(200));
    let (c, drops) = (sensor.counters(), kernel_drops(&sensor));
    let e = emulator.stats();
    assert_fresh_only(&samples);
    assert_eq!(c.records, c.datagrams * 10, "{c:?}");
    assert_eq!(c.records + drops * 10, e.records_sent, "{c:?} {e:?}");
    let unseen_tail = e.records - u64::from(c.last_rdt_sequence.unwrap());
    assert_eq!(c.lost + unseen_tail, drops * 10, "{c:?} {e:?}");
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
    let samples = collect(&mut sensor, &emulator, Duration::from_millis(50));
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
    // Until `done`, whatever the scheduler does; a time limit only for a stream that never comes.
    let poll_until = |sensor: &mut NetFtSensor,
                      samples: &mut Vec<WrenchSample>,
                      done: &dyn Fn(&[WrenchSample]) -> bool| {
        let end = Instant::now() + Duration::from_secs(5);
        while !done(samples) {
            assert!(Instant::now() < end, "only {} samples", samples.len());
            sensor.poll(&mut |s| samples.push(*s)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    // More than the driver's reorder window, so only the restart rule can follow the new stream.
    poll_until(&mut sensor, &mut samples, &|s| s.len() > 1100);
    let before = samples.len();
    sensor.restart().unwrap();
    // Old records still in flight come first, then 400 of the new stream.
    poll_until(&mut sensor, &mut samples, &|s| {
        s[before..]
            .iter()
            .position(|x| x.sequence == 1)
            .is_some_and(|p| s.len() - (before + p) >= 400)
    });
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
    assert!(samples.len() - restart >= 400);
    assert!(c.lost <= kernel_drops(&sensor), "{c:?}");
}

/// Streams with the poller itself stalled (not polling) for `stall_ms` after 30 ms.
fn run_with_stalled_poller(receive_buffer_ms: u32, stall_ms: u64) -> Run {
    let emulator = start(|_| {});
    let mut config = sensor_config(&emulator);
    config.receive_buffer_ms = receive_buffer_ms;
    let mut sensor = connect(config);
    let mut samples = collect_for(&mut sensor, 30);
    std::thread::sleep(Duration::from_millis(stall_ms));
    samples.extend(collect(&mut sensor, &emulator, Duration::from_millis(50)));
    let drops = kernel_drops(&sensor);
    let c = sensor.counters();
    drop(sensor);
    Run {
        c,
        e: emulator.shutdown(),
        samples,
        drops,
    }
}

fn collect_for(sensor: &mut NetFtSensor, ms: u64) -> Vec<WrenchSample> {
    let mut samples = Vec::new();
    let end = Instant::now() + Duration::from_millis(ms);
    while Instant::now() < end {
        sensor.poll(&mut |s| samples.push(*s)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    samples
}

#[test]
fn with_the_os_default_buffer_a_stalled_poller_loses_records_in_the_kernel_all_counted() {
    // Linux's default buffer holds ~256 small datagrams: ~36 ms at 7 kHz.
    let r = run_with_stalled_poller(0, 150);
    assert!(r.drops > 0, "{:?}", r.c);
    r.assert_accounted(r.e.records_sent);
    assert_eq!(r.c.lost + r.unseen_tail(), r.drops, "{:?} {:?}", r.c, r.e);
}

#[test]
fn the_sized_receive_buffer_rides_out_a_100_ms_stall_of_the_poller() {
    let r = run_with_stalled_poller(NetFtConfig::new(DEFAULT_ADDR).receive_buffer_ms, 100);
    let granted = r.c.receive_buffer_bytes.unwrap();
    // 250 ms at 7 kHz at 1 KiB a datagram, unless net.core.rmem_max caps it (not as root).
    let rmem_max: u64 = std::fs::read_to_string("/proc/sys/net/core/rmem_max")
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(
        granted >= 1750 * 1024 || granted == 2 * rmem_max,
        "granted {granted} B"
    );
    r.assert_accounted(r.e.records_sent);
    assert_eq!((r.drops, r.c.lost + r.unseen_tail()), (0, 0), "{:?}", r.c);
}

const DEFAULT_ADDR: std::net::SocketAddr = std::net::SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    49152,
));
