//! A 45 N collision during each transient of the motion is latched as Fmax (30 N, the
//! production threshold of `config/default.toml`) within 3 cycles, along the motion, against it
//! and across it. The cell's feed-forward during a transient is computed from the commanded
//! motion and the calibrated model only (`control::holdon`, `control::servo`), so it cannot
//! explain a push away; these are the windows where a correction fitted to the measured wrench
//! once could:
//!
//! - a held cycle: one reply late (the robot holds its last target, HOLDON), the collision from
//!   the cycle the late reply is known on, and two cycles later;
//! - a robot gap: two states lost (12 ms, beyond the hold gap: the controlled stop begins), the
//!   collision with the gap's state and one and three cycles after it;
//! - a controlled stop: the enabling released while guiding, the collision 2 and 10 cycles into
//!   the stop.
//!
//! The 100 kg cabin panel on its fixture (~140 kg on the sensor), guided with a 14 N push at
//! 10-20 mm/s; at the collision the hand lets go and the obstacle pushes 45 N at the tool.
//! Prints the cycles to the latch and the force latched: `cargo test -p featherlift-cell --test
//! control_sim_transient_push -- --nocapture`

use crate::control_support::{
    HOLDER, SimRig, external_n, fast_settings, panel_rig, push_at_tool, speed,
    tool_origin_in_payload,
};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode, StopCause};
use featherlift_cell::sim::HandAction;
use featherlift_core::Thresholds;
use nalgebra::Vector3;
use std::time::Duration;

/// The collision's force, N.
const COLLISION_N: f64 = 45.0;

/// Cycles from the collision's first sample to the latch, at most.
const LATCH_CYCLES: usize = 3;

#[derive(Debug, Clone, Copy)]
enum Transient {
    /// One reply late; the collision `after` cycles after the late reply's cycle.
    HeldCycle { after: usize },
    /// Two states lost; the collision `after` cycles after the gap's first cycle.
    RobotGap { after: usize },
    /// The enabling released; the collision `after` cycles into the controlled stop.
    ControlledStop { after: usize },
}

#[derive(Debug, Clone, Copy)]
enum Direction {
    Along,
    Against,
    Across,
}

/// Guides the panel with a 14 N push along base y until the commanded speed is steady.
fn guide_to_speed(rig: &mut SimRig) -> Vector3<f64> {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    push_at_tool(rig, Vector3::new(0.0, 14.0, 0.0));
    let (mut last, mut steady) = (0.0, 0);
    rig.run_enabled(HOLDER, 2500, |s| {
        assert!(s.last_stop.is_none(), "accelerating: {:?}", s.mode);
        steady = if (speed(s) - last).abs() < 1e-5 && speed(s) > 0.005 {
            steady + 1
        } else {
            0
        };
        last = speed(s);
        steady >= 50
    });
    let v = rig.snapshot().commanded_twist_in_base.linear;
    assert!(v.norm() > 0.005, "never at speed: {v:?}");
    v
}

