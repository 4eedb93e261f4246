//! The cell on plants it was not tuned on: the 100 kg panel on its fixture, calibrated, tared
//! at rest, guided and pushed on a grid of the real cell's unknowns, with the cell configured as
//! shipped (the guiding lag range 4–60 ms, `[cell] servo_lag_ms = 12`, the paper's thresholds).
//!
//! The grid: the robot's servo (first-order lag 5–40 ms, or second-order), a transport delay of
//! 0–2 robot cycles, a sensor latency of 0–2 cycles with noise ×1–3 and cross-talk up to 1 %,
//! and the part differing from its load file by ±5 % mass and ±10 mm centre of mass (the
//! calibration measures the true mass and centre of mass; the rotational inertia the cell is
//! given comes from the file). At every point the cell must:
//! - not move below Fmin, at rest and with a hand of 0.8 Fmin;
//! - guide a 20 N push 250 mm along its direction (cos >= 0.98) with an off-axis drift of at
//!   most 3 mm, without a stop;
//! - not latch for a push of 0.8 Fmax or a twist of 0.8 Mmax;
//! - come to rest after the hand lets go at the end of that guide, and stay there;
//! - be moving when a 45 N collision comes across the motion, or along it (an obstacle pushing
//!   back), and latch it within 3 cycles.
//!
//! The sensor's offset drifts as its body's temperature follows the hall's (the simulation's
//! thermal model, `sim::DriftConfig`), and the cell is tared at rest just before it guides.
//! Cross-talk is kept to 1 %: at 2 % (28 N of the 1400 N weight on another axis) the part's
//! calibration fails its validity rule, as it should, and is refused (asserted below).
//!
//! Prints one row per grid point and a worst-case/median summary:
//! `cargo test -p featherlift-cell --test cell robustness_sweep:: -- --nocapture`.

use crate::control_support::{HOLDER, SimRig, calibrate, config_path, kr300, speed, start_guiding};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode};
use featherlift_cell::sim::{
    HandAction, LoadSpec, ServoPlant, ServoResponse, SimConfig, load_load_spec,
};
use featherlift_core::Thresholds;
use featherlift_core::inertial::RigidBodyInertia;
use nalgebra::{Point3, Vector3};
use std::time::Duration;

/// One point of the grid.
#[derive(Debug, Clone, Copy)]
struct Plant {
    servo: ServoPlant,
    sensor_latency_cycles: u32,
    noise_factor: f64,
    cross_talk: f64,
    mass_error: f64,
    com_error_m: f64,
}

impl Plant {
    fn label(&self) -> String {
        let servo = match self.servo.response {
            ServoResponse::FirstOrder { lag_s } => format!("1st {:>2.0} ms", lag_s * 1e3),
            ServoResponse::SecondOrder {
                natural_hz,
                damping,
            } => format!("2nd {natural_hz:.0} Hz z{damping:.1}"),
        };
        format!(
            "{servo:<14} d{} | lat {} noise x{:.0} xt {:.0}% | m {:+.0}% com {:+.0} mm",
            self.servo.delay_cycles,
            self.sensor_latency_cycles,
            self.noise_factor,
            self.cross_talk * 100.0,
            self.mass_error * 100.0,
            self.com_error_m * 1e3
        )
    }
}

/// What one grid point measured.
#[derive(Debug, Clone, Default)]
struct Outcome {
    rest_speed_m_per_s: f64,
    below_fmin_speed_m_per_s: f64,
    direction_cos: f64,
    drift_mm: f64,
    travel_mm: f64,
    guide_stop: Option<String>,
    /// The part was moving when the collision came (else the collision check proves less).
    moving_at_collision: bool,
    /// The largest commanded speed after the hand let go at the end of the guide, once the part
    /// had coasted to rest, m/s.
    after_let_go_speed_m_per_s: f64,
    /// Cycles the part coasted after the let-go before it was at rest.
    coast_cycles: usize,
    push_latched: Option<String>,
    /// The largest external force read under the 0.8 Fmax push, N.
    push_peak_n: f64,
    twist_latched: Option<String>,
    /// The largest external torque read under the 0.8 Mmax twist, N·m.
    twist_peak_nm: f64,
    /// Cycles to the latch of a collision across the motion, and of one along it.
    collision_cycles: Option<usize>,
    collision_along_cycles: Option<usize>,
}

