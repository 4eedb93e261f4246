//! The approach to the structure: the 100 kg panel guided down towards its two locating pins by
//! a steady hand (16 N along the face normal, 6 N past Fmin: the follow law asks 41 mm/s), in
//! Translate only, with the collision model of the shipped configuration (the structure a
//! mounting face, the approach margin -10 mm) and the approach slow-down as shipped (the gap
//! beyond 25 mm / 2 s, at least 0.5 mm/s).
//!
//! On every servo of the robustness grid (first-order lag 5–40 ms, with 0 or 2 cycles of
//! transport delay, and the second-order 8 Hz servo) the part must arrive at the pins' tips at
//! the contact speed, with no stop on the way, never more than 3 mm/s over the cap of its gap
//! (the cap bounds the follow law's target, and the acceleration limiter brings the speed down
//! to it along its S-curve, never with a step). Without the slow-down the same push meets the
//! pins at the follow law's speed and latches a stop (asserted: the slow-down is what makes the
//! arrival gentle).
//!
//! `cargo test -p featherlift-cell --test cell control_sim_approach -- --nocapture` prints a row
//! per servo: the time to the tips, the speed there, the largest speed over the cap, the largest
//! external force.

use crate::control_support::{
    HOLDER, SimRig, calibrate, config_path, declare_inertia, fast_settings, kr300, speed,
};
use featherlift_cell::control::{CellCommand, CellMode, CollisionSettings, GuidingSubMode};
use featherlift_cell::sim::{
    HandAction, ServoPlant, ServoResponse, SimConfig, SimControl, load_load_spec,
};
use featherlift_core::follow::ApproachSlowdown;
use featherlift_core::geometry::{
    CarriedBox, CarriedRole, CarriedShapes, CollisionScene, Margins, ShapeName,
};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use std::sync::Arc;
use std::time::Duration;

/// The face this far below the part's mating face at the start pose, m: the holes 40 mm above
/// the 20 mm pins' tips.
const STANDOFF_M: f64 = 0.060;
/// The holes this far across from the pins' axes, m (the readout's alignment before the pins).
const OFF_AXIS_M: f64 = 0.0004;
/// The hand's push along the face normal, N.
const PUSH_N: f64 = 16.0;
/// Below the tips by this the holes are past the pins' lead-ins, m.
const PAST_LEAD_IN_M: f64 = 0.006;

/// What one approach measured.
#[derive(Debug, Default)]
struct Approach {
    /// The latched stop's cause, if one latched before the tips.
    stop: Option<String>,
    /// Seconds from the start of the push to the holes at the tips (None: not reached).
    to_tips_s: Option<f64>,
    /// Seconds to the holes `below_tips_m` below the tips (None: not reached).
    to_below_s: Option<f64>,
    /// The commanded speed as the holes reach the tips, mm/s.
    at_tips_mm_s: f64,
    /// The largest commanded speed over the cap of the cycle, mm/s.
    over_cap_mm_s: f64,
    /// The largest external force the cell estimated, N.
    peak_force_n: f64,
}

/// The panel cell on `servo`, the structure (pins 2 mm across) and its collision model as
/// shipped, the approach slow-down `slowdown`; calibrated with the structure out of the cell
/// and the carried boxes declared once it is back.
fn rig(servo: ServoPlant, slowdown: ApproachSlowdown) -> SimRig {
    let fixture = load_load_spec(config_path("loads/fixture_frame.toml")).unwrap();
    let payload = load_load_spec(config_path("loads/cabin_panel_100kg.toml")).unwrap();
    let mut sim = SimConfig::new(kr300(), Some(fixture), Some(payload), STANDOFF_M);
    sim.sensor.sample_rate_hz = 2000.0;
    sim.servo = servo;
    let structure = sim.structure.as_mut().unwrap();
    structure.base_from_face = Translation3::new(0.0, OFF_AXIS_M, 0.0) * structure.base_from_face;
    let obstacle = structure.obstacle();
    let rig = SimRig::from_sim(sim, 7, |c| {
        fast_settings(c);
        c.collision = CollisionSettings {
            scene: Arc::new(CollisionScene::new(vec![obstacle], [0.0; 3], 5.0).unwrap()),
            margins: Margins {
                clearance_m: 0.05,
                approach_m: -0.01,
            },
            approach_slowdown: slowdown,
        };
    });
    rig.sim.set_structure_present(false).unwrap();
    let mut rig = calibrate(rig);
    declare_inertia(&mut rig);
    rig.sim.set_structure_present(true).unwrap();
    let shapes = carried(&rig);
    rig.send(CellCommand::SetCarriedShapes(Box::new(shapes)))
        .unwrap();
    rig.run(1250);
    rig.send(CellCommand::Retare).unwrap();
    rig
}

