//! The cell scenarios over the wire: the cell thread on the real
//! `RsiDriver` and `NetFtSensor`, on 127.0.0.1, against `KukaEmulator` (4 ms) and
//! `NetFtEmulator` (1 kHz) in front of the simulated cell, everything in real time.
//!
//! - fixture and payload calibration from the planner's poses (the fewest it allows, 3 per
//!   stage) recovers the simulated loads;
//! - hand guiding moves the part the way it is pushed at the S-curve's speed and stops after
//!   let-go;
//! - a push above Fmax latches a protective stop that holds until reset, and reset does not
//!   resume motion;
//! - the panel is seated on the pins, fastened, and unload hands its weight to the structure
//!   within 1 %; while it is pressed onto the pins one `<Rob>` is dropped on purpose, so the
//!   robot holds its correction for a cycle (as after any late reply) and jolts the 118 kg load
//!   by m·v/τ: the cell must not take that jolt for a push (without the feed-forward of the
//!   held cycle, `control::holdon`, a late reply during the press reads as 38-105 N at
//!   1.7-10.6 mm/s and latches Fmax).
//!
//! What the robot did is checked on what the emulated controller applied to the arm.

use crate::support::steps::{
    accept, calibrate_stage, declare_inertia, push, start_guiding, verify,
};
use crate::support::trace::Trace;
use crate::support::{WireRig, axes_diff_deg, distance_mm, paper_cell};
use featherlift_cell::control::{
    CalibrationStage, CellCommand, CellMode, GuidingSubMode, RefusalCode, StopCause, UnloadPhase,
};
use featherlift_cell::sim::{HandAction, LoadSlot, MountedLoad};
use featherlift_core::follow::FollowLaw;
use featherlift_core::{STANDARD_GRAVITY_M_PER_S2, Thresholds};
use nalgebra::{Point3, Vector3};
use std::time::{Duration, Instant};

fn com_truth(m: &MountedLoad) -> Vector3<f64> {
    (m.sensor_from_load * Point3::from(m.load.com_in_load_m)).coords
}

/// Fixture, then payload, each on the planner's poses, accepted, verified at rest.
fn calibrate_fixture_and_payload(rig: &WireRig) {
    let payload = rig.config.payload.clone().expect("payload configured");
    rig.sim.unmount(LoadSlot::Payload);
    rig.send(CellCommand::SetLoads {
        fixture: crate::support::control_support::declared(&rig.config.fixture, 1),
        payload: None,
    })
    .unwrap();
    let fixture_fit = calibrate_stage(rig, CalibrationStage::Fixture, 3);
    accept(rig);
    rig.send(CellCommand::SetLoads {
        fixture: crate::support::control_support::declared(&rig.config.fixture, 1),
        payload: crate::support::control_support::declared(&rig.config.payload, 2),
    })
    .unwrap();
    rig.sim.mount(LoadSlot::Payload, payload.clone());
    std::thread::sleep(Duration::from_millis(100));
    let payload_fit = calibrate_stage(rig, CalibrationStage::Payload, 3);
    accept(rig);
    let fixture = rig.config.fixture.as_ref().unwrap();
    eprintln!("fixture fit {fixture_fit:?}\npayload fit {payload_fit:?}");
    assert!(
        (fixture_fit.mass_kg - fixture.load.mass_kg).abs() < 0.5,
        "fixture {} kg, truth {} kg",
        fixture_fit.mass_kg,
        fixture.load.mass_kg
    );
    assert!(
        (payload_fit.mass_kg - payload.load.mass_kg).abs() < 0.5,
        "payload {} kg, truth {} kg",
        payload_fit.mass_kg,
        payload.load.mass_kg
    );
    assert!(
        (fixture_fit.com_in_tool_m - com_truth(fixture)).norm() < 0.005,
        "fixture COM {:?}, truth {:?}",
        fixture_fit.com_in_tool_m,
        com_truth(fixture)
    );
    assert!(
        (payload_fit.com_in_tool_m - com_truth(&payload)).norm() < 0.005,
        "payload COM {:?}, truth {:?}",
        payload_fit.com_in_tool_m,
        com_truth(&payload)
    );
    assert!(fixture_fit.valid && payload_fit.valid);
    verify(rig);
}

