//! The fault matrix's rig and verdicts.
//!
//! Every row starts the same way: a light handle plate on the sensor, the cell tared at the
//! start pose (offset stage, one pose: the quickest valid calibration, a few hundred ms), hand
//! guiding in translation with a steady 20 N push. Then the row injects its fault through the
//! emulators and judges the outcome with one of two verdicts:
//! - [`assert_latched_without_motion`]: the cell latches the expected protective stop or fault;
//!   from the fault's onset every command the emulated controller applied stays within the
//!   braking distance of the final hold position, from the latch on it *is* the hold position
//!   (or the RSI session has broken off), and the latch stays without reset while the hand keeps
//!   pushing;
//! - [`assert_guiding_unaffected`]: the fault is one the reaction table says to discard (FT-2,
//!   `docs/requirements.md`): the part keeps following the push only (direction and
//!   S-curve speed) with no hold for a late robot state, stops after let-go and does not drift.
//!
//! The devices run in lockstep with the cell (see `super`), so the host's scheduling cannot
//! fail a row: nothing is done again, and every failure fails the row.

use super::steps::{push_until_at_speed, start_guiding};
use super::{Applied, SENSOR_RATE_HZ, WireRig, axes_diff_deg, distance_mm};
use featherlift_cell::control::{CalibrationStage, CellCommand, CellMode, GuidingSubMode};
use featherlift_cell::sim::{SimConfig, load_spec_from_toml_str};
use featherlift_core::Thresholds;
use featherlift_core::follow::FollowLaw;
use featherlift_emulator::kuka::KukaStats;
use nalgebra::Vector3;
use std::time::{Duration, Instant};

/// A 2.5 kg handle plate on the sensor: light, so its weight at the tared pose is the only load.
const HANDLE_PLATE: &str = r#"
name = "Handle plate"
kind = "fixture"
mass_kg = 2.5
envelope_mm = [200.0, 200.0, 30.0]
centre_of_mass_mm = [0.0, 0.0, 15.0]
inertia_about_com_kg_m2 = [0.009, 0.009, 0.017, 0.0, 0.0, 0.0]
mating_face_mm = 30.0
contact_points_mm = []
"#;

/// The steady push of every row, N (base +y).
pub const PUSH_N: f64 = 20.0;

/// Largest TCP travel allowed between a fault's onset and the latch: 20 ms (the stop age) plus
/// two cycles at the push's S-curve speed, with margin, mm.
pub const BRAKING_MM: f64 = 5.0;

/// What the emulated controller saw since `since` (its counters then: `before`), for a
/// failure message.
fn controller_summary(rig: &WireRig, since: Instant, before: &KukaStats) -> String {
    let k = rig.kuka.stats();
    let (longest, at_s) = rig
        .applied_since(since)
        .windows(2)
        .map(|w| (w[1].at - w[0].at, (w[1].at - rig.started).as_secs_f64()))
        .max_by(|a, b| a.0.cmp(&b.0))
        .unwrap_or_default();
    format!(
        "in the attempt {} cycles, {} late replies, {} overruns, longest gap between applied \
         commands {:.1} ms at {at_s:.2} s (rig time {:.2} s), outcome {:?}",
        k.cycles - before.cycles,
        k.late - before.late,
        k.overruns - before.overruns,
        longest.as_secs_f64() * 1e3,
        (rig.now() - rig.started).as_secs_f64(),
        k.outcome
    )
}

/// The guiding cell every row starts from.
pub fn guiding_rig(seed: u64) -> WireRig {
    let plate = load_spec_from_toml_str(HANDLE_PLATE).expect("handle plate spec");
    let mut sim = SimConfig::new(super::control_support::kr300(), Some(plate), None, 0.5);
    sim.sensor.sample_rate_hz = f64::from(SENSOR_RATE_HZ);
    let rig = WireRig::start(sim, seed);
    // Declared as a bare sensor and tared where it stands: in translation-only guiding the
    // plate's weight stays constant in the sensor frame, so the offset stage compensates it.
    rig.send(CellCommand::SetLoads {
        fixture: None,
        payload: None,
    })
    .expect("loads");
    let began = (rig.now(), rig.kuka.stats());
    if let Err(mode) = tare_and_guide(&rig) {
        panic!(
            "the set-up (tare, verify, guide to speed) failed in {mode:?}; controller {}; cell \
             counters {:?}",
            controller_summary(&rig, began.0, &began.1),
            rig.snapshot().counters
        );
    }
    eprintln!(
        "rig: guiding at speed after {:?}",
        (rig.now() - rig.started)
    );
    rig
}

