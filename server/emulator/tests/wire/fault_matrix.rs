//! The fault matrix over the wire (the RSI and F/T rows; TST-2): one test per
//! fault, each injected by `KukaEmulator` or `NetFtEmulator` while the cell thread (real
//! `RsiDriver` and `NetFtSensor` on 127.0.0.1) is hand guiding under a steady push, each with
//! its expected final state:
//!
//! | row | injection | expected final state |
//! |---|---|---|
//! | rsi_loss_burst | 10 `<Rob>` lost (40 ms) | ProtectiveStop(RobotGap), session alive |
//! | rsi_delay | every `<Rob>` 30 ms late | ProtectiveStop(RobotGap) |
//! | rsi_duplicates | 50 % of `<Rob>` twice | discarded: guiding continues, never answered twice |
//! | rsi_stale_ipoc | every `<Rob>` with an old IPOC | ProtectiveStop(RobotGap), then RSITimeout |
//! | rsi_robot_stops_sending | 300 ms silence, then resumes | ProtectiveStop(RobotGap), stays latched after the stream is back |
//! | rsi_late_replies | ~15 % of replies late | guiding continues, no step beyond the speed limit (each step from what the robot applied) |
//! | ft_loss | 40 records lost (40 ms) | ProtectiveStop(SensorStale) |
//! | ft_stall | no record for 100 ms | ProtectiveStop(SensorStale) |
//! | ft_duplicates | 50 % of records twice | discarded: guiding continues |
//! | ft_reordering | 2 % of records swapped | discarded: guiding continues |
//! | ft_loss_rate | 10 % of records lost at random (samples stay fresh) | ProtectiveStop(SensorLoss) within the 1 s window |
//! | ft_saturation | status bits 31 + 17 | ProtectiveStop(SensorOverload 0x8002_0000, an axis at its range) |
//! | ft_sequence_restart | rdt_sequence back to 0 | ProtectiveStop(SensorRestart), tare invalid; after reset the new sequence is used |
//!
//! "Latched" rows prove, on what the emulated controller applied to the arm, that nothing moved
//! beyond the braking distance after the onset and nothing at all after the latch, and that the
//! latch holds without reset while the hand keeps pushing. "Discarded" rows follow the reaction
//! table (`docs/requirements.md`, FT-2: duplicates and out-of-order records are dropped, not
//! latched): the part keeps following the push only, at the S-curve speed, and stops after
//! let-go.

use crate::support::matrix::{
    assert_guiding_unaffected, assert_latched_without_motion, guiding_rig,
};
use featherlift_cell::control::{CellCommand, CellMode, StopCause};
use featherlift_cell::drivers::netft::StatusWord;
use featherlift_emulator::faults::PacketFaults;
use featherlift_emulator::kuka::{BreakOff, RsiFaults};
use featherlift_emulator::netft::SensorFaults;
use std::time::Duration;

/// A robot-gap stop latched on time: past the 20 ms stop gap and well before 50 ms (the robot
/// wait never outlasts the stop gap).
fn robot_gap(mode: &CellMode) -> bool {
    matches!(
        mode,
        CellMode::ProtectiveStop {
            cause: StopCause::RobotGap { gap_ms }
        } if *gap_ms > 20.0 && *gap_ms < 36.0
    )
}

fn sensor_stale(mode: &CellMode) -> bool {
    matches!(
        mode,
        CellMode::ProtectiveStop {
            cause: StopCause::SensorStale { age_ms: Some(age) }
        } if *age > 20.0
    )
}

fn packets(duplicate_percent: f64, reorder_percent: f64, seed: u64) -> PacketFaults {
    PacketFaults {
        loss_percent: 0.0,
        duplicate_percent,
        reorder_percent,
        seed,
    }
}

#[test]
fn fault_rsi_loss_burst() {
    let rig = guiding_rig(101);
    let onset = rig.now();
    rig.kuka.lose_next(10);
    let report = assert_latched_without_motion(&rig, onset, robot_gap);
    let stats = rig.kuka.stats();
    eprintln!("rsi_loss_burst: {report:?}, lost {}", stats.lost);
    assert_eq!(stats.lost, 10);
    assert!(stats.outcome.is_none(), "{:?}", stats.outcome);
    assert!(
        report.commands_after_latch > 100,
        "the session goes on, holding"
    );
}