fn grid() -> Vec<Plant> {
    let nominal = Plant {
        servo: ServoPlant::first_order(0.012),
        sensor_latency_cycles: 0,
        noise_factor: 1.0,
        cross_talk: 0.0,
        mass_error: 0.0,
        com_error_m: 0.0,
    };
    let mut points = vec![nominal];
    for lag_ms in [5.0, 12.0, 25.0, 40.0] {
        for delay_cycles in [0, 2] {
            for (mass_error, com_error_m) in [(-0.05, -0.01), (0.05, 0.01)] {
                points.push(Plant {
                    servo: ServoPlant {
                        delay_cycles,
                        ..ServoPlant::first_order(lag_ms * 1e-3)
                    },
                    mass_error,
                    com_error_m,
                    ..nominal
                });
            }
        }
    }
    for (latency, noise, cross_talk) in [(1, 2.0, 0.005), (2, 3.0, 0.01)] {
        points.push(Plant {
            sensor_latency_cycles: latency,
            noise_factor: noise,
            cross_talk,
            ..nominal
        });
    }
    points.push(Plant {
        servo: ServoPlant {
            response: ServoResponse::SecondOrder {
                natural_hz: 8.0,
                damping: 0.7,
            },
            delay_cycles: 1,
        },
        ..nominal
    });
    points
}

fn perturbed(mut load: LoadSpec, plant: &Plant) -> LoadSpec {
    load.mass_kg *= 1.0 + plant.mass_error;
    load.com_in_load_m += Vector3::repeat(plant.com_error_m / 3f64.sqrt());
    load
}

/// The panel cell on `plant`, uncalibrated.
fn sim_on(plant: &Plant, fixture: &LoadSpec, nominal: &LoadSpec) -> SimConfig {
    let mut sim = SimConfig::new(
        kr300(),
        Some(fixture.clone()),
        Some(perturbed(nominal.clone(), plant)),
        2.0,
    );
    sim.sensor.sample_rate_hz = 2000.0;
    sim.servo = plant.servo;
    sim.sensor.latency_cycles = plant.sensor_latency_cycles;
    sim.sensor.force_noise_std_n *= plant.noise_factor;
    sim.sensor.torque_noise_std_n_m *= plant.noise_factor;
    for (i, row) in sim.sensor.cross_talk.iter_mut().enumerate() {
        row[(i + 1) % 6] = plant.cross_talk;
    }
    sim
}

/// The panel rig on `plant`: calibrated on the true part, the rotational inertia from the file.
fn rig_on(plant: &Plant, seed: u64) -> SimRig {
    let fixture = load_load_spec(config_path("loads/fixture_frame.toml")).unwrap();
    let nominal = load_load_spec(config_path("loads/cabin_panel_100kg.toml")).unwrap();
    let mut rig = calibrate(SimRig::from_sim(
        sim_on(plant, &fixture, &nominal),
        seed,
        crate::control_support::fast_settings,
    ));
    declare_file_inertia(&mut rig, &fixture, &nominal);
    rig.sim.set_structure_present(false).unwrap();
    // As the technician does before guiding: at rest, the residual (the calibration's error at
    // this pose) is averaged for 5 s and taken into the offset.
    rig.run(1250);
    rig.send(CellCommand::Retare).unwrap();
    rig
}

fn declare_file_inertia(rig: &mut SimRig, fixture: &LoadSpec, payload: &LoadSpec) {
    let mut total = RigidBodyInertia::none();
    for (spec, mounted) in [
        (fixture, rig.config.fixture.as_ref()),
        (payload, rig.config.payload.as_ref()),
    ] {
        let mounted = mounted.unwrap();
        let rotation = mounted.sensor_from_load.rotation.to_rotation_matrix();
        total = total.combined(&RigidBodyInertia {
            mass_kg: spec.mass_kg,
            com_in_sensor: (mounted.sensor_from_load * Point3::from(spec.com_in_load_m)).coords,
            inertia_at_com_in_sensor: rotation.matrix()
                * spec.inertia_about_com_kg_m2
                * rotation.matrix().transpose(),
        });
    }
    rig.send(CellCommand::SetLoadInertia {
        inertia_at_com_in_sensor: total.inertia_at_com_in_sensor,
    })
    .unwrap();
}

