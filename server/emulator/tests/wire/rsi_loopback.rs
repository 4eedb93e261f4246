//! The RSI driver against the emulated KUKA controller over real loopback sockets, with every
//! fault knob: the driver's counters match what the emulator injected, a duplicate or stale IPOC
//! is never delivered as a fresh state, and the controller-side semantics (HOLDON, clamping,
//! AXISCORRMON, RSITimeout, Stop, relative mode) hold. Each test runs well under a second.

use featherlift_cell::driver::{LinkError, RobotCommand, RobotLink, RobotState};
use featherlift_cell::drivers::MonotonicClock;
use featherlift_cell::drivers::rsi::{CorrectionMode, RsiConfig, RsiCounters, RsiDriver};
use featherlift_emulator::kuka::{
    BreakOff, KukaEmulator, KukaEmulatorConfig, KukaStats, ServoPlant,
};
use std::net::UdpSocket;
use std::sync::Arc;
use std::time::{Duration, Instant};

const HOME_DEG: [f64; 6] = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];

fn driver(mutate: impl FnOnce(&mut RsiConfig)) -> RsiDriver {
    let mut config = RsiConfig::new("127.0.0.1:0".parse().unwrap(), 4);
    mutate(&mut config);
    RsiDriver::bind(config, Arc::new(MonotonicClock::new()), None).unwrap()
}

fn emulator(
    driver: &RsiDriver,
    cycles: u64,
    mutate: impl FnOnce(&mut KukaEmulatorConfig),
) -> KukaEmulator {
    let mut config = KukaEmulatorConfig::new(driver.local_addr().unwrap());
    config.max_cycles = Some(cycles);
    mutate(&mut config);
    KukaEmulator::spawn(config, Box::new(ServoPlant::new(HOME_DEG, 0.0))).unwrap()
}

/// Answers every state with `policy` until the session has ended (the emulator reports its
/// outcome) and nothing is left in flight; returns the states seen. The end is the robot's
/// break-off, never a quiet gap, which a scheduling stall on a loaded machine can fake.
fn run(
    driver: &mut RsiDriver,
    emulator: &KukaEmulator,
    mut policy: impl FnMut(usize, &RobotState) -> Option<RobotCommand>,
) -> Vec<RobotState> {
    let mut states: Vec<RobotState> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        // Everything was sent before the outcome was set: a quiet wait after it drains the rest.
        let ended = emulator.outcome().is_some();
        match driver.wait_state(Duration::from_millis(50)) {
            Ok(state) => {
                if let Some(previous) = states.last() {
                    assert!(
                        state.sequence > previous.sequence,
                        "IPOC {} delivered after {}",
                        state.sequence,
                        previous.sequence
                    );
                }
                if let Some(command) = policy(states.len(), &state) {
                    driver.send_command(&command).unwrap();
                }
                states.push(state);
            }
            Err(LinkError::Timeout { .. }) if ended => return states,
            Err(LinkError::Timeout { .. }) => {
                assert!(Instant::now() < deadline, "the session never ended");
            }
            Err(LinkError::Malformed { .. }) => {}
            Err(e) => panic!("{e}"),
        }
    }
}

fn finish(emulator: KukaEmulator) -> KukaStats {
    emulator.wait(Duration::from_secs(5));
    emulator.shutdown()
}

fn hold(_: usize, _: &RobotState) -> Option<RobotCommand> {
    Some(RobotCommand::Hold)
}

#[test]
fn clean_session_follows_joint_targets_in_absolute_mode() {
    let mut d = driver(|_| {});
    let e = emulator(&d, 60, |_| {});
    let step_rad = 1e-3;
    let states = run(&mut d, &e, |i, s| {
        let mut target = s.setpoint_joints_rad.unwrap();
        target[0] += step_rad * (i as f64 + 1.0).min(20.0);
        Some(RobotCommand::JointTarget(target))
    });
    let stats = finish(e);
    let c = d.counters();
    assert_eq!(stats.outcome, Some(BreakOff::Finished));
    assert_eq!(states.len() as u64, stats.sent);
    assert_eq!((c.states_delivered, c.replies_sent), (60, 60));
    assert_eq!(
        (
            c.duplicate_ipoc,
            c.stale_ipoc,
            c.foreign_dropped,
            c.malformed,
            c.ipoc_step_irregular
        ),
        (0, 0, 0, 0, 0)
    );
    assert_eq!(c.ipoc_step, Some(4));
    assert_eq!(states[0].sequence, 4_208_637_172);
    // The arm followed: 20 mrad on A1 in degrees, through the ideal servo.
    let expected_deg = (20.0 * step_rad).to_degrees();
    assert!(
        (stats.applied_correction[0] - expected_deg).abs() < 1e-6,
        "{:?}",
        stats.applied_correction
    );
    let last = states.last().unwrap();
    assert!(
        (last.joints_rad[0] - 20.0 * step_rad).abs() < 1e-5,
        "{:?}",
        last.joints_rad
    );
    // Every reply reached the robot: on time, or (on a loaded machine) late; only the very last
    // one can miss the emulator's final deadline.
    assert!(
        stats.replies_on_time + stats.stale_replies + 1 >= c.replies_sent,
        "{stats:?}"
    );
}

