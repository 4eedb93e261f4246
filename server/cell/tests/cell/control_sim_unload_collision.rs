//! A 45 N collision during gravity unload is latched within 3 cycles: at the unload's start (the
//! first cycle of the ramp and ten cycles in), and half way down the ramp; along the unload's
//! motion (down, with gravity), against it and across it. The hand-over itself never trips the
//! check: the steepest ramp the API allows (5 s for the 100 kg panel, 370 N/s at its middle),
//! eased to a pause half way (its clock slows over a second) and resumed, on the simulation's fastening (2·10⁶ N/m) and on one ten times
//! softer, whose support lags the ramp ten times longer.
//!
//! The check is on the change, over 100 ms, of the payload force the ramp does not account for
//! (`control::unloading`): nothing fitted, so a collision cannot be explained away; the absolute
//! limits (80 N across gravity, the support 150 N off the ramp) stay beside it.
//! `cargo test -p featherlift-cell --test cell control_sim_unload_collision -- --nocapture`

use crate::control_sim_unload::seated_and_fastened;
use crate::control_support::{HOLDER, SimRig, push_at_tool};
use featherlift_cell::control::{CellCommand, CellMode, CellSnapshot, StopCause, UnloadPhase};
use featherlift_cell::sim::FasteningConfig;
use featherlift_core::Thresholds;
use nalgebra::Vector3;

/// The collision's force, N.
const COLLISION_N: f64 = 45.0;
/// Cycles from the collision's first cycle to the latch, at most.
const LATCH_CYCLES: usize = 3;
/// The steepest ramp the API accepts, s.
const RAMP_S: f64 = 5.0;
/// What the hand-over itself may take of the sudden-change check (half of Fmax), N.
const HAND_OVER_MAX_N: f64 = 15.0;

#[derive(Debug, Clone, Copy)]
enum When {
    /// This many cycles after the unload began.
    AtStart(usize),
    /// When the arm supports half the weight.
    HalfWay,
}

#[derive(Debug, Clone, Copy)]
enum Direction {
    /// Down, with gravity: the way the arm moves while it unloads.
    Along,
    /// Up.
    Against,
    /// Horizontal.
    Across,
}

fn fastening(soft: bool) -> Option<FasteningConfig> {
    soft.then(|| {
        let default = FasteningConfig::default();
        FasteningConfig {
            linear_stiffness_n_per_m: default.linear_stiffness_n_per_m / 10.0,
            angular_stiffness_n_m_per_rad: default.angular_stiffness_n_m_per_rad / 10.0,
            ..default
        }
    })
}

fn label(soft: bool) -> &'static str {
    if soft {
        "soft fastening (2e5 N/m)"
    } else {
        "fastening 2e6 N/m"
    }
}

/// One cycle with the enabling kept alive.
fn cycle(rig: &mut SimRig, n: usize) -> CellSnapshot {
    if n.is_multiple_of(25) {
        let _ = rig
            .handle
            .submit(CellCommand::EnablingHeartbeat { holder_id: HOLDER });
    }
    rig.cell.cycle();
    rig.snapshot()
}

fn start_unload(rig: &mut SimRig) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartUnload { duration_s: RAMP_S })
        .unwrap();
}

fn stopped(s: &CellSnapshot) -> Option<StopCause> {
    match s.mode {
        CellMode::ProtectiveStop { cause } => Some(cause),
        _ => None,
    }
}

/// The ramp from full support to complete, paused half way for a second: no stop, and the
/// largest change the sudden-change check saw, N.
fn hand_over(soft: bool) -> f64 {
    let (mut rig, weight_n) = seated_and_fastened(21, fastening(soft));
    start_unload(&mut rig);
    let mut peak = 0.0f64;
    let mut paused_at = None;
    for n in 0..5_000 {
        let s = cycle(&mut rig, n);
        assert_eq!(stopped(&s), None, "{}: cycle {n}", label(soft));
        let Some(u) = s.unload else {
            panic!("{}: left the unload: {:?}", label(soft), s.mode)
        };
        peak = peak.max(u.force_change_peak_n);
        match paused_at {
            None if u.target_support_n < 0.5 * weight_n => {
                rig.send(CellCommand::PauseUnload).unwrap();
                paused_at = Some(n);
            }
            Some(at) if n == at + 500 => {
                rig.send(CellCommand::ResumeUnload).unwrap();
            }
            _ => {}
        }
        if s.mode
            == (CellMode::Unloading {
                phase: UnloadPhase::Complete,
            })
        {
            return peak;
        }
    }
    panic!("{}: the unload did not complete", label(soft));
}

/// Cycles from the collision to the latch (None: not within 10), and the force it latched.
fn collide(soft: bool, when: When, direction: Direction) -> Option<(usize, f64)> {
    let (mut rig, weight_n) = seated_and_fastened(21, fastening(soft));
    start_unload(&mut rig);
    let mut n = 0;
    loop {
        let s = cycle(&mut rig, n);
        assert_eq!(stopped(&s), None, "{when:?}: before the collision");
        n += 1;
        let due = match when {
            When::AtStart(after) => n >= after,
            When::HalfWay => s.unload.unwrap().target_support_n < 0.5 * weight_n,
        };
        if due {
            break;
        }
        assert!(n < 5_000, "{when:?} never came");
    }
    let force = COLLISION_N
        * match direction {
            Direction::Along => -Vector3::z(),
            Direction::Against => Vector3::z(),
            Direction::Across => Vector3::new(1.0, 1.0, 0.0).normalize(),
        };
    push_at_tool(&rig, force);
    for k in 1..=10 {
        if let Some(cause) = stopped(&cycle(&mut rig, n + k)) {
            let StopCause::ContactLimit { force_n, .. } = cause else {
                panic!("{when:?} {direction:?}: latched {cause:?}, not a contact stop");
            };
            return Some((k, force_n));
        }
    }
    None
}

#[test]
fn the_steepest_hand_over_paused_and_resumed_stays_inside_the_check() {
    let force_max_n = Thresholds::default().force_max_n;
    for soft in [false, true] {
        let peak = hand_over(soft);
        eprintln!(
            "{}: a {RAMP_S} s ramp paused half way: the largest 100 ms change {peak:.1} N \
             (latches above Fmax {force_max_n} N)",
            label(soft)
        );
        assert!(
            peak <= HAND_OVER_MAX_N,
            "{}: {peak:.1} N of the {force_max_n} N check taken by the hand-over itself",
            label(soft)
        );
    }
}

#[test]
fn a_45_n_collision_during_the_unload_latches_within_3_cycles() {
    let mut failures = Vec::new();
    for soft in [false, true] {
        for when in [When::AtStart(1), When::AtStart(10), When::HalfWay] {
            for direction in [Direction::Along, Direction::Against, Direction::Across] {
                let latch = collide(soft, when, direction);
                eprintln!(
                    "{} {when:?}, 45 N {direction:?}: latched after {:?} cycles at {:?} N",
                    label(soft),
                    latch.map(|l| l.0),
                    latch.map(|l| (l.1 * 10.0).round() / 10.0)
                );
                if latch.is_none_or(|(cycles, _)| cycles > LATCH_CYCLES) {
                    failures.push(format!("{} {when:?} {direction:?}", label(soft)));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "not latched within {LATCH_CYCLES} cycles: {failures:#?}"
    );
}