/// Tares, verifies, starts guiding and pushes to speed; `Err` with the mode when a stop latched
/// or the part did not reach the push's speed.
fn tare_and_guide(rig: &WireRig) -> Result<(), CellMode> {
    let latched = |rig: &WireRig| {
        let mode = rig.snapshot().mode;
        match mode {
            CellMode::ProtectiveStop { .. } | CellMode::Fault { .. } => Err(mode),
            _ => Ok(()),
        }
    };
    let here = rig.snapshot().joints_rad.expect("connected");
    rig.send(CellCommand::AcquireEnable {
        holder_id: super::control_support::HOLDER,
    })
    .map_err(|_| rig.snapshot().mode)?;
    rig.send(CellCommand::StartCalibration {
        stage: CalibrationStage::Offset,
        poses: vec![here],
    })
    .map_err(|_| rig.snapshot().mode)?;
    rig.wait_enabled(Duration::from_secs(5), |s| {
        s.pending_calibration.is_some() || !s.supervisor.no_latch
    });
    latched(rig)?;
    super::steps::accept(rig);
    let verified = super::steps::try_verify(rig);
    latched(rig)?;
    if !verified {
        return Err(rig.snapshot().mode);
    }
    start_guiding(rig, GuidingSubMode::TranslationOnly);
    let at_speed = push_until_at_speed(rig, Vector3::new(0.0, PUSH_N, 0.0), push_speed_m_per_s());
    latched(rig)?;
    if !at_speed {
        // A hold for a late robot state restarts the ramp; the counters say whether one did.
        let s = rig.snapshot();
        eprintln!(
            "rig: short of the push's speed before the fault: {} m/s, {:?}",
            s.commanded_twist_in_base.linear.norm(),
            s.counters
        );
        return Err(s.mode);
    }
    Ok(())
}

/// The S-curve speed of [`PUSH_N`], m/s.
pub fn push_speed_m_per_s() -> f64 {
    FollowLaw::new(&Thresholds::default())
        .force_curve()
        .value(PUSH_N)
}

/// What the row proved, for its log line.
#[derive(Debug)]
pub struct LatchReport {
    pub mode: CellMode,
    pub latched_after: Duration,
    pub travel_after_onset_mm: f64,
    pub commands_after_latch: usize,
}

/// Waits for the latch and judges motion from `onset` (see the module doc). `expected` checks
/// the final mode (protective stop or fault, with its cause).
pub fn assert_latched_without_motion(
    rig: &WireRig,
    onset: Instant,
    expected: impl Fn(&CellMode) -> bool,
) -> LatchReport {
    let latched = rig.wait_enabled(Duration::from_secs(2), |s| {
        matches!(
            s.mode,
            CellMode::ProtectiveStop { .. } | CellMode::Fault { .. }
        )
    });
    let latched_at = rig.now();
    let s = rig.snapshot();
    assert!(
        latched,
        "no latch {:?} after onset: {:?}",
        (rig.now() - onset),
        s.mode
    );
    assert!(expected(&s.mode), "latched with {:?}", s.mode);
    // The operator keeps holding the enabling and the hand keeps pushing: nothing may move,
    // and the latch must not clear by itself.
    rig.wait_enabled(Duration::from_millis(600), |_| false);
    let end = rig.snapshot();
    assert_eq!(end.mode, s.mode, "the latch holds without reset");
    assert!(!end.supervisor.enabling && end.commanded_twist_in_base.is_zero());
    let (travel_after_onset_mm, commands_after_latch) =
        judge_motion(&rig.applied_since(onset), latched_at);
    LatchReport {
        mode: end.mode,
        latched_after: latched_at - onset,
        travel_after_onset_mm,
        commands_after_latch,
    }
}

