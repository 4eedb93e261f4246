//! The controlled stop when the hold-to-run enabling ends mid-motion (HG-6 stop category 1,
//! HG-2, HG-7), on the simulated cell with the 100 kg cabin panel on its fixture (~140 kg):
//!
//! - guided with a steady 15 N push and with a 25 N push (90 % of the speed limit), the enabling
//!   released mid-motion and, separately, lapsed (the heartbeats stop), the hand pushing on: the
//!   commanded speed rises at most by what the acceleration under way adds while it ramps out
//!   (`a0²/2j`, within `a0/j`), then never rises, and is zero within `a0/j + (v + a0²/2j)/a +
//!   a/j` plus five cycles; the stop shows as `supervisor.braking` and is counted; no Fmax or
//!   other protective stop trips, guiding stays selected;
//! - the hand keeps pushing after the stop (eased to 15 N): the arm never moves again by itself,
//!   not when the heartbeats come back either; only a new acquire moves it, and then from rest;
//! - guiding ended by command (`StopGuiding`) during a stop: the stop still completes in Idle.
//!
//! Prints the measured stop time, distance and peak external force of each stop:
//! `cargo test -p featherlift-cell --test cell control_sim_enabling_stop:: -- --nocapture`

use crate::control_support::{HOLDER, SimRig, external_n, panel_rig, push_at_tool, speed};
use featherlift_cell::control::{CellCommand, CellMode, CellSnapshot, GuidingSubMode};
use featherlift_core::Thresholds;
use featherlift_core::follow::FollowLaw;
use nalgebra::Vector3;

const CYCLE_S: f64 = 0.004;

#[derive(Debug, Clone, Copy)]
enum Loss {
    /// The operator lets go of the enabling (ReleaseEnable).
    Released,
    /// The heartbeats stop: the enabling lapses after 200 ms.
    Lapsed,
}

/// What one stop measured.
#[derive(Debug)]
struct Stop {
    /// Speed in the cycle before the stop began, m/s.
    speed_m_per_s: f64,
    cycles: usize,
    distance_m: f64,
    peak_force_n: f64,
}

fn assert_no_stop(s: &CellSnapshot, what: &str) {
    assert!(
        !matches!(
            s.mode,
            CellMode::ProtectiveStop { .. } | CellMode::Fault { .. }
        ),
        "{what}: {:?}",
        s.mode
    );
    assert_eq!(s.last_stop, None, "{what}: a protective stop latched");
}

fn assert_guiding(s: &CellSnapshot, what: &str) {
    assert_no_stop(s, what);
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{what}: {:?}",
        s.mode
    );
}

/// Starts guiding with the hand pushing `hand_n` and runs until at the S-curve's speed (within
/// 3 %) for 0.2 s.
fn guide_to_speed(rig: &mut SimRig, hand_n: Vector3<f64>) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    push_at_tool(rig, hand_n);
    let expected = FollowLaw::new(&Thresholds::default())
        .force_curve()
        .value(hand_n.norm());
    let mut steady = 0;
    let cycles = rig.run_enabled(HOLDER, 2500, |s| {
        assert_guiding(s, "accelerating");
        if (speed(s) - expected).abs() < 0.03 * expected {
            steady += 1;
        }
        steady >= 50
    });
    assert!(cycles < 2500, "never reached {expected} m/s");
}

/// Ends the enabling as `loss` says; returns the speed of the cycle before the stop began and
/// the cycles the loss took to take effect (a lapse: up to 200 ms after the last beat).
fn end_enabling(rig: &mut SimRig, loss: Loss) -> (f64, usize) {
    let mut v_before = speed(&rig.snapshot());
    if let Loss::Released = loss {
        rig.send(CellCommand::ReleaseEnable { holder_id: HOLDER })
            .unwrap();
    } // Lapsed: no more heartbeats from here on.
    let mut lost_after = 0;
    while rig.snapshot().supervisor.enabling {
        v_before = speed(&rig.snapshot());
        rig.run(1);
        lost_after += 1;
        assert!(lost_after < 100, "the enabling never ended");
    }
    assert!(
        rig.snapshot().supervisor.braking,
        "no controlled stop began"
    );
    (v_before, lost_after)
}

