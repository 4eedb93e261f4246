//! The controller's tape replays to the same decisions: a whole session on the simulated cell
//! (fixture and payload calibration with their off-thread fits, verification, guiding under a
//! push, a push above Fmax that latches a stop, the re-arm) is recorded, then fed through a
//! fresh controller entry by entry. Every cycle's command and mode must be the recorded ones;
//! with a lower Fmax the same tape must decide otherwise (so the comparison can fail).

use crate::control_support::{
    HOLDER, SimRig, cell_config_for, fast_settings, panel_rig, push_at_tool,
};
use featherlift_cell::control::replay::{Replayed, Replayer};
use featherlift_cell::control::tape::{TapeEntry, TapeRecord};
use featherlift_cell::control::{CellCommand, CellConfig, CellMode, GuidingSubMode};
use nalgebra::Vector3;
use std::time::Duration;

/// The whole session fits on the tape (about 118,000 entries), drained once at its end: the test
/// runs the cell as fast as the simulation goes, far faster than a recorder's drain interval
/// means anything, and what it proves is the replay, not the drain (the server's recording test
/// drains as the server does).
const TAPE_CAPACITY: usize = 1 << 18;

fn taped(c: &mut CellConfig) {
    fast_settings(c);
    c.tape_capacity = TAPE_CAPACITY;
}

/// The session: calibrate, guide under a 25 N push, then a 90 N push above Fmax, re-arm.
fn record_session() -> (Vec<TapeRecord>, CellConfig, usize) {
    let mut rig = panel_rig(21, |_| {}, taped);
    let mut config = cell_config_for(&rig.config);
    taped(&mut config);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    push_at_tool(&rig, Vector3::new(25.0, 0.0, 0.0));
    rig.run_enabled(HOLDER, 500, |_| false);
    push_at_tool(&rig, Vector3::new(90.0, 0.0, 0.0));
    rig.run_enabled(HOLDER, 100, |s| {
        matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    rig.sim.let_go();
    rig.run(20);
    rig.send(CellCommand::ResetStop).unwrap();
    rig.run(20);
    let lost = rig.snapshot().counters.tape_lost;
    assert_eq!(lost, 0, "the tape dropped entries");
    let mut tape = Vec::new();
    rig.handle.drain_tape(&mut tape, usize::MAX);
    (tape, config, rig.snapshot().counters.cycles as usize)
}

#[derive(Debug, Default)]
struct Comparison {
    steps: usize,
    commands: usize,
    fits: usize,
    stops: usize,
    first_difference: Option<String>,
    differences: usize,
}

fn replay(tape: &[TapeRecord], config: &CellConfig) -> Comparison {
    let mut replayer = Replayer::new(config, Duration::from_millis(4)).unwrap();
    let mut out = Comparison::default();
    for (i, record) in tape.iter().enumerate() {
        let replayed = replayer.apply(record).expect("a complete tape");
        let differs = match (record.entry, replayed) {
            (TapeEntry::Command { accepted, .. }, Replayed::Command { accepted: again }) => {
                out.commands += 1;
                (accepted != again).then(|| format!("command {i}: accepted {accepted} → {again}"))
            }
            (TapeEntry::Step(step), Replayed::Step { command, mode, .. }) => {
                out.steps += 1;
                out.fits += usize::from(step.fit_taken);
                let recorded = step.view.expect("a live tape has its views").mode;
                out.stops += usize::from(matches!(recorded, CellMode::ProtectiveStop { .. }));
                (command != step.command || mode != recorded).then(|| {
                    format!(
                        "step {}: {:?} {:?} → {command:?} {mode:?}",
                        out.steps, step.command, recorded
                    )
                })
            }
            (_, Replayed::Input) => None,
            (entry, other) => Some(format!("entry {i} {entry:?} replayed as {other:?}")),
        };
        if let Some(d) = differs {
            out.differences += 1;
            out.first_difference.get_or_insert(d);
        }
    }
    out
}

#[test]
fn a_recorded_session_replays_to_the_same_decisions_and_a_changed_fmax_does_not() {
    let (tape, config, cycles) = record_session();
    let same = replay(&tape, &config);
    println!(
        "replay: {} entries, {} steps, {} commands, {} fits, {} stopped cycles; {} differences",
        tape.len(),
        same.steps,
        same.commands,
        same.fits,
        same.stops,
        same.differences
    );
    assert_eq!(same.differences, 0, "{:?}", same.first_difference);
    assert_eq!(same.steps, cycles, "every answered cycle has its step");
    assert_eq!(same.fits, 2, "the fixture's and the payload's fits");
    assert!(same.stops > 0, "the Fmax stop is on the tape");

    // The same inputs under a lower Fmax: the 25 N push now trips the stop.
    let mut lower = config.clone();
    lower.thresholds.force_max_n = 20.0;
    lower.thresholds.force_min_n = 5.0;
    let changed = replay(&tape, &lower);
    println!(
        "replay with Fmax 20 N: {} differences, first {:?}",
        changed.differences, changed.first_difference
    );
    assert!(changed.differences > 0);
}

#[test]
fn a_tape_that_lost_entries_is_refused_where_it_lost_them() {
    let small = |c: &mut CellConfig| {
        fast_settings(c);
        c.tape_capacity = 64;
    };
    let mut rig = SimRig::adjusted(Some("cabin_panel_100kg.toml"), 2.0, false, 3, 2000.0, small);
    let mut config = cell_config_for(&rig.config);
    small(&mut config);
    rig.run(50);
    let mut tape = Vec::new();
    rig.handle.drain_tape(&mut tape, usize::MAX);
    rig.run(5);
    rig.handle.drain_tape(&mut tape, usize::MAX);
    let lost = rig.snapshot().counters.tape_lost;
    assert!(lost > 0, "a 64-entry tape overflows in 50 cycles");
    let mut replayer = Replayer::new(&config, Duration::from_millis(4)).unwrap();
    let refused = tape.iter().map(|r| replayer.apply(r)).find_map(Result::err);
    let refused = refused.expect("the Lost entry stops the replay");
    println!("{refused}");
    assert!(refused.to_string().contains("lost"), "{refused}");
}
