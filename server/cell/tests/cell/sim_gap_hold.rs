//! Robot states lost while the technician guides the 100 kg cabin panel on its fixture (~140 kg
//! on the sensor) at 4-30 mm/s: the gap (12-16 ms) is longer than the hold rule (2 cycles +
//! 0.5 ms), so the cell stops the motion, as it must on doubt about the robot's data (RT-3),
//! with the jerk-limited controlled stop (`control::braking`), never a step to zero.
//!
//! The robot held the last target through the lost cycles (HOLDON): the cell reads that from
//! the next state's late-reply count, steps on from the target the robot held, and its inertial
//! feed-forward runs that executed reference through the servo model (`control::holdon`, from the
//! commanded twist only, never fitted to the measurement). The stop's own deceleration is at most
//! the acceleration limit (0.5 m/s², 70 N on 140 kg, reached through the jerk limit), and is fed
//! forward too. No Fmax latch; guiding takes up again from rest while the enabling is held and
//! the hand pushes on. (An instant hold, a step of the command to zero, would decelerate the load
//! by up to `v / τ`, ~117 N at 10 mm/s, and latch Fmax.)
//!
//! Prints what the cell read around each gap (peak |F| before and after, the stop's cycles, the
//! largest change of the commanded speed in one cycle): `cargo test -p featherlift-cell --test
//! sim_gap_hold -- --nocapture`

use crate::control_support::{
    HOLDER, SimRig, external_n, fast_settings, panel_rig, push_at_tool, speed,
};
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
    /// The peak external force from the gap until the stop reached rest, N.
    peak_stopping_n: f64,
    /// Cycles from the gap until the commanded speed was zero.
    stop_cycles: usize,
    /// The largest change of the commanded speed from one cycle to the next, m/s.
    largest_speed_step_m_per_s: f64,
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
    let (mut peak_after_n, mut stop_cycles, mut n) = (0.0_f64, None, 0);
    let mut peak_stopping_n = 0.0_f64;
    let (mut previous, mut largest_speed_step_m_per_s) = (speed_before_m_per_s, 0.0_f64);
    let mut speed_after_m_per_s = 0.0_f64;
    rig.run_enabled(HOLDER, 300, |s| {
        assert_no_stop(s, "after the gap");
        peak_after_n = peak_after_n.max(external_n(s));
        largest_speed_step_m_per_s = largest_speed_step_m_per_s.max((speed(s) - previous).abs());
        previous = speed(s);
        n += 1;
        if stop_cycles.is_none() {
            peak_stopping_n = peak_stopping_n.max(external_n(s));
            if speed(s) == 0.0 {
                stop_cycles = Some(n);
            }
        }
        if stop_cycles.is_some() {
            speed_after_m_per_s = speed_after_m_per_s.max(speed(s));
        }
        n >= 300
    });
    Gap {
        speed_before_m_per_s,
        peak_before_n,
        peak_after_n,
        peak_stopping_n,
        stop_cycles: stop_cycles.unwrap_or(0),
        largest_speed_step_m_per_s,
        speed_after_m_per_s,
    }
}

#[test]
fn states_lost_while_guiding_the_panel_at_speed_brake_without_a_false_fmax() {
    let thresholds = featherlift_core::Thresholds::default();
    let (accel_max, force_max_n) = (thresholds.linear_accel_max_m_per_s2, thresholds.force_max_n);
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
            "{lost} states lost at {:.1} mm/s (hand {:.1} N): stopped in {} cycles, largest speed \
             step {:.2} mm/s per cycle, peak external force {:.1} N before, {:.1} N while stopping, \
             {:.1} N in the 300 cycles after the gap; {} cycles with a held cycle's feed-forward",
            gap.speed_before_m_per_s * 1e3,
            hand_n.norm(),
            gap.stop_cycles,
            gap.largest_speed_step_m_per_s * 1e3,
            gap.peak_before_n,
            gap.peak_stopping_n,
            gap.peak_after_n,
            s.counters.held_cycle_feedforward_cycles
        );
        assert!(gap.stop_cycles >= 2, "the gap did not brake: {gap:?}");
        // One late state, one controlled stop for it, run to rest (no instant hold).
        assert_eq!(s.counters.robot_late_holds, 1, "{:?}", s.counters);
        assert_eq!(s.counters.data_stops, 1, "{:?}", s.counters);
        assert_eq!(s.counters.data_stops_completed, 1, "{:?}", s.counters);
        assert!(
            s.counters.held_cycle_feedforward_cycles > 0,
            "{:?}",
            s.counters
        );
        // No step in the commanded velocity: at most the acceleration limit over one cycle.
        assert!(
            gap.largest_speed_step_m_per_s <= accel_max * 0.004 + 1e-9,
            "a step in the command: {gap:?}"
        );
        // The stop reads as no push: below Fmax with the hand still pushing.
        assert!(gap.peak_stopping_n < force_max_n, "{gap:?}");
        assert!(
            gap.speed_after_m_per_s > 0.5 * gap.speed_before_m_per_s,
            "guiding did not take up again: {gap:?}"
        );
    }
}