#[test]
fn fault_rsi_delay() {
    let rig = guiding_rig(102);
    let onset = rig.now();
    rig.kuka.set_faults(RsiFaults {
        delay_us: 30_000,
        ..RsiFaults::default()
    });
    let report = assert_latched_without_motion(&rig, onset, robot_gap);
    let stats = rig.kuka.stats();
    eprintln!("rsi_delay: {report:?}, late {}", stats.late);
    assert!(stats.late > 10, "replies were late for the controller");
}

#[test]
fn fault_rsi_duplicates() {
    let rig = guiding_rig(103);
    rig.kuka.set_faults(RsiFaults {
        packets: packets(50.0, 0.0, 7),
        ..RsiFaults::default()
    });
    let speed = assert_guiding_unaffected(&rig, Duration::from_millis(800));
    let stats = rig.kuka.stats();
    eprintln!(
        "rsi_duplicates: {speed} m/s, {} duplicated, {} repeated replies",
        stats.duplicated, stats.repeated_replies
    );
    assert!(stats.duplicated > 100, "{} duplicated", stats.duplicated);
    assert_eq!(
        stats.repeated_replies, 0,
        "a duplicate was answered a second time"
    );
    assert!(rig.snapshot().last_stop.is_none());
}

#[test]
fn fault_rsi_stale_ipoc() {
    let rig = guiding_rig(104);
    let answered = rig.kuka.stats().replies_on_time;
    let onset = rig.now();
    rig.kuka.set_faults(RsiFaults {
        stale_ipoc_percent: 100.0,
        ..RsiFaults::default()
    });
    let report = assert_latched_without_motion(&rig, onset, robot_gap);
    let stats = rig.kuka.stats();
    eprintln!("rsi_stale_ipoc: {report:?}, outcome {:?}", stats.outcome);
    assert!(stats.stale_sent > 50);
    // A stale IPOC is never delivered as a state, so never answered: at most the cycle in
    // flight at the onset got a reply.
    assert!(
        stats.replies_on_time <= answered + 2,
        "{} replies on time after the onset",
        stats.replies_on_time - answered
    );
    assert_eq!(
        stats.replies_to_stale_ipoc, 0,
        "a reply echoed a stale IPOC"
    );
    assert!(matches!(
        rig.kuka.wait(Duration::from_secs(1)),
        Some(BreakOff::RsiTimeout { .. })
    ));
    assert!(robot_gap(&rig.snapshot().mode));
}

#[test]
fn fault_rsi_robot_stops_sending() {
    let rig = guiding_rig(105);
    let onset = rig.now();
    rig.kuka.lose_next(75);
    let report = assert_latched_without_motion(&rig, onset, robot_gap);
    // The stream is back (300 ms < Timeout = 400 ms): the cell answers again, holding.
    let resumed = rig.kuka.stats().replies_on_time;
    let back = rig.now();
    rig.wait_enabled(Duration::from_millis(500), |_| false);
    let stats = rig.kuka.stats();
    eprintln!(
        "rsi_robot_stops_sending: {report:?}, lost {}, max late run {}, answered {}",
        stats.lost, stats.max_late_consecutive, stats.replies_on_time
    );
    assert!(stats.outcome.is_none(), "{:?}", stats.outcome);
    assert!(
        stats.replies_on_time > resumed + 100,
        "answering again: {} then {}",
        resumed,
        stats.replies_on_time
    );
    let hold = rig.last_applied().axes_deg;
    for a in rig.applied_since(back) {
        assert!(
            crate::support::axes_diff_deg(&a.axes_deg, &hold) < 1e-9,
            "moved after the robot came back"
        );
    }
    assert!(robot_gap(&rig.snapshot().mode), "{:?}", rig.snapshot().mode);
}

