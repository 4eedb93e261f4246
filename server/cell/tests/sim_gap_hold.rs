//! Robot states lost while the technician guides the 100 kg cabin panel on its fixture (~140 kg
//! on the sensor) at 4-30 mm/s: the gap (12-16 ms) is longer than the hold rule (2 cycles +
//! 0.5 ms), so the cell holds at once, as it must on doubt about the robot's data (RT-3).
//!
//! The robot held the last target through the lost cycles (HOLDON) and the cell's hold then
//! drops the command to zero: the position servo (first-order lag τ) decelerates the load by up
//! to `v / τ`, ~140 N at 10 mm/s, and the sensor reads that as a push in the direction of
//! motion. The cell models both (`control::stall`: the held cycles, then the dropped command),
//! so the hold's own jolt is not a push: no Fmax latch, and guiding takes up again from rest
//! while the enabling is held and the hand pushes on. A real push or collision shows in full in every other
//! direction, and along the jolt beyond its modelled size.
//!
//! Not covered (known limit): faster than an axis can decelerate with the servo (`v / τ` above
//! its acceleration limit: A3 at 1.25 rad/s² near 20 mm/s along base x in this pose, A1 at
//! 1.6 rad/s² near 40 mm/s along y) the axes brake at their limits, the load's deceleration
//! leaves the modelled direction and the stop latches (Fmax or Mmax): safe, but a stop.
//!
//! Prints what the cell read around each gap: `cargo test -p featherlift-cell --test
//! sim_gap_hold -- --nocapture`

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod control_support;

use control_support::{HOLDER, SimRig, external_n, fast_settings, panel_rig, push_at_tool, speed};
use featherlift_cell::control::{CellCommand, CellMode, CellSnapshot, GuidingSubMode};
use nalgebra::Vector3;

fn assert_no_stop(s: &CellSnapshot, what: &str) {
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }) && s.last_stop.is_none(),
        "{what}: {:?}, last stop {:?}",
        s.mode,
        s.last_stop
    );
}

/// What one gap did.
#[derive(Debug)]
struct Gap {
    speed_before_m_per_s: f64,
    peak_before_n: f64,
    peak_after_n: f64,
    held_cycles: usize,
    /// The fastest commanded speed once guiding took up again, m/s.
    speed_after_m_per_s: f64,
}

/// Guides with `hand_n` until at speed, then loses `lost` states and runs 300 cycles more.
fn guide_and_lose(rig: &mut SimRig, hand_n: Vector3<f64>, lost: u32) -> Gap {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    push_at_tool(rig, hand_n);
    let mut peak_before_n = 0.0_f64;
    let mut last_speed = 0.0;
    let mut steady = 0;
    rig.run_enabled(HOLDER, 2500, |s| {
        assert_no_stop(s, "accelerating");
        peak_before_n = peak_before_n.max(external_n(s));
        steady = if (speed(s) - last_speed).abs() < 1e-5 && speed(s) > 0.001 {
            steady + 1
        } else {
            0
        };
        last_speed = speed(s);
        steady >= 50
    });
    let speed_before_m_per_s = speed(&rig.snapshot());
    assert!(
        speed_before_m_per_s > 0.001,
        "never at speed with {hand_n:?}: {speed_before_m_per_s} m/s"
    );
    rig.sim.lose_next_states(lost);
    let (mut peak_after_n, mut held_cycles, mut n) = (0.0_f64, 0, 0);
    let mut speed_after_m_per_s = 0.0_f64;
    rig.run_enabled(HOLDER, 300, |s| {
        assert_no_stop(s, "after the gap");
        peak_after_n = peak_after_n.max(external_n(s));
        held_cycles += usize::from(speed(s) == 0.0);
        if held_cycles > 0 {
            speed_after_m_per_s = speed_after_m_per_s.max(speed(s));
        }
        n += 1;
        n >= 300
    });
    Gap {
        speed_before_m_per_s,
        peak_before_n,
        peak_after_n,
        held_cycles,
        speed_after_m_per_s,
    }
}

#[test]
fn states_lost_while_guiding_the_panel_at_speed_hold_without_a_false_fmax() {
    for (seed, hand_n, lost) in [
        (31, Vector3::new(13.3, 0.0, 0.0), 2),
        (32, Vector3::new(0.0, -14.0, 0.0), 2),
        (33, Vector3::new(0.0, 15.0, 0.0), 3),
        (35, Vector3::new(0.0, 0.0, 13.5), 2),
        (36, Vector3::new(0.0, -10.0, -10.0), 2),
    ] {
        let mut rig = panel_rig(seed, |_| {}, fast_settings);
        let gap = guide_and_lose(&mut rig, hand_n, lost);
        let s = rig.snapshot();
        eprintln!(
            "{lost} states lost at {:.1} mm/s (hand {:.1} N): held {} cycles, peak external \
             force {:.1} N before, {:.1} N after; {} jolt cycles modelled",
            gap.speed_before_m_per_s * 1e3,
            hand_n.norm(),
            gap.held_cycles,
            gap.peak_before_n,
            gap.peak_after_n,
            s.counters.stall_jolt_cycles
        );
        assert!(gap.held_cycles >= 1, "the gap did not hold: {gap:?}");
        // The one late state is the one hold counted (the simulated clock has no other).
        assert_eq!(s.counters.robot_late_holds, 1, "{:?}", s.counters);
        assert!(
            gap.peak_after_n < gap.peak_before_n + 3.0,
            "the hold's jolt shows: {gap:?}"
        );
        assert!(
            gap.speed_after_m_per_s > 0.5 * gap.speed_before_m_per_s,
            "guiding did not take up again: {gap:?}"
        );
    }
}