/// The obstacle pushes `force_in_base_n` at the tool, the hand gone.
fn collide(rig: &SimRig, force_in_base_n: Vector3<f64>) {
    let action = HandAction::Wrench {
        point_in_load_m: tool_origin_in_payload(rig),
        force_in_base_n,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(action, Some(Duration::from_secs(60)))
        .unwrap();
}

/// What one run measured.
#[derive(Debug)]
struct Latch {
    speed_m_per_s: f64,
    /// Cycles from the collision's first cycle to the latch (1: that cycle).
    cycles: Option<usize>,
    /// The force the latch recorded, N.
    force_n: f64,
    /// The largest external force the cell read before the collision, from the transient on.
    peak_before_n: f64,
}

/// Runs one cycle with the enabling kept alive (unless released) and returns the snapshot.
fn cycle(rig: &mut SimRig, n: usize, enabled: bool) -> featherlift_cell::control::CellSnapshot {
    if enabled && n.is_multiple_of(25) {
        let _ = rig
            .handle
            .submit(CellCommand::EnablingHeartbeat { holder_id: HOLDER });
    }
    rig.cell.cycle();
    rig.snapshot()
}

fn run(seed: u64, transient: Transient, direction: Direction) -> Latch {
    let mut rig = panel_rig(seed, |_| {}, fast_settings);
    let v = guide_to_speed(&mut rig);
    let along = v.normalize();
    let force = COLLISION_N
        * match direction {
            Direction::Along => along,
            Direction::Against => -along,
            Direction::Across => along.cross(&Vector3::z()).normalize(),
        };
    let (after, enabled) = match transient {
        Transient::HeldCycle { after } => {
            rig.sim.delay_next_commands(1);
            // The late reply's cycle: the next state carries the late-reply count.
            cycle(&mut rig, 1, true);
            (after, true)
        }
        Transient::RobotGap { after } => {
            rig.sim.lose_next_states(2);
            (after, true)
        }
        Transient::ControlledStop { after } => {
            let pending = rig
                .handle
                .submit(CellCommand::ReleaseEnable { holder_id: HOLDER })
                .unwrap();
            cycle(&mut rig, 1, false);
            pending.try_answer().unwrap().unwrap();
            assert!(rig.snapshot().supervisor.braking, "no controlled stop");
            (after, false)
        }
    };
    let mut peak_before_n = 0.0_f64;
    for n in 0..after {
        let s = cycle(&mut rig, n + 2, enabled);
        assert!(
            s.last_stop.is_none(),
            "{transient:?}: before the collision: {:?}",
            s.mode
        );
        peak_before_n = peak_before_n.max(external_n(&s));
    }
    if let Transient::ControlledStop { .. } = transient {
        let s = rig.snapshot();
        assert!(
            s.supervisor.braking && speed(&s) > 0.0,
            "the stop is over: {s:?}"
        );
    }
    collide(&rig, force);
    let mut latch = Latch {
        speed_m_per_s: v.norm(),
        cycles: None,
        force_n: 0.0,
        peak_before_n,
    };
    for n in 1..=10 {
        let s = cycle(&mut rig, after + n + 1, enabled);
        if let CellMode::ProtectiveStop { cause } = s.mode {
            let StopCause::ForceLimit { force_n, .. } = cause else {
                panic!("{transient:?} {direction:?}: latched {cause:?}, not Fmax");
            };
            latch.cycles = Some(n);
            latch.force_n = force_n;
            break;
        }
    }
    latch
}

#[test]
fn a_45_n_collision_during_every_transient_latches_fmax_within_3_cycles() {
    let force_max_n = Thresholds::default().force_max_n;
    let transients = [
        Transient::HeldCycle { after: 0 },
        Transient::HeldCycle { after: 2 },
        Transient::RobotGap { after: 0 },
        Transient::RobotGap { after: 1 },
        Transient::RobotGap { after: 3 },
        Transient::ControlledStop { after: 2 },
        Transient::ControlledStop { after: 10 },
    ];
    let mut failures = Vec::new();
    for (i, transient) in transients.into_iter().enumerate() {
        for (j, direction) in [Direction::Along, Direction::Against, Direction::Across]
            .into_iter()
            .enumerate()
        {
            let latch = run(60 + (3 * i + j) as u64, transient, direction);
            eprintln!(
                "{transient:?} at {:.1} mm/s, 45 N {direction:?}: latched Fmax in {:?} cycles at \
                 {:.1} N (peak {:.1} N read before the collision)",
                latch.speed_m_per_s * 1e3,
                latch.cycles,
                latch.force_n,
                latch.peak_before_n
            );
            assert!(
                latch.peak_before_n < force_max_n,
                "{transient:?}: {latch:?}"
            );
            if latch.cycles.is_none_or(|c| c > LATCH_CYCLES) {
                failures.push(format!("{transient:?} {direction:?}: {latch:?}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "not latched within {LATCH_CYCLES} cycles: {failures:#?}"
    );
}