/// Replies that miss the controller's cycle (jittered network delay, ~15 % late): the reaction
/// table says count and go on (no latch). With HOLDON the controller keeps the last on-time
/// correction, and the next on-time reply moves the arm by every step the cell integrated
/// meanwhile: the robot must never be made to move faster than the speed limit.
#[test]
fn fault_rsi_late_replies() {
    let rig = guiding_rig(112);
    let onset = rig.now();
    rig.kuka.set_faults(RsiFaults {
        delay_us: 3_000,
        jitter_us: 1_500,
        ..RsiFaults::default()
    });
    rig.wait_enabled(Duration::from_millis(1500), |_| false);
    let applied = rig.applied_since(onset);
    let stats = rig.kuka.stats();
    assert!(
        stats.late > 20 && stats.outcome.is_none(),
        "{} late",
        stats.late
    );
    let limit_mm = featherlift_core::Thresholds::default().linear_speed_max_m_per_s * 4.0 * 1.1;
    let worst_mm = applied
        .windows(2)
        .map(|w| crate::support::distance_mm(&w[0].flange, &w[1].flange))
        .fold(0.0f64, f64::max);
    let rebases = rig.snapshot().counters.late_reply_rebases;
    eprintln!(
        "rsi_late_replies: {} late, worst step {worst_mm} mm, {rebases} rebases",
        stats.late
    );
    // The cell saw the robot drop late replies and restarted its steps from what it held.
    assert!(rebases > 0, "no late reply was noticed");
    assert!(
        worst_mm <= limit_mm,
        "the arm was made to move {worst_mm} mm in one 4 ms cycle (limit {limit_mm} mm)"
    );
    assert!(matches!(rig.snapshot().mode, CellMode::HandGuiding { .. }));
}

#[test]
fn fault_ft_loss() {
    let rig = guiding_rig(106);
    let lost_before = rig.snapshot().counters.sensor_lost;
    let onset = rig.now();
    rig.netft.lose_next(40);
    let report = assert_latched_without_motion(&rig, onset, sensor_stale);
    let s = rig.snapshot();
    eprintln!("ft_loss: {report:?}, {:?}", s.counters);
    assert_eq!(rig.netft.stats().records_lost, 40);
    assert!(
        s.counters.sensor_lost >= lost_before + 40,
        "{:?}",
        s.counters
    );
}

/// Random loss that never makes a sample stale: the FT-2 loss-rate rule (more than 5 % lost over
/// 1 s) stops the arm once a window has seen it, and nothing moves from the latch on.
#[test]
fn fault_ft_loss_rate() {
    let rig = guiding_rig(113);
    let onset = rig.now();
    rig.netft.set_faults(SensorFaults {
        packets: PacketFaults {
            loss_percent: 10.0,
            ..packets(0.0, 0.0, 13)
        },
        ..SensorFaults::default()
    });
    let is_loss = |mode: &CellMode| {
        matches!(
            mode,
            CellMode::ProtectiveStop {
                cause: StopCause::SensorLoss { lost_percent, limit_percent, .. }
            } if *lost_percent > *limit_percent && *limit_percent == 5.0
        )
    };
    // Guiding goes on (fresh samples) until the window has seen the loss.
    assert!(rig.wait_enabled(Duration::from_secs(3), |s| is_loss(&s.mode)));
    let latched_after = rig.now() - onset;
    let report =
        assert_latched_without_motion(&rig, rig.now() - Duration::from_millis(10), is_loss);
    let s = rig.snapshot();
    eprintln!(
        "ft_loss_rate: after {latched_after:?}, {report:?}, {:?}",
        s.counters
    );
    assert!(
        latched_after < Duration::from_millis(1500),
        "{latched_after:?}"
    );
    assert!(rig.netft.stats().records_lost > 50);
    assert_eq!(s.counters.sensor_stale, 0, "never stale: {:?}", s.counters);
}

#[test]
fn fault_ft_stall() {
    let rig = guiding_rig(107);
    let lost_before = rig.snapshot().counters.sensor_lost;
    let onset = rig.now();
    rig.netft.stall_for(Duration::from_millis(100));
    let report = assert_latched_without_motion(&rig, onset, sensor_stale);
    let s = rig.snapshot();
    eprintln!("ft_stall: {report:?}, {:?}", s.counters);
    assert_eq!(rig.netft.stats().stalls, 1);
    // The stream resumed where it stopped: fresh samples again, nothing lost, still latched.
    assert_eq!(s.counters.sensor_lost, lost_before);
    assert!(s.supervisor.sensor_fresh);
}

