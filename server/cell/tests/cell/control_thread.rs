//! The dedicated cell thread behind `spawn_cell`: commands are answered (or refused with a
//! reason) while the thread runs on its own, snapshots and the recording ring are readable from
//! other threads, and `shutdown` commands standstill and stops the thread.

use crate::control_support::{cell_config_for, kr300};
use featherlift_cell::control::thread::configure_realtime;
use featherlift_cell::control::{CellCommand, CellMode, RefusalCode, spawn_cell};
use featherlift_cell::driver::RobotLink;
use featherlift_cell::sim::{Pacing, SimCell, SimConfig, SimParts};
use std::time::{Duration, Instant};

#[test]
fn a_spawned_cell_answers_commands_publishes_snapshots_and_shuts_down_to_standstill() {
    let mut sim = SimConfig::new(kr300(), None, None, 0.05);
    sim.pacing = Pacing::Realtime;
    sim.sensor.sample_rate_hz = 2000.0;
    let mut config = cell_config_for(&sim);
    config.realtime_priority = Some(10);
    let SimParts {
        link,
        sensor,
        control,
        ..
    } = SimCell::new(sim, 4).unwrap();
    let cycle = link.cycle();
    let handle = spawn_cell(Box::new(link), Box::new(sensor), config).unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while handle.snapshot().mode == CellMode::Disconnected && Instant::now() < deadline {
        std::thread::sleep(cycle);
    }
    assert_eq!(handle.snapshot().mode, CellMode::Idle);
    // The handle tells what the thread's real-time set-up achieved, as a thread of its own here
    // would get it (granted where the system allows SCHED_FIFO, else refused with a reason).
    let probe = std::thread::spawn(|| configure_realtime(Some(10), false))
        .join()
        .unwrap();
    let achieved = handle.realtime().expect("the thread has started");
    assert_eq!(achieved.fifo_priority, probe.fifo_priority, "{achieved:?}");
    assert_eq!(achieved.warnings.is_empty(), probe.fifo_priority.is_some());
    // Answers come back from the thread: one accepted, one refused with its reason.
    let ack = handle
        .command(CellCommand::AcquireEnable { holder_id: 3 })
        .unwrap();
    assert_eq!(ack.mode, CellMode::Idle);
    let refusal = handle
        .command(CellCommand::AcquireEnable { holder_id: 4 })
        .unwrap_err();
    assert_eq!(refusal.code, RefusalCode::EnablingHeldByOther);
    assert!(refusal.message.contains('3'), "{}", refusal.message);
    // Invalid arguments never reach the thread.
    let bad = handle
        .command(CellCommand::StartUnload {
            duration_s: f64::NAN,
        })
        .unwrap_err();
    assert_eq!(bad.code, RefusalCode::InvalidArgument);
    std::thread::sleep(Duration::from_millis(200));
    let s = handle.snapshot();
    assert!(s.counters.cycles > 10 && s.joints_rad.is_some() && s.raw_wrench_in_sensor.is_some());
    let mut recorded = Vec::new();
    assert!(handle.drain_recording(&mut recorded, 10_000) > 10);
    assert!(
        recorded
            .windows(2)
            .all(|w| w[1].robot_sequence > w[0].robot_sequence)
    );
    // A stop from any clone latches.
    handle.clone().command(CellCommand::ProtectiveStop).unwrap();
    assert!(matches!(
        handle.snapshot().mode,
        CellMode::ProtectiveStop { .. }
    ));
    let before = control.truth().target_joints_rad;
    handle.shutdown();
    let after = control.truth();
    assert_eq!(after.target_joints_rad, before, "standstill at shutdown");
}
