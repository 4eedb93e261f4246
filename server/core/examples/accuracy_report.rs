//! Accuracy report of gravity calibration and external-wrench estimation against synthetic
//! ground truth (an Omega191-like sensor: offset, Gaussian noise of one resolution step per raw
//! sample, quantisation to 1/2 N and 5/24 N·m).
//!
//! For the paper's 46 kg unit and 100 kg panel (each on a fixture), 12 calibration poses: mass,
//! centre-of-mass and offset errors of the joint fit, and the p99 of the residual external wrench
//! (no contact) over 1000 fresh, uniformly random orientations per trial.
//!
//! `cargo run --release -p featherlift-core --example accuracy_report`

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Omega191, options, random_rotations, tilt_set};
use featherlift_core::Wrench;
use featherlift_core::calibration::fit_joint;
use featherlift_core::external::external_wrench_in_sensor;
use nalgebra::{Isometry3, Translation3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const TRIALS: u64 = 20;
const POSES: usize = 12;
const FRESH: usize = 1000;
/// Raw samples in one 4 ms robot cycle at the sensor's 7 kHz.
const RAW_PER_CYCLE: usize = 28;

#[derive(Default)]
struct Errors {
    mass_kg: Vec<f64>,
    com_mm: Vec<f64>,
    offset_n: Vec<f64>,
    offset_nm: Vec<f64>,
    residual_n: Vec<f64>,
    residual_nm: Vec<f64>,
    raw_residual_n: Vec<f64>,
    raw_residual_nm: Vec<f64>,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    v[i]
}

fn trial(e: &mut Errors, seed: u64, fixture_kg: f64, payload_kg: f64, random_poses: bool) {
    let mut sensor = Omega191::new(seed, fixture_kg).with_payload(payload_kg, 0.5);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let poses = if random_poses {
        random_rotations(&mut rng, POSES)
    } else {
        tilt_set(POSES)
    };
    let samples = sensor.samples(&poses);
    let r = match fit_joint(&samples, &options()) {
        Ok(r) => r,
        Err(err) => {
            println!("  seed {seed}: calibration refused: {err}");
            return;
        }
    };
    let truth = sensor.total();
    e.mass_kg.push((r.mass_kg - truth.mass_kg).abs());
    e.com_mm
        .push((r.com_in_sensor - truth.com_in_sensor).norm() * 1e3);
    let off = r.offset_in_sensor - sensor.offset;
    e.offset_n.push(off.force.norm());
    e.offset_nm.push(off.torque.norm());
    let model = r.compensation_model();
    for base_from_sensor in random_rotations(&mut rng, FRESH) {
        let base_from_tool: Isometry3<f64> =
            Isometry3::from_parts(Translation3::new(1.5, 0.0, 1.2), base_from_sensor)
                * model.sensor_from_tool;
        let reading = sensor.averaged(&base_from_sensor, &Wrench::ZERO, RAW_PER_CYCLE);
        let ext = external_wrench_in_sensor(&model, &base_from_tool, &reading, &Wrench::ZERO);
        e.residual_n.push(ext.force.norm());
        e.residual_nm.push(ext.torque.norm());
        let raw = sensor.raw(&base_from_sensor, &Wrench::ZERO);
        let ext = external_wrench_in_sensor(&model, &base_from_tool, &raw, &Wrench::ZERO);
        e.raw_residual_n.push(ext.force.norm());
        e.raw_residual_nm.push(ext.torque.norm());
    }
}

fn report(label: &str, fixture_kg: f64, payload_kg: f64, random_poses: bool) -> bool {
    let mut e = Errors::default();
    for seed in 0..TRIALS {
        trial(
            &mut e,
            1000 * payload_kg as u64 + seed,
            fixture_kg,
            payload_kg,
            random_poses,
        );
    }
    let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    let median = |v: &mut Vec<f64>| percentile(v, 0.5);
    let (wm, wc) = (worst(&e.mass_kg), worst(&e.com_mm));
    let (wof, wot) = (worst(&e.offset_n), worst(&e.offset_nm));
    let p99_n = percentile(&mut e.residual_n, 0.99);
    let p99_nm = percentile(&mut e.residual_nm, 0.99);
    let ok = wm <= 0.05
        && wc <= 1.0
        && p99_n <= 1.5
        && p99_nm <= 0.4
        && e.mass_kg.len() == TRIALS as usize;
    println!(
        "{label}: payload {payload_kg} kg on a {fixture_kg} kg fixture, {POSES} poses, {TRIALS} trials"
    );
    println!(
        "  mass error      median {:.4} kg   worst {wm:.4} kg   (target <= 0.05 kg)",
        median(&mut e.mass_kg)
    );
    println!(
        "  COM error       median {:.3} mm   worst {wc:.3} mm   (target <= 1 mm)",
        median(&mut e.com_mm)
    );
    println!("  offset error    worst {wof:.3} N / {wot:.3} N*m");
    println!(
        "  residual, no contact, {FRESH} fresh random poses x {TRIALS}: p99 {p99_n:.3} N / {p99_nm:.3} N*m   (target <= 1.5 N / 0.4 N*m)"
    );
    let raw_n = percentile(&mut e.raw_residual_n, 0.99);
    let raw_nm = percentile(&mut e.raw_residual_nm, 0.99);
    println!(
        "  (same, one unfiltered raw sample per pose: p99 {raw_n:.3} N / {raw_nm:.3} N*m: sensor noise alone)"
    );
    println!("  => {}", if ok { "PASS" } else { "FAIL" });
    ok
}

fn main() {
    println!(
        "Featherlift calibration accuracy (synthetic Omega191: noise 1 step/raw sample, quantised;"
    );
    println!(
        "calibration poses averaged over 64 raw samples; fresh readings = one 4 ms cycle = {RAW_PER_CYCLE} raw samples)"
    );
    println!();
    let mut all = true;
    for (poses, random) in [("tilt set 30-60 deg", false), ("random orientations", true)] {
        all &= report(&format!("[{poses}] 46 kg unit"), 15.0, 46.0, random);
        all &= report(&format!("[{poses}] 100 kg panel"), 40.0, 100.0, random);
        println!();
    }
    println!("overall: {}", if all { "PASS" } else { "FAIL" });
}