/// Runs the stop that began this cycle (from `v_loss`) to rest, checking every cycle; `during`
/// runs after each cycle (it may send commands). The speed rises at most by what the
/// acceleration under way adds while it ramps out at the jerk limit (`a0²/2j` within `a0/j`),
/// then never rises, and is zero within `a0/j + (v + a0²/2j)/a + a/j` plus five cycles.
fn run_stop(rig: &mut SimRig, v_loss: f64, mut during: impl FnMut(&mut SimRig, usize)) -> Stop {
    let t = Thresholds::default();
    let (a, j) = (t.linear_accel_max_m_per_s2, t.linear_jerk_max_m_per_s3);
    let at_loss = rig.snapshot();
    let stops_before = at_loss.counters.enabling_stops_completed;
    // The acceleration under way along the motion, from the twists of the last two cycles
    // (plus the one jerk step the first braking cycle may still have added).
    let a0 = ((speed(&at_loss) - v_loss) / CYCLE_S).max(0.0) + j * CYCLE_S;
    let rise_allowed = a0 * a0 / (2.0 * j);
    let ramp_out_cycles = (a0 / j / CYCLE_S).ceil() as usize;
    let bound_s = a0 / j + (v_loss + rise_allowed) / a + a / j + 5.0 * CYCLE_S;
    let p_loss = at_loss.base_from_tool.unwrap().translation.vector;
    let (mut previous, mut peak_force_n) = (speed(&at_loss), external_n(&at_loss));
    let mut cycles = 1;
    while speed(&rig.snapshot()) > 0.0 {
        during(rig, cycles);
        rig.run(1);
        cycles += 1;
        let s = rig.snapshot();
        assert_no_stop(&s, "braking");
        let v = speed(&s);
        assert!(
            v <= v_loss + rise_allowed + 1e-9,
            "cycle {cycles}: {v} m/s, above {v_loss} + {rise_allowed} m/s"
        );
        assert!(
            cycles <= ramp_out_cycles + 1 || v <= previous + 1e-12,
            "cycle {cycles}: the speed rose from {previous} to {v} m/s"
        );
        assert!(
            s.supervisor.braking || v == 0.0,
            "cycle {cycles}: not braking"
        );
        assert!(
            cycles as f64 * CYCLE_S <= bound_s,
            "not at rest after {cycles} cycles (bound {bound_s} s)"
        );
        previous = v;
        peak_force_n = peak_force_n.max(external_n(&s));
    }
    let rest = rig.snapshot();
    assert!(!rest.supervisor.braking);
    assert_eq!(rest.counters.enabling_stops_completed, stops_before + 1);
    let distance_m = (rest.base_from_tool.unwrap().translation.vector - p_loss).norm();
    eprintln!(
        "  standstill after {cycles} cycles = {:.3} s (bound {bound_s:.3} s), {:.1} mm, peak \
         external force {peak_force_n:.1} N (Fmax {})",
        cycles as f64 * CYCLE_S,
        distance_m * 1e3,
        t.force_max_n
    );
    Stop {
        speed_m_per_s: v_loss,
        cycles,
        distance_m,
        peak_force_n,
    }
}

/// The hand pushes on (eased to 15 N: a push near Fmax at standstill reads above it with the
/// noise of the simulated sensor and servo; 15 N would still move the arm if it were enabled):
/// nothing moves, not when the heartbeats come back either; a new acquire moves the arm again,
/// from rest (the first step within the acceleration limit).
fn never_resumes_by_itself(rig: &mut SimRig, hand_n: Vector3<f64>) {
    let held = rig.snapshot().commanded_joints_rad.unwrap();
    push_at_tool(rig, hand_n.normalize() * 15.0);
    rig.run(100);
    let refused = rig.send(CellCommand::EnablingHeartbeat { holder_id: HOLDER });
    assert!(refused.is_err(), "a heartbeat revived the enabling");
    rig.run(150);
    let s = rig.snapshot();
    assert_guiding(&s, "after the stop");
    assert_eq!(
        s.commanded_joints_rad.unwrap(),
        held,
        "moved without enabling"
    );
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    let mut first = None;
    rig.run_enabled(HOLDER, 50, |s| {
        first = first.or((speed(s) > 0.0).then(|| speed(s)));
        first.is_some()
    });
    let first = first.expect("moves again after the new acquire");
    let limit = Thresholds::default().linear_accel_max_m_per_s2 * CYCLE_S;
    assert!(first <= limit, "restarted at {first} m/s, not from rest");
}

/// Lets go, waits for rest under the enabling, and ends guiding.
fn finish(rig: &mut SimRig) {
    rig.sim.let_go();
    rig.run_enabled(HOLDER, 500, |s| s.commanded_twist_in_base.is_zero());
    rig.send(CellCommand::StopGuiding).unwrap();
    rig.run(50);
}

#[test]
fn losing_the_enabling_mid_motion_stops_the_panel_smoothly_without_a_protective_stop() {
    let mut rig = panel_rig(23, |_| {}, crate::control_support::fast_settings);
    let near_limit_n = 25.0;
    let runs = [
        (Vector3::new(0.0, 15.0, 0.0), Loss::Released),
        (Vector3::new(0.0, -15.0, 0.0), Loss::Lapsed),
        (Vector3::new(near_limit_n, 0.0, 0.0), Loss::Released),
        (Vector3::new(-near_limit_n, 0.0, 0.0), Loss::Lapsed),
    ];
    for (hand, loss) in runs {
        guide_to_speed(&mut rig, hand);
        let v0 = speed(&rig.snapshot());
        let (v_loss, lost_after) = end_enabling(&mut rig, loss);
        eprintln!(
            "{loss:?}, hand {:.0} N at {v0:.4} m/s ({v_loss:.4} m/s when the stop began, \
             {lost_after} cycles after the release / last beat):",
            hand.norm()
        );
        let stop = run_stop(&mut rig, v_loss, |s, _| {
            assert_guiding(&s.snapshot(), "braking")
        });
        // Moving when the enabling ended (at 15 N the S-curve gives 26 mm/s; the filtered push
        // wanders by about ±1.5 N around the hand's, the speed by about ±15 mm/s).
        assert!(stop.speed_m_per_s > 0.005, "{stop:?}: was not moving");
        assert!(stop.cycles > 1 && stop.distance_m > 0.0, "{stop:?}");
        assert!(stop.peak_force_n < Thresholds::default().force_max_n);
        never_resumes_by_itself(&mut rig, hand);
        finish(&mut rig);
    }
    // Guiding ended by command during the stop: the stop still completes (no instant halt).
    guide_to_speed(&mut rig, Vector3::new(0.0, 20.0, 0.0));
    let (v_loss, _) = end_enabling(&mut rig, Loss::Released);
    eprintln!("Released, hand 20 N at {v_loss:.4} m/s, StopGuiding 10 cycles into the stop:");
    let stop = run_stop(&mut rig, v_loss, |rig, cycle| {
        if cycle == 10 {
            rig.send(CellCommand::StopGuiding).unwrap();
        }
    });
    assert!(stop.cycles > 20 && stop.peak_force_n < Thresholds::default().force_max_n);
    assert_eq!(rig.snapshot().mode, CellMode::Idle);
}