/// The panel's envelope as the HMI declares it (the payload box in the tool frame).
fn carried(rig: &SimRig) -> CarriedShapes {
    let payload = rig.config.payload.as_ref().unwrap();
    let e = payload.load.envelope_m;
    let centre = payload.sensor_from_load * Point3::new(0.0, 0.0, 0.5 * e.z);
    let mut shapes = CarriedShapes::EMPTY;
    shapes
        .push(CarriedBox {
            name: ShapeName::new("panel"),
            role: CarriedRole::Payload,
            tool_from_box: Isometry3::from_parts(
                centre.coords.into(),
                payload.sensor_from_load.rotation,
            ),
            half_extents_m: e * 0.5,
        })
        .unwrap();
    shapes
}

/// The part's mating face above the structure's face, m.
fn face_gap_m(config: &SimConfig, sim: &SimControl) -> f64 {
    let payload = config.payload.as_ref().unwrap();
    let face = config.structure.as_ref().unwrap().base_from_face;
    let part = sim.truth().base_from_payload.unwrap();
    (face.inverse() * part * Point3::new(0.0, 0.0, payload.load.mating_face_m)).z
}

/// Pushes the part down from the start (the holes 40 mm above the tips) until the holes are
/// `below_tips_m` below the tips, a stop latches, or 60 s pass.
fn approach(
    servo: ServoPlant,
    slowdown: ApproachSlowdown,
    below_tips_m: f64,
) -> (Approach, SimRig) {
    let mut rig = rig(servo, slowdown);
    let point = crate::control_support::tool_origin_in_payload(&rig);
    crate::control_support::start_guiding(&mut rig, GuidingSubMode::TranslationOnly);
    let push = HandAction::Wrench {
        point_in_load_m: point,
        force_in_base_n: -Vector3::z() * PUSH_N,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(push, Some(Duration::from_secs(60)))
        .unwrap();
    let pin_m = rig.config.structure.as_ref().unwrap().pins[0].length_m;
    let (sim, config) = (rig.sim.clone(), rig.config.clone());
    let mut out = Approach::default();
    let mut cycles = 0_u32;
    rig.run_enabled(HOLDER, 30_000, |s| {
        cycles += 1;
        let v = speed(s);
        if let Some(cap) = s.approach_speed_cap_m_per_s {
            out.over_cap_mm_s = out.over_cap_mm_s.max((v - cap) * 1e3);
        }
        let force = s.external_wrench_in_tool.map_or(0.0, |w| w.force.norm());
        out.peak_force_n = out.peak_force_n.max(force);
        if let CellMode::ProtectiveStop { cause } = &s.mode {
            out.stop = Some(format!("{cause:?}"));
            return true;
        }
        let gap = face_gap_m(&config, &sim);
        if out.to_tips_s.is_none() && gap <= pin_m {
            out.at_tips_mm_s = v * 1e3;
            out.to_tips_s = Some(f64::from(cycles) * 0.004);
        }
        let done = gap <= pin_m - below_tips_m;
        if done {
            out.to_below_s = Some(f64::from(cycles) * 0.004);
        }
        done
    });
    (out, rig)
}

fn servos() -> Vec<(String, ServoPlant)> {
    let mut out = Vec::new();
    for lag_ms in [5.0, 12.0, 25.0, 40.0] {
        for delay_cycles in [0, 2] {
            out.push((
                format!("1st {lag_ms:>2.0} ms d{delay_cycles}"),
                ServoPlant {
                    delay_cycles,
                    ..ServoPlant::first_order(lag_ms * 1e-3)
                },
            ));
        }
    }
    out.push((
        "2nd 8 Hz z0.7 d1".into(),
        ServoPlant {
            response: ServoResponse::SecondOrder {
                natural_hz: 8.0,
                damping: 0.7,
            },
            delay_cycles: 1,
        },
    ));
    out
}

#[test]
fn a_steady_push_brings_the_panel_to_its_pins_at_the_contact_speed_on_every_servo() {
    let slowdown = ApproachSlowdown::default();
    let contact_mm_s = slowdown.contact_speed_m_per_s * 1e3;
    let mut failures = Vec::new();
    eprintln!(
        "{:<18} | {:>9} | {:>6} | {:>12} | {:>13} | {:>6} | stop",
        "servo", "to tips s", "down s", "at tips mm/s", "over cap mm/s", "peak N"
    );
    for (label, servo) in servos() {
        let (a, _) = approach(servo, slowdown, 0.0);
        eprintln!(
            "{label:<18} | {:>9.1} | {:>6.1} | {:>12.2} | {:>13.2} | {:>6.1} | {:?}",
            a.to_tips_s.unwrap_or(f64::NAN),
            a.to_below_s.unwrap_or(f64::NAN),
            a.at_tips_mm_s,
            a.over_cap_mm_s,
            a.peak_force_n,
            a.stop
        );
        let ok = a.stop.is_none()
            && a.to_tips_s.is_some()
            && a.at_tips_mm_s <= 1.02 * contact_mm_s
            && a.over_cap_mm_s <= 3.0;
        if !ok {
            failures.push(format!("{label}: {a:?}"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The shipped cell's servo (first order, 12 ms).
fn shipped_servo() -> ServoPlant {
    ServoPlant::first_order(0.012)
}

#[test]
fn down_the_pins_every_servo_seats_or_stops_at_fmax_and_the_shipped_one_seats() {
    let slowdown = ApproachSlowdown::default();
    let mut seated = 0;
    let mut failures = Vec::new();
    for (label, servo) in servos() {
        let (a, _) = approach(servo, slowdown, PAST_LEAD_IN_M);
        eprintln!(
            "{label:<18} | down the pins in {:?} s | peak {:.1} N | stop {:?}",
            a.to_below_s, a.peak_force_n, a.stop
        );
        match (&a.stop, a.to_below_s) {
            (None, Some(_)) => seated += 1,
            (Some(cause), _) if cause.starts_with("ForceLimit") => {}
            _ => failures.push(format!("{label}: {a:?}")),
        }
    }
    eprintln!(
        "{seated} of {} servos took the holes {:.0} mm down the pins",
        servos().len(),
        PAST_LEAD_IN_M * 1e3
    );
    assert!(
        failures.is_empty(),
        "neither seated nor an Fmax stop: {failures:#?}"
    );
    let (shipped, _) = approach(shipped_servo(), slowdown, PAST_LEAD_IN_M);
    assert!(
        shipped.stop.is_none() && shipped.to_below_s.is_some(),
        "{shipped:?}"
    );
}

#[test]
fn with_mmax_alone_in_the_contact_zone_the_shipped_servo_latches_a_torque_stop_on_the_pins() {
    let slowdown = ApproachSlowdown {
        contact_torque_max_nm: 0.0,
        ..ApproachSlowdown::default()
    };
    let (a, _) = approach(shipped_servo(), slowdown, PAST_LEAD_IN_M);
    eprintln!("Mmax on the pins: {a:?}");
    assert!(
        a.stop
            .as_deref()
            .is_some_and(|c| c.starts_with("TorqueLimit")),
        "{a:?}"
    );
}

#[test]
fn in_the_contact_zone_a_twist_past_the_contact_torque_limit_latches() {
    let slowdown = ApproachSlowdown::default();
    let (a, mut rig) = approach(shipped_servo(), slowdown, 0.0);
    assert!(a.stop.is_none() && a.to_tips_s.is_some(), "{a:?}");
    let twist = HandAction::Wrench {
        point_in_load_m: crate::control_support::tool_origin_in_payload(&rig),
        force_in_base_n: Vector3::zeros(),
        torque_in_base_n_m: Vector3::z() * (slowdown.contact_torque_max_nm + 5.0),
    };
    rig.sim
        .set_hand(twist, Some(Duration::from_secs(5)))
        .unwrap();
    rig.run_enabled(HOLDER, 250, |s| {
        matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    match rig.snapshot().mode {
        CellMode::ProtectiveStop { cause } => {
            let text = format!("{cause:?}");
            assert!(
                text.starts_with("TorqueLimit") && text.contains("limit_nm: 20.0"),
                "{text}"
            );
        }
        other => panic!("no stop for a 25 N·m twist in the contact zone: {other:?}"),
    }
}

#[test]
fn without_the_slow_down_the_same_push_meets_the_pins_fast_and_latches_a_stop() {
    let (a, _) = approach(shipped_servo(), ApproachSlowdown::OFF, PAST_LEAD_IN_M);
    eprintln!("no slow-down: {a:?}");
    assert!(a.at_tips_mm_s > 20.0, "{a:?}");
    assert!(a.stop.is_some(), "{a:?}");
}
