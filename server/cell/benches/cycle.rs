//! Cycle-time percentiles of the cell thread.
//!
//! The cell runs on the simulated KR 300 with the 46 kg unit at the Omega191's 7 kHz, calibrated
//! and in hand guiding with a virtual hand pushing, while another thread reads snapshots as fast
//! as it can. The time measured is the cell's own work per cycle: from the robot state's arrival
//! to the command leaving (sensor poll, commands, supervisor, follow law, limits, IK, send,
//! snapshot and recording), as the cell reports it. Run: `cargo bench -p featherlift-cell --bench cycle`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/control_support/mod.rs"]
mod control_support;

use control_support::{HOLDER, SimRig, calibrate, declare_inertia, tool_origin_in_payload};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode};
use featherlift_cell::sim::HandAction;
use nalgebra::Vector3;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

const CYCLES: usize = 60_000;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let index = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[index]
}

fn main() {
    // With the controller's tape on, drained every 4 cycles (16 ms of robot time; the server's
    // recorder drains every 20 ms of wall time, and this loop runs faster than real time).
    let taped = |c: &mut featherlift_cell::control::CellConfig| {
        control_support::fast_settings(c);
        c.tape_capacity = 4096;
    };
    let rig = SimRig::adjusted(
        Some("onboard_unit_46kg.toml"),
        0.6,
        false,
        23,
        7000.0,
        taped,
    );
    let mut rig = calibrate(rig);
    declare_inertia(&mut rig);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::Free,
        speed_scale: 1.0,
    })
    .unwrap();
    let point = tool_origin_in_payload(&rig);
    let stop = Arc::new(AtomicBool::new(false));
    let reads = Arc::new(AtomicU64::new(0));
    let reader = {
        let (handle, stop, reads) = (rig.handle.clone(), stop.clone(), reads.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                std::hint::black_box(handle.snapshot());
                reads.fetch_add(1, Ordering::Relaxed);
            }
        })
    };
    // As the cell thread does: SCHED_FIFO and locked memory when the system allows it.
    let setup = featherlift_cell::control::thread::configure_realtime(Some(80), true);
    println!(
        "real-time set-up: SCHED_FIFO {:?}, memory locked {}, {:?}",
        setup.fifo_priority, setup.memory_locked, setup.warnings
    );
    let mut times = Vec::with_capacity(CYCLES);
    let started = Instant::now();
    let mut drained = Vec::with_capacity(8192);
    let mut tape = Vec::with_capacity(8192);
    // The calibration above ran with nobody draining the tape: its losses are not this loop's.
    rig.handle.drain_tape(&mut tape, usize::MAX);
    let lost_before = rig.snapshot().counters.tape_lost;
    for i in 0..CYCLES {
        if i % 1000 == 0 {
            // Push back and forth so the arm keeps moving inside its workspace.
            let sign = if (i / 1000) % 2 == 0 { 1.0 } else { -1.0 };
            let hand = HandAction::Wrench {
                point_in_load_m: point,
                force_in_base_n: Vector3::new(16.0 * sign, 8.0 * sign, 0.0),
                torque_in_base_n_m: Vector3::zeros(),
            };
            rig.sim
                .set_hand(hand, Some(Duration::from_secs(3)))
                .unwrap();
        }
        if i % 25 == 0 {
            let _ = rig
                .handle
                .submit(CellCommand::EnablingHeartbeat { holder_id: HOLDER });
        }
        rig.cell.cycle();
        times.push(rig.cell.last_compute_us());
        if i % 500 == 499 {
            drained.clear();
            rig.handle.drain_recording(&mut drained, 8192);
        }
        if i % 4 == 3 {
            tape.clear();
            rig.handle.drain_tape(&mut tape, usize::MAX);
        }
    }
    let wall = started.elapsed();
    stop.store(true, Ordering::Relaxed);
    reader.join().unwrap();
    let s = rig.snapshot();
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "ended in {:?} ({:?})",
        s.mode,
        s.last_stop
    );
    times.sort_by(f64::total_cmp);
    println!(
        "cell cycle compute time over {CYCLES} guiding cycles (46 kg unit, 7 kHz F/T, snapshot reader running, tape on: {} entries lost):",
        s.counters.tape_lost - lost_before
    );
    println!(
        "  p50 {:.1} us   p99 {:.1} us   p99.9 {:.1} us   max {:.1} us",
        percentile(&times, 0.5),
        percentile(&times, 0.99),
        percentile(&times, 0.999),
        times[times.len() - 1]
    );
    println!(
        "  snapshot reads by the other thread: {} ({:.0} per cycle); late cycles (> 1 ms): {}; wall {:.1} s for {:.0} s simulated",
        reads.load(Ordering::Relaxed),
        reads.load(Ordering::Relaxed) as f64 / CYCLES as f64,
        s.counters.late_cycles,
        wall.as_secs_f64(),
        CYCLES as f64 * 0.004
    );
}