fn faulty(
    cycles: u64,
    set: impl FnOnce(&mut KukaEmulatorConfig),
) -> (RsiCounters, KukaStats, Vec<RobotState>) {
    let mut d = driver(|_| {});
    let e = emulator(&d, cycles, |c| {
        c.faults.packets.seed = 42;
        set(c);
    });
    let states = run(&mut d, &e, hold);
    (d.counters(), finish(e), states)
}

#[test]
fn duplicated_datagrams_are_counted_and_not_delivered_twice() {
    let (c, e, states) = faulty(120, |c| c.faults.packets.duplicate_percent = 20.0);
    assert!(e.duplicated > 5, "{e:?}");
    assert_eq!(c.duplicate_ipoc, e.duplicated);
    assert_eq!(states.len() as u64, 120);
    assert_eq!(c.stale_ipoc, 0);
}

#[test]
fn lost_datagrams_show_as_irregular_ipoc_steps_and_late_cycles() {
    let (c, e, states) = faulty(120, |c| c.faults.packets.loss_percent = 15.0);
    assert!(e.lost > 5, "{e:?}");
    assert_eq!(states.len() as u64, 120 - e.lost);
    assert!(
        c.ipoc_step_irregular >= 1 && c.ipoc_step_irregular <= e.lost,
        "{c:?} {e:?}"
    );
    assert!(e.late >= e.lost, "every lost <Rob> is a late cycle: {e:?}");
    // The robot reports its late count back (Delay D), and the driver sees it.
    assert!(
        c.robot_delay_nonzero_cycles >= 1 && c.robot_delay_max >= 1,
        "{c:?}"
    );
    assert!(states.iter().any(|s| s.late_reply_count.unwrap_or(0) > 0));
}

#[test]
fn reordered_datagrams_are_stale_and_dropped() {
    let (c, e, _) = faulty(120, |c| c.faults.packets.reorder_percent = 10.0);
    assert!(e.reordered > 3, "{e:?}");
    assert_eq!(c.stale_ipoc, e.reordered);
    assert!(e.late >= e.reordered);
}

#[test]
fn stale_ipocs_are_dropped_and_the_cycle_goes_late() {
    let (c, e, states) = faulty(120, |c| c.faults.stale_ipoc_percent = 10.0);
    assert!(e.stale_sent > 3, "{e:?}");
    assert_eq!(c.stale_ipoc, e.stale_sent);
    assert_eq!(states.len() as u64, 120 - e.stale_sent);
    assert!(e.late >= e.stale_sent);
}

#[test]
fn delay_and_jitter_show_in_the_inter_arrival_statistics() {
    let (c, e, _) = faulty(80, |c| {
        c.faults.delay_us = 1_500;
        c.faults.jitter_us = 1_200;
    });
    assert_eq!(e.outcome, Some(BreakOff::Finished));
    assert!(c.inter_arrival_off_cycle >= 5, "{c:?}");
    assert!(c.inter_arrival_max_ns > 4_500_000, "{c:?}");
}

#[test]
fn datagrams_from_other_addresses_are_dropped_and_counted() {
    let mut d = driver(|c| c.robot_address = Some("127.0.0.1".parse().unwrap()));
    let intruder = UdpSocket::bind("127.0.0.2:0").unwrap();
    let to = d.local_addr().unwrap();
    for i in 0..5 {
        let rob = format!(
            "<Rob Type=\"KUKA\"><AIPos A1=\"9\" A2=\"9\" A3=\"9\" A4=\"9\" A5=\"9\" A6=\"9\"/><IPOC>{}</IPOC></Rob>",
            9_000_000_000u64 + i
        );
        intruder.send_to(rob.as_bytes(), to).unwrap();
    }
    let e = emulator(&d, 30, |_| {});
    let states = run(&mut d, &e, hold);
    finish(e);
    let c = d.counters();
    assert_eq!(c.foreign_dropped, 5);
    assert_eq!(states.len(), 30);
    assert!(states.iter().all(|s| s.sequence < 9_000_000_000));
}