/// One calibrated cell for calibration, guiding and the Fmax stop (the calibration is the slow,
/// real-time part).
#[test]
fn calibration_guiding_and_fmax_stop_over_the_wire() {
    let wall_started = Instant::now();
    let rig = WireRig::start(paper_cell(Some("onboard_unit_46kg.toml"), 0.6), 5);
    calibrate_fixture_and_payload(&rig);
    declare_inertia(&rig);
    eprintln!("calibrated after {:?} wall", wall_started.elapsed());
    the_part_follows_the_push_and_stops_after_let_go(&rig);
    a_push_above_fmax_latches_until_reset_and_reset_does_not_resume(&rig);
    eprintln!(
        "whole scenario {:?} wall; longest emulator cycle {:?}, slowest simulated step {:?}",
        wall_started.elapsed(),
        rig.longest_cycle(),
        rig.slowest_step()
    );
    let stats = rig.kuka.stats();
    assert!(stats.outcome.is_none(), "{:?}", stats.outcome);
}

fn the_part_follows_the_push_and_stops_after_let_go(rig: &WireRig) {
    start_guiding(rig, GuidingSubMode::TranslationOnly);
    let hand_n = 20.0;
    let start = rig.snapshot().base_from_tool.unwrap().translation.vector;
    push(rig, Vector3::new(0.0, hand_n, 0.0), 10.0);
    rig.wait_enabled(Duration::from_millis(1500), |_| false);
    // Steady state over 0.4 s, measured on the robot's reported pose.
    let p0 = rig.snapshot().base_from_tool.unwrap().translation.vector;
    let t0 = rig.now();
    rig.wait_enabled(Duration::from_millis(400), |_| false);
    let s = rig.snapshot();
    let p1 = s.base_from_tool.unwrap().translation.vector;
    let velocity = (p1 - p0) / (rig.now() - t0).as_secs_f64();
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?} {:?}",
        s.mode,
        s.last_stop
    );
    let expected = FollowLaw::new(&Thresholds::default())
        .force_curve()
        .value(hand_n);
    eprintln!("guided at {velocity:?} m/s, S-curve {expected} m/s");
    assert!(
        velocity.normalize().dot(&Vector3::y()) > 0.99,
        "moved along {velocity:?}"
    );
    assert!(
        (velocity.norm() - expected).abs() < 0.1 * expected,
        "speed {} m/s, S-curve {expected} m/s",
        velocity.norm()
    );
    assert!((p1 - start).y > 0.05, "moved {:?}", p1 - start);
    // Let go: the commanded twist decays within the acceleration and jerk limits the carried
    // load allows, then holds.
    let limits = rig.snapshot().motion_limits.linear;
    rig.sim.let_go();
    let t = Thresholds::default();
    let stop_bound_s =
        expected / limits.accel_max + limits.accel_max / limits.jerk_max + t.deadband_fade_s + 0.1;
    let let_go = rig.now();
    let stopped = rig.wait_enabled(Duration::from_secs(3), |s| {
        s.commanded_twist_in_base.is_zero()
    });
    let stop_s = (rig.now() - let_go).as_secs_f64();
    assert!(
        stopped && stop_s <= stop_bound_s,
        "stopped after {stop_s} s, bound {stop_bound_s} s"
    );
    let rest = rig.now();
    rig.wait_enabled(Duration::from_millis(300), |_| false);
    let after = rig.applied_since(rest + Duration::from_millis(20));
    let held = after.last().unwrap().axes_deg;
    for a in &after {
        assert!(
            axes_diff_deg(&a.axes_deg, &held) < 1e-9,
            "drift after let-go"
        );
    }
    assert!(
        matches!(rig.snapshot().mode, CellMode::HandGuiding { .. }),
        "{:?}",
        rig.snapshot().mode
    );
}

