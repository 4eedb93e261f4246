//! After warm-up, a robot cycle through the RSI driver (receive, decode, deliver, encode, reply)
//! and a Net F/T poll (receive, decode, scale, deliver) make no heap allocation: counted with a
//! counting global allocator (allocation-counter, thread-local counts) over real loopback sockets.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers, as clippy.toml allows in tests

use allocation_counter::{measure, opt_out};
use featherlift_cell::driver::{RobotCommand, RobotLink, WrenchSensor};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::netft::codec::{RECORD_BYTES, decode_request, encode_record};
use featherlift_cell::drivers::netft::{CountsSource, NetFtConfig, NetFtSensor, RdtRecord};
use featherlift_cell::drivers::rsi::{RsiConfig, RsiDriver};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn rob(ipoc: u64, a1: f64) -> String {
    format!(
        "<Rob Type=\"KUKA\"><RIst X=\"1.0\" Y=\"2.0\" Z=\"3.0\" A=\"0.0\" B=\"90.0\" C=\"0.0\"/>\
         <AIPos A1=\"{a1:.4}\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"90.0\" A6=\"0.0\"/>\
         <ASPos A1=\"0.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"90.0\" A6=\"0.0\"/>\
         <Delay D=\"0\"/><IPOC>{ipoc}</IPOC></Rob>"
    )
}

#[test]
fn rsi_cycle_does_not_allocate_after_warm_up() {
    let config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    let mut driver = RsiDriver::bind(config, Arc::new(MonotonicClock::new()), None).unwrap();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let to = driver.local_addr().unwrap();
    let packets: Vec<String> = (0..300)
        .map(|i| rob(1000 + 4 * i, i as f64 * 0.001))
        .collect();
    let mut reply = [0u8; 1024];
    let mut cycle = |i: usize, driver: &mut RsiDriver| {
        opt_out(|| {
            robot.send_to(packets[i].as_bytes(), to).unwrap();
        });
        let state = driver.wait_state(Duration::from_secs(2)).unwrap();
        let target = state.joints_rad.map(|q| q + 1e-4);
        driver
            .send_command(&RobotCommand::JointTarget(target))
            .unwrap();
        opt_out(|| {
            robot.recv_from(&mut reply).unwrap();
        });
    };
    for i in 0..20 {
        cycle(i, &mut driver);
    }
    let info = measure(|| {
        for i in 20..300 {
            cycle(i, &mut driver);
        }
    });
    assert_eq!(info.count_total, 0, "{info:?}");
    let c = driver.counters();
    assert_eq!(
        (c.states_delivered, c.replies_sent, c.malformed),
        (300, 300, 0)
    );
}

/// A fake sensor: answers the start request, then streams records until told to stop.
fn fake_sensor(stop: Arc<AtomicBool>) -> SocketAddr {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        let (len, client) = socket.recv_from(&mut buf).unwrap();
        assert!(decode_request(&buf[..len]).is_ok());
        let mut seq = 0u32;
        let mut out = [0u8; RECORD_BYTES];
        while !stop.load(Ordering::Relaxed) {
            seq += 1;
            let record = RdtRecord {
                rdt_sequence: seq,
                ft_sequence: seq,
                status: 0,
                counts: [16, 0, -16, 0, 1000, 0],
            };
            encode_record(&record, &mut out);
            let _ = socket.send_to(&out, client);
            std::thread::sleep(Duration::from_micros(200));
        }
    });
    addr
}

#[test]
fn netft_poll_does_not_allocate_after_warm_up() {
    let stop = Arc::new(AtomicBool::new(false));
    let mut config = NetFtConfig::new(fake_sensor(Arc::clone(&stop)));
    config.counts = CountsSource::Config {
        counts_per_newton: 16.0,
        counts_per_newton_metre: 1000.0,
    };
    config.local_address = "127.0.0.1:0".parse().unwrap();
    let mut sensor = NetFtSensor::connect(config, Arc::new(MonotonicClock::new())).unwrap();
    let mut fz_sum = 0.0;
    let mut poll = |sensor: &mut NetFtSensor| {
        let n = sensor
            .poll(&mut |s| fz_sum += s.wrench_in_sensor.force.z)
            .unwrap();
        opt_out(|| std::thread::sleep(Duration::from_millis(1)));
        n
    };
    for _ in 0..20 {
        poll(&mut sensor);
    }
    let mut delivered = 0;
    let info = measure(|| {
        for _ in 0..200 {
            delivered += poll(&mut sensor);
        }
    });
    stop.store(true, Ordering::Relaxed);
    assert_eq!(info.count_total, 0, "{info:?}");
    assert!(delivered > 100, "only {delivered} samples arrived");
    assert!(fz_sum < 0.0);
    assert_eq!(sensor.counters().lost, 0);
}

#[test]
fn counting_allocator_is_active() {
    let info = measure(|| {
        let v = std::hint::black_box(vec![1u8; 10]);
        drop(v);
    });
    assert_eq!(
        info.count_total, 1,
        "the counting allocator does not see allocations: {info:?}"
    );
}