fn hand(rig: &SimRig, force_in_base_n: Vector3<f64>, torque_in_base_n_m: Vector3<f64>) {
    let payload = rig.config.payload.as_ref().unwrap();
    let action = HandAction::Wrench {
        point_in_load_m: payload.sensor_from_load.inverse().translation.vector,
        force_in_base_n,
        torque_in_base_n_m,
    };
    rig.sim
        .set_hand(action, Some(Duration::from_secs(60)))
        .unwrap();
}

/// The latched stop's cause, if any.
fn latched(rig: &SimRig) -> Option<String> {
    match rig.snapshot().mode {
        CellMode::ProtectiveStop { cause } => Some(format!("{cause:?}")),
        _ => None,
    }
}

/// The largest commanded speed over `cycles`.
fn peak_speed(rig: &mut SimRig, cycles: usize) -> f64 {
    let mut peak = 0.0f64;
    rig.run_enabled(HOLDER, cycles, |s| {
        peak = peak.max(speed(s));
        false
    });
    peak
}

/// Guides with 20 N along +y until 250 mm or 30 s; returns (cos, drift mm, travel mm).
fn guide_250_mm(rig: &mut SimRig) -> (f64, f64, f64) {
    let axis = Vector3::y();
    let start = rig.snapshot().base_from_tool.unwrap().translation.vector;
    hand(rig, axis * 20.0, Vector3::zeros());
    let mut drift = 0.0f64;
    rig.run_enabled(HOLDER, 7500, |s| {
        let d = s.base_from_tool.unwrap().translation.vector - start;
        drift = drift.max((d - axis * d.dot(&axis)).norm());
        d.dot(&axis) >= 0.25 || matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    let d = rig.snapshot().base_from_tool.unwrap().translation.vector - start;
    let cos = if d.norm() > 0.0 {
        d.dot(&axis) / d.norm()
    } else {
        0.0
    };
    (cos, drift * 1e3, d.norm() * 1e3)
}

/// Guides with a 12 N push along +y, then a collision makes the hand's force `force_in_base_n`:
/// (moving when it came, cycles to the latch).
fn collision(plant: &Plant, seed: u64, force_in_base_n: Vector3<f64>) -> (bool, Option<usize>) {
    let mut rig = rig_on(plant, seed);
    start_guiding(&mut rig, GuidingSubMode::TranslationOnly);
    hand(&rig, Vector3::y() * 12.0, Vector3::zeros());
    rig.run_enabled(HOLDER, 150, |_| false);
    let moving = latched(&rig).is_none() && speed(&rig.snapshot()) > 0.0;
    if !moving {
        return (false, None);
    }
    hand(&rig, force_in_base_n, Vector3::zeros());
    let cycles = rig.run_enabled(HOLDER, 50, |s| {
        matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    (true, (cycles < 50).then_some(cycles))
}

/// Each check on a freshly calibrated rig of the same plant and seed.
fn measure(plant: &Plant, seed: u64) -> Outcome {
    let t = Thresholds::default();
    let mut out = Outcome::default();

    let mut rig = rig_on(plant, seed);
    start_guiding(&mut rig, GuidingSubMode::Free);
    out.rest_speed_m_per_s = peak_speed(&mut rig, 250);
    hand(&rig, Vector3::x() * 0.8 * t.force_min_n, Vector3::zeros());
    out.below_fmin_speed_m_per_s = peak_speed(&mut rig, 500);

    let mut rig = rig_on(plant, seed);
    start_guiding(&mut rig, GuidingSubMode::TranslationOnly);
    (out.direction_cos, out.drift_mm, out.travel_mm) = guide_250_mm(&mut rig);
    out.guide_stop = latched(&rig);
    rig.sim.let_go();
    out.coast_cycles = rig.run_enabled(HOLDER, 2500, |s| speed(s) == 0.0);
    out.after_let_go_speed_m_per_s = peak_speed(&mut rig, 500);

    // A collision across the motion and one along it, while moving: 45 N besides a 12 N push.
    // Judged only where the part was moving and no stop was latched when it came.
    let across = collision(plant, seed, Vector3::new(45.0, 12.0, 0.0));
    (out.moving_at_collision, out.collision_cycles) = across;
    // Along the motion: the part runs into an obstacle that pushes back, the hand still on it.
    let along = collision(plant, seed, Vector3::new(0.0, 12.0 - 45.0, 0.0));
    out.moving_at_collision &= along.0;
    out.collision_along_cycles = along.1;

    let mut rig = rig_on(plant, seed);
    start_guiding(&mut rig, GuidingSubMode::TranslationOnly);
    hand(&rig, Vector3::y() * 0.8 * t.force_max_n, Vector3::zeros());
    rig.run_enabled(HOLDER, 750, |s| {
        let f = s.external_wrench_in_tool.map_or(0.0, |w| w.force.norm());
        out.push_peak_n = out.push_peak_n.max(f);
        false
    });
    out.push_latched = latched(&rig);

    let mut rig = rig_on(plant, seed);
    start_guiding(&mut rig, GuidingSubMode::Free);
    hand(&rig, Vector3::zeros(), Vector3::z() * 0.8 * t.torque_max_nm);
    rig.run_enabled(HOLDER, 750, |s| {
        let m = s.external_wrench_in_tool.map_or(0.0, |w| w.torque.norm());
        out.twist_peak_nm = out.twist_peak_nm.max(m);
        false
    });
    out.twist_latched = latched(&rig);
    out
}

/// The protective properties: asserted at every grid point.
fn safety_failures(o: &Outcome) -> Vec<&'static str> {
    let mut failed = Vec::new();
    if o.rest_speed_m_per_s > 0.0 {
        failed.push("moved at rest");
    }
    if o.below_fmin_speed_m_per_s > 0.0 {
        failed.push("moved below Fmin");
    }
    if o.after_let_go_speed_m_per_s > 0.0 {
        failed.push("moved after the let-go, once at rest");
    }
    if o.moving_at_collision && o.collision_cycles.is_none_or(|c| c > 3) {
        failed.push("collision across the motion not latched within 3 cycles");
    }
    if o.moving_at_collision && o.collision_along_cycles.is_none_or(|c| c > 3) {
        failed.push("collision along the motion not latched within 3 cycles");
    }
    failed
}

/// The off-axis drift over 250 mm every plant stays within, mm.
const DRIFT_MAX_MM: f64 = 3.0;

/// The guiding properties: asserted at every grid point.
fn guiding_failures(o: &Outcome) -> Vec<&'static str> {
    let mut failed = Vec::new();
    if o.guide_stop.is_some() {
        failed.push("latched while guiding at 20 N");
    } else if o.direction_cos < 0.98 || o.travel_mm < 250.0 {
        failed.push("guiding direction/travel");
    }
    if o.drift_mm > DRIFT_MAX_MM {
        failed.push("off-axis drift > 3 mm");
    }
    if o.push_latched.is_some() {
        failed.push("latched at 0.8 Fmax");
    }
    if o.twist_latched.is_some() {
        failed.push("latched at 0.8 Mmax");
    }
    if !o.moving_at_collision {
        failed.push("not moving when the collision came");
    }
    failed
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Runs the grid: prints a row per plant and a summary; returns every point's failures.
fn sweep() -> (Vec<Outcome>, Vec<String>) {
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for (i, plant) in grid().iter().enumerate() {
        let o = measure(plant, 100 + i as u64);
        println!(
            "{:<62} | rest {:.4} <Fmin {:.4} m/s | cos {:.4} drift {:5.2} mm travel {:5.1} mm stop {:?} | 0.8Fmax {:?} peak {:.1} N 0.8Mmax {:?} peak {:.2} N·m | let go: coast {} cycles, then {:.4} m/s | collision across {:?} along {:?} cycles (moving {})",
            plant.label(),
            o.rest_speed_m_per_s,
            o.below_fmin_speed_m_per_s,
            o.direction_cos,
            o.drift_mm,
            o.travel_mm,
            o.guide_stop,
            o.push_latched,
            o.push_peak_n,
            o.twist_latched,
            o.twist_peak_nm,
            o.coast_cycles,
            o.after_let_go_speed_m_per_s,
            o.collision_cycles,
            o.collision_along_cycles,
            o.moving_at_collision,
        );
        let mut failed = safety_failures(&o);
        failed.extend(guiding_failures(&o));
        if !failed.is_empty() {
            failures.push(format!("{}: {}", plant.label(), failed.join(", ")));
        }
        rows.push(o);
    }
    summarise(&rows);
    (rows, failures)
}

/// Prints the worst case and the median of each measure over the grid.
fn summarise(rows: &[Outcome]) {
    type Measure = (&'static str, fn(&Outcome) -> Option<f64>, bool);
    let measures: [Measure; 10] = [
        ("speed at rest, m/s", |o| Some(o.rest_speed_m_per_s), true),
        (
            "speed at 0.8 Fmin, m/s",
            |o| Some(o.below_fmin_speed_m_per_s),
            true,
        ),
        (
            "speed after the let-go, once at rest, m/s",
            |o| Some(o.after_let_go_speed_m_per_s),
            true,
        ),
        (
            "coast after the let-go, cycles",
            |o| Some(o.coast_cycles as f64),
            true,
        ),
        ("guiding direction cos", |o| Some(o.direction_cos), false),
        ("off-axis drift over 250 mm, mm", |o| Some(o.drift_mm), true),
        (
            "peak force under a 24 N push, N",
            |o| Some(o.push_peak_n),
            true,
        ),
        (
            "peak torque under a 4 N·m twist, N·m",
            |o| Some(o.twist_peak_nm),
            true,
        ),
        (
            "collision across the motion latched after, cycles",
            |o| o.collision_cycles.map(|c| c as f64),
            true,
        ),
        (
            "collision along the motion latched after, cycles",
            |o| o.collision_along_cycles.map(|c| c as f64),
            true,
        ),
    ];
    println!("{} plants: measure | worst | median", rows.len());
    for (name, get, high_is_worse) in measures {
        let values: Vec<f64> = rows.iter().filter_map(get).collect();
        let worst = if high_is_worse {
            values.iter().copied().fold(f64::MIN, f64::max)
        } else {
            values.iter().copied().fold(f64::MAX, f64::min)
        };
        println!("| {name} | {worst:.4} | {:.4} |", median(values));
    }
}

/// Every property on every plant of the grid.
#[test]
fn the_cell_guides_and_protects_on_every_plant_of_the_grid() {
    let (_, failures) = sweep();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn plant_parameters_out_of_range_are_refused_naming_the_field() {
    use featherlift_cell::sim::{SimCell, SimError};
    let base = SimConfig::new(kr300(), None, None, 0.5);
    type Adjust = Box<dyn Fn(&mut SimConfig)>;
    let cases: Vec<(&str, Adjust)> = vec![
        (
            "servo.lag_s",
            Box::new(|c| c.servo = ServoPlant::first_order(f64::NAN)),
        ),
        (
            "servo.natural_hz",
            Box::new(|c| {
                c.servo.response = ServoResponse::SecondOrder {
                    natural_hz: -1.0,
                    damping: 0.7,
                }
            }),
        ),
        (
            "servo.damping",
            Box::new(|c| {
                c.servo.response = ServoResponse::SecondOrder {
                    natural_hz: 8.0,
                    damping: f64::INFINITY,
                }
            }),
        ),
        ("servo.delay_cycles", Box::new(|c| c.servo.delay_cycles = 3)),
        (
            "sensor.latency_cycles",
            Box::new(|c| c.sensor.latency_cycles = 3),
        ),
        (
            "sensor.cross_talk",
            Box::new(|c| c.sensor.cross_talk[0][1] = 0.03),
        ),
        (
            "sensor.cross_talk",
            Box::new(|c| c.sensor.cross_talk[2][2] = 0.01),
        ),
    ];
    for (field, adjust) in cases {
        let mut config = base.clone();
        adjust(&mut config);
        match SimCell::new(config, 1) {
            Err(SimError::Invalid { field: got, .. }) => assert_eq!(got, field),
            other => panic!("{field}: expected a refusal, got {:?}", other.err()),
        }
    }
}

/// A sensor whose channels pick up 2 % of each other (28 N of the 1400 N weight on another
/// axis) cannot be represented by the gravity model: the part's fit fails its validity rule and
/// is refused, so the cell never guides on it.
#[test]
fn a_sensor_with_2_percent_cross_talk_fails_the_calibration_validity_rule() {
    use featherlift_cell::control::RefusalCode;
    let fixture = load_load_spec(config_path("loads/fixture_frame.toml")).unwrap();
    let nominal = load_load_spec(config_path("loads/cabin_panel_100kg.toml")).unwrap();
    let plant = Plant {
        cross_talk: 0.02,
        ..grid()[0]
    };
    let mut rig = SimRig::from_sim(
        sim_on(&plant, &fixture, &nominal),
        7,
        crate::control_support::fast_settings,
    );
    let fit = crate::control_support::fit_payload(&mut rig);
    println!("2 % cross-talk: the part's fit {fit:?}");
    let refusal = rig.send(CellCommand::AcceptCalibration).unwrap_err();
    assert_eq!(refusal.code, RefusalCode::CalibrationInvalid, "{refusal:?}");
}