/// The largest travel from the final hold after the onset, mm, and the number of commands
/// after the latch (each asserted to be the hold).
fn judge_motion(after_onset: &[Applied], latched_at: Instant) -> (f64, usize) {
    let Some(hold) = after_onset.last() else {
        // The session broke off at the onset: the robot was not commanded again.
        return (0.0, 0);
    };
    let travel = after_onset
        .iter()
        .map(|a| distance_mm(&a.flange, &hold.flange))
        .fold(0.0f64, f64::max);
    assert!(
        travel <= BRAKING_MM,
        "the TCP was commanded {travel} mm away from the hold position after the onset"
    );
    // Commands already in flight when the latch was observed: up to two cycles.
    let settled = latched_at + Duration::from_millis(10);
    let after_latch: Vec<&Applied> = after_onset.iter().filter(|a| a.at >= settled).collect();
    for a in &after_latch {
        assert!(
            axes_diff_deg(&a.axes_deg, &hold.axes_deg) < 1e-9,
            "moved while latched: {:?} vs hold {:?}",
            a.axes_deg,
            hold.axes_deg
        );
    }
    (travel, after_latch.len())
}

/// The fault runs for `window`: the part must keep following the push only, with no hold for
/// a late robot state, then stop after let-go without drifting. Returns the measured speed, m/s.
///
/// A late robot state would make the cell stop the motion (RT-3); in lockstep a discarded
/// fault gives none, and the window asserts that.
pub fn assert_guiding_unaffected(rig: &WireRig, window: Duration) -> f64 {
    let measured = measure_window(rig, window);
    assert_eq!(
        measured.late_holds, 0,
        "holds for late robot states in a window of guiding under a discarded fault"
    );
    judge_window(rig, &measured)
}

/// What one window of guiding under a fault measured.
struct Window {
    /// Mean TCP velocity over the simulated cell's clock, m/s (base).
    velocity: Vector3<f64>,
    /// Holds for late robot states during the window.
    late_holds: u64,
}

fn measure_window(rig: &WireRig, window: Duration) -> Window {
    let before = rig.snapshot();
    let p0 = before.base_from_tool.unwrap().translation.vector;
    // Speed over the simulated cell's clock (the robot cycles that really ran): a scheduling
    // stall of the shared test machine pauses the emulated robot too, and must not read as a
    // slower arm.
    let t0_ns = rig.sim.truth().time_ns;
    let mut slowest = f64::INFINITY;
    rig.wait_enabled(window, |s| {
        slowest = slowest.min(s.commanded_twist_in_base.linear.norm());
        false
    });
    let s = rig.snapshot();
    eprintln!(
        "window: slowest commanded {slowest} m/s; counters before {:?} after {:?}",
        before.counters, s.counters
    );
    let p1 = s.base_from_tool.unwrap().translation.vector;
    let elapsed_s = rig.sim.truth().time_ns.saturating_sub(t0_ns) as f64 * 1e-9;
    Window {
        velocity: (p1 - p0) / elapsed_s,
        late_holds: s.counters.robot_late_holds - before.counters.robot_late_holds,
    }
}

/// The verdict on `measured`, then let-go: stops, no drift, still guiding. Returns the speed.
fn judge_window(rig: &WireRig, measured: &Window) -> f64 {
    let s = rig.snapshot();
    let velocity = measured.velocity;
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?} {:?}",
        s.mode,
        s.last_stop
    );
    assert_eq!(
        measured.late_holds, 0,
        "the judged window has no late holds"
    );
    let expected = push_speed_m_per_s();
    assert!(
        velocity.normalize().dot(&Vector3::y()) > 0.99,
        "moved along {velocity:?}"
    );
    assert!(
        (velocity.norm() - expected).abs() < 0.1 * expected,
        "speed {} m/s under the fault, S-curve {expected} m/s ({} holds for late robot states \
         in the window)",
        velocity.norm(),
        measured.late_holds
    );
    rig.sim.let_go();
    let stopped = rig.wait_enabled(Duration::from_secs(3), |s| {
        s.commanded_twist_in_base.is_zero()
    });
    assert!(stopped, "still moving after let-go");
    let rest = rig.now();
    rig.wait_enabled(Duration::from_millis(300), |_| false);
    let after = rig.applied_since(rest + Duration::from_millis(10));
    let held = after.last().expect("commands after let-go").axes_deg;
    for a in &after {
        assert!(
            axes_diff_deg(&a.axes_deg, &held) < 1e-9,
            "drift after let-go"
        );
    }
    assert!(matches!(rig.snapshot().mode, CellMode::HandGuiding { .. }));
    velocity.norm()
}