fn a_push_above_fmax_latches_until_reset_and_reset_does_not_resume(rig: &WireRig) {
    start_guiding(rig, GuidingSubMode::Free);
    // Back the way the guiding scenario came: well inside the workspace.
    push(rig, Vector3::new(0.0, -15.0, 0.0), 10.0);
    rig.wait_enabled(Duration::from_millis(800), |_| false);
    let s = rig.snapshot();
    assert!(
        !s.commanded_twist_in_base.is_zero(),
        "moving before the spike: {:?} {:?}, limit {:?}",
        s.mode,
        s.last_stop,
        s.supervisor
    );
    push(rig, Vector3::new(0.0, -45.0, 0.0), 0.5);
    let spike = rig.now();
    rig.wait_enabled(Duration::from_millis(500), |s| {
        matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    let latched_after = rig.now() - spike;
    let s = rig.snapshot();
    assert!(
        matches!(
            s.mode,
            CellMode::ProtectiveStop {
                cause: StopCause::ForceLimit { .. }
            }
        ),
        "{:?} after {latched_after:?}",
        s.mode
    );
    eprintln!("Fmax stop latched {latched_after:?} after the spike");
    // The hand keeps pushing below Fmax: the stop stays latched and nothing moves.
    push(rig, Vector3::new(0.0, -15.0, 0.0), 10.0);
    let latched = rig.now();
    rig.wait_enabled(Duration::from_millis(600), |_| false);
    let s = rig.snapshot();
    assert!(
        matches!(s.mode, CellMode::ProtectiveStop { .. }),
        "{:?}",
        s.mode
    );
    let held = rig.last_applied().axes_deg;
    for a in rig.applied_since(latched + Duration::from_millis(10)) {
        assert!(
            axes_diff_deg(&a.axes_deg, &held) < 1e-9,
            "moved while latched"
        );
    }
    let guide = CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::Free,
        speed_scale: 1.0,
    };
    assert_eq!(rig.send(guide).unwrap_err().code, RefusalCode::StopLatched);
    // Reset is re-arm only: Idle, no enabling, nothing moves although the hand still pushes.
    rig.send(CellCommand::ResetStop).unwrap();
    let reset = rig.now();
    rig.wait_until(Duration::from_millis(500), |_| false);
    let s = rig.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert!(!s.supervisor.enabling && s.commanded_twist_in_base.is_zero());
    // Re-arming commands the measured position (no jump): that differs from the held target
    // only by the servo's rest error and the 4-decimal resolution of <Rob>; then nothing moves.
    let after_reset = rig.applied_since(reset);
    let held_flange = after_reset.first().unwrap().flange;
    let rearmed = after_reset.last().unwrap().axes_deg;
    for a in &after_reset {
        let step_deg = axes_diff_deg(&a.axes_deg, &held);
        assert!(
            step_deg < 1e-3 && distance_mm(&a.flange, &held_flange) < 0.05,
            "moved {step_deg} deg after reset"
        );
    }
    for a in rig.applied_since(reset + Duration::from_millis(100)) {
        assert!(
            axes_diff_deg(&a.axes_deg, &rearmed) < 1e-9,
            "moved after re-arm"
        );
    }
    rig.sim.let_go();
}

/// The 100 kg panel: calibrated with the structure out of the way, guided down onto the pins,
/// fastened, and its weight handed to the structure.
#[test]
fn unload_hands_the_weight_to_the_structure_over_the_wire() {
    let wall_started = Instant::now();
    let standoff_m = 0.03;
    let mut sim = paper_cell(Some("cabin_panel_100kg.toml"), standoff_m);
    // No lead-in chamfer on the simulated pins: 3 mm of clearance stands in for one (the
    // in-process unload scenario uses 1.5 mm).
    for pin in &mut sim.structure.as_mut().unwrap().pins {
        pin.radius_m -= 3e-3;
    }
    let rig = WireRig::start(sim, 21);
    rig.sim.set_structure_present(false).unwrap();
    calibrate_fixture_and_payload(&rig);
    rig.sim.set_structure_present(true).unwrap();
    declare_inertia(&rig);
    eprintln!("calibrated after {:?} wall", wall_started.elapsed());
    seat_on_the_pins(&rig);
    rig.send(CellCommand::StopGuiding).unwrap();
    rig.sim.fasten().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    rig.send(CellCommand::ConfirmFastened).unwrap();
    unload_to_the_structure(&rig);
    eprintln!(
        "unload complete after {:?} wall; longest emulator cycle {:?}, slowest simulated step {:?}",
        wall_started.elapsed(),
        rig.longest_cycle(),
        rig.slowest_step()
    );
}

/// Straight down onto the pins along the insertion axis, with a gentle push, let go as soon as
/// they are in their holes.
fn seat_on_the_pins(rig: &WireRig) {
    let tool = rig.snapshot().base_from_tool.unwrap();
    let axis_in_tool = tool.rotation.inverse() * -Vector3::z();
    start_guiding(rig, GuidingSubMode::Insertion { axis_in_tool });
    let point = rig
        .config
        .payload
        .as_ref()
        .unwrap()
        .sensor_from_load
        .inverse()
        .translation
        .vector;
    let gentle = HandAction::Wrench {
        point_in_load_m: point,
        force_in_base_n: -Vector3::z() * 11.8,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(gentle, Some(Duration::from_secs(30)))
        .unwrap();
    let sim = rig.sim.clone();
    let (late_before, lost_before) = (rig.kuka.stats().late, rig.kuka.stats().lost);
    let press_started = rig.now();
    // The cell's recent history next to the simulation's truth, dumped if a stop latches.
    let mut trace = Trace::new(Duration::from_secs(2));
    let mut dropped_at: Option<Vector3<f64>> = None;
    rig.wait_enabled(Duration::from_secs(20), |s| {
        trace.observe(rig, s);
        // One <Rob> lost while the panel moves down at 3 mm/s: the robot holds its last
        // correction for a cycle (as after any late reply), the load is jolted, the cell must
        // not take that for a push.
        if dropped_at.is_none() && s.commanded_twist_in_base.linear.z < -3e-3 {
            dropped_at = Some(s.commanded_twist_in_base.linear);
            rig.kuka.lose_next(1);
        }
        sim.truth().pins_engaged || matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    let stats = rig.kuka.stats();
    eprintln!(
        "pressed for {:?}; one <Rob> dropped at {dropped_at:?} m/s; {} late replies meanwhile, {} <Rob> lost",
        (rig.now() - press_started),
        stats.late - late_before,
        stats.lost - lost_before
    );
    if matches!(rig.snapshot().mode, CellMode::ProtectiveStop { .. }) {
        std::thread::sleep(Duration::from_millis(20));
        trace.observe(rig, &rig.snapshot());
        eprintln!(
            "stopped while pressing onto the pins; the last 0.5 s:\n{}",
            trace.dump(rig, Duration::from_millis(500))
        );
    }
    assert!(
        dropped_at.is_some() && stats.lost > lost_before,
        "no <Rob> was dropped while moving down"
    );
    rig.sim.let_go();
    rig.wait_enabled(Duration::from_secs(2), |s| {
        s.commanded_twist_in_base.is_zero()
    });
    let s = rig.snapshot();
    assert!(
        rig.sim.truth().pins_engaged,
        "pins not engaged: {:?} {:?}, external {:?}, truth contact {:?} hand {:?} in contact {} sensor offset {:?}; longest emulator cycle {:?}, slowest simulated step {:?}",
        s.mode,
        s.last_stop,
        s.external_wrench_in_tool,
        rig.sim.truth().contact_on_part_in_base,
        rig.sim.truth().hand_on_part_in_base,
        rig.sim.truth().in_contact,
        rig.sim.truth().sensor_offset,
        rig.longest_cycle(),
        rig.slowest_step()
    );
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?}",
        s.mode
    );
}

/// Ramps the support down under the enabling until the structure carries the panel.
fn unload_to_the_structure(rig: &WireRig) {
    let weight_n = rig.config.payload.as_ref().unwrap().load.mass_kg * STANDARD_GRAVITY_M_PER_S2;
    rig.send(CellCommand::AcquireEnable {
        holder_id: crate::support::control_support::HOLDER,
    })
    .unwrap();
    rig.send(CellCommand::StartUnload { duration_s: 5.0 })
        .unwrap();
    rig.wait_enabled(Duration::from_secs(15), |s| {
        matches!(
            s.mode,
            CellMode::Unloading {
                phase: UnloadPhase::Complete
            } | CellMode::ProtectiveStop { .. }
        )
    });
    let s = rig.snapshot();
    assert_eq!(
        s.mode,
        CellMode::Unloading {
            phase: UnloadPhase::Complete
        },
        "{:?}",
        s.last_stop
    );
    let measured = s.unload.unwrap().measured_support_n.unwrap();
    let t = rig.sim.truth();
    eprintln!(
        "arm supports {measured} N (truth {} N), structure {} N of {weight_n} N",
        t.weight_carried_by_arm_n, t.weight_carried_by_structure_n
    );
    assert!(
        measured.abs() <= 0.01 * weight_n,
        "arm still supports {measured} N"
    );
    assert!(
        (t.weight_carried_by_structure_n - weight_n).abs() <= 0.01 * weight_n,
        "structure carries {} N of {weight_n} N (arm {} N)",
        t.weight_carried_by_structure_n,
        t.weight_carried_by_arm_n
    );
    assert!(rig.kuka.stats().outcome.is_none());
}