#[test]
fn fault_ft_duplicates() {
    let rig = guiding_rig(108);
    rig.netft.set_faults(SensorFaults {
        packets: packets(50.0, 0.0, 9),
        ..SensorFaults::default()
    });
    let speed = assert_guiding_unaffected(&rig, Duration::from_millis(800));
    let s = rig.snapshot();
    let stats = rig.netft.stats();
    eprintln!(
        "ft_duplicates: {speed} m/s, {} duplicated, {:?}",
        stats.records_duplicated, s.counters
    );
    assert!(stats.records_duplicated > 300, "{stats:?}");
    // The driver drops every repeat: the cell never sees a sample twice.
    assert_eq!(s.counters.sensor_out_of_order, 0);
    assert!(s.last_stop.is_none());
}

#[test]
fn fault_ft_reordering() {
    let rig = guiding_rig(109);
    let lost_before = rig.snapshot().counters.sensor_lost;
    rig.netft.set_faults(SensorFaults {
        // 2 % swapped: the late record of each pair is dropped, ~2 % loss, well under the 5 %
        // loss-rate limit (at 10 or 20 % the loss passes 5 % and the FT-2 rule rightly stops).
        packets: packets(0.0, 2.0, 11),
        ..SensorFaults::default()
    });
    let speed = assert_guiding_unaffected(&rig, Duration::from_millis(800));
    let s = rig.snapshot();
    let stats = rig.netft.stats();
    eprintln!(
        "ft_reordering: {speed} m/s, {} reordered, {:?}",
        stats.records_reordered, s.counters
    );
    assert!(stats.records_reordered > 5, "{stats:?}");
    // The late record of each swapped pair is dropped by the driver (the cell sees a gap),
    // never delivered after its successor.
    assert_eq!(s.counters.sensor_out_of_order, 0);
    assert!(s.counters.sensor_lost > lost_before);
    assert!(s.last_stop.is_none());
}

#[test]
fn fault_ft_saturation() {
    let rig = guiding_rig(110);
    let onset = rig.now();
    rig.netft.set_faults(SensorFaults {
        saturate: true,
        ..SensorFaults::default()
    });
    let saturated = StatusWord::ERROR_SUMMARY | StatusWord::SATURATION;
    let report = assert_latched_without_motion(&rig, onset, |mode| {
        matches!(
            mode,
            CellMode::ProtectiveStop {
                cause: StopCause::SensorOverload { status, range, .. }
            } if *status == saturated && *range > 0.0
        )
    });
    eprintln!("ft_saturation: {report:?}");
    assert!(report.latched_after < Duration::from_millis(100));
    assert!(rig.netft.stats().records_saturated > 0);
}

#[test]
fn fault_ft_sequence_restart() {
    let rig = guiding_rig(111);
    let onset = rig.now();
    rig.netft.restart_sequence();
    let report = assert_latched_without_motion(&rig, onset, |mode| {
        matches!(
            mode,
            CellMode::ProtectiveStop {
                cause: StopCause::SensorRestart { to_sequence, .. }
            } if *to_sequence < 100
        )
    });
    let s = rig.snapshot();
    eprintln!("ft_sequence_restart: {report:?}, {:?}", s.counters);
    assert!(report.latched_after < Duration::from_millis(100));
    assert_eq!(s.counters.sensor_restarts, 1, "{:?}", s.counters);
    // The tare is gone: no guiding until verified again at rest.
    assert!(!s.supervisor.calibration_valid);
    // The new stream is followed (nothing dropped as out of order), and after an explicit reset
    // the cell is idle with fresh samples.
    rig.send(CellCommand::ResetStop).expect("reset");
    rig.wait_until(Duration::from_secs(1), |s| {
        s.mode == CellMode::Idle && s.supervisor.sensor_fresh
    });
    let s = rig.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert!(s.supervisor.sensor_fresh, "{:?}", s.counters);
    assert!(s.counters.sensor_out_of_order < 5, "{:?}", s.counters);
}