#[test]
fn silence_breaks_off_with_rsi_timeout_after_timeout_late_cycles() {
    let mut d = driver(|_| {});
    let e = emulator(&d, 1_000, |c| c.timeout_cycles = 10);
    // Answer 20 cycles, then stop answering.
    let states = run(&mut d, &e, |i, _| (i < 20).then_some(RobotCommand::Hold));
    let stats = finish(e);
    assert_eq!(
        stats.outcome,
        Some(BreakOff::RsiTimeout { late_replies: 10 })
    );
    // 20 answered, then 10 unanswered (fewer if a reply just before the silence was late too).
    assert!((27..=30).contains(&states.len()), "{}", states.len());
    // The robot counted up its Delay while we were silent.
    assert!(states.last().unwrap().late_reply_count >= Some(7));
    assert_eq!(d.counters().unanswered_states, states.len() as u64 - 21);
}

#[test]
fn corrections_are_clamped_like_axiscorr_and_break_off_like_axiscorrmon() {
    let mut d = driver(|_| {});
    let e = emulator(&d, 40, |c| {
        c.axis_upper_deg = [2.0; 6];
        c.axis_monitor_deg = [100.0; 6];
    });
    run(&mut d, &e, |_, s| {
        let mut target = s.setpoint_joints_rad.unwrap();
        target[1] += 5f64.to_radians();
        Some(RobotCommand::JointTarget(target))
    });
    let stats = finish(e);
    assert_eq!(stats.outcome, Some(BreakOff::Finished));
    assert!(stats.clamped_cycles >= 30, "{stats:?}");
    assert!((stats.applied_correction[1] - 2.0).abs() < 1e-9);
    assert!((stats.measured_axes_deg[1] - (-88.0)).abs() < 1e-9);

    let mut d = driver(|_| {});
    let e = emulator(&d, 400, |c| c.axis_monitor_deg = [3.0; 6]);
    let states = run(&mut d, &e, |_, s| {
        let mut target = s.setpoint_joints_rad.unwrap();
        target[2] -= 4f64.to_radians();
        Some(RobotCommand::JointTarget(target))
    });
    let stats = finish(e);
    assert!(
        matches!(stats.outcome, Some(BreakOff::AxisCorrMon { axis: 3, .. })),
        "{:?}",
        stats.outcome
    );
    assert!(states.len() < 10);
}

#[test]
fn stop_ends_the_session() {
    let mut d = driver(|_| {});
    let e = emulator(&d, 1_000, |_| {});
    // Stop from cycle 10 on, until the robot ends the session (a Stop that arrives late on a
    // loaded machine is not honoured, so keep sending it).
    let states = run(&mut d, &e, |i, _| {
        Some(if i >= 10 {
            RobotCommand::Stop
        } else {
            RobotCommand::Hold
        })
    });
    let stats = finish(e);
    assert_eq!(stats.outcome, Some(BreakOff::Stopped));
    assert!((11..20).contains(&states.len()), "{}", states.len());
    assert_eq!(d.counters().stops_sent, states.len() as u64 - 10);
}

#[test]
fn relative_mode_sends_increments_and_zero_when_holding() {
    let mut d = driver(|c| c.correction_mode = CorrectionMode::Relative);
    let e = emulator(&d, 40, |c| c.correction_mode = CorrectionMode::Relative);
    let mut target = None;
    run(&mut d, &e, |i, s| {
        let t = target.get_or_insert(s.setpoint_joints_rad.unwrap());
        if i < 10 {
            t[0] += 0.5f64.to_radians();
            Some(RobotCommand::JointTarget(*t))
        } else {
            Some(RobotCommand::Hold)
        }
    });
    let stats = finish(e);
    // 10 increments of 0.5° integrate to 5°, and holding sent zeros so it stayed there. A late
    // reply during the increments repeats the last one (HOLDON): the relative-mode hazard.
    let a1 = stats.applied_correction[0];
    assert!(
        a1 >= 5.0 - 1e-6 && a1 <= 5.0 + 0.5 * stats.late as f64 + 1e-6,
        "{a1} with {} late",
        stats.late
    );
    assert_eq!(stats.last_correction, [0.0; 6]);
}

#[test]
fn twelve_ms_simulator_style_with_ipoc_step_one_and_empty_first_frame() {
    let mut d = driver(|c| c.cycle_ms = 12);
    let e = emulator(&d, 20, |c| {
        c.cycle_ms = 12;
        c.ipoc_step = Some(1);
        c.simulator_style = true;
        c.empty_first_frame = true;
    });
    let states = run(&mut d, &e, hold);
    finish(e);
    let c = d.counters();
    assert_eq!(states.len(), 20);
    assert_eq!((c.ipoc_step, c.malformed), (Some(1), 1));
    assert_eq!(d.cycle(), Duration::from_millis(12));
}
