//! Speed of the simulated cell: how many times faster than real time one robot cycle (4 ms, 28
//! sensor samples at 7 kHz, noise and drift on, panel in contact with the structure, a hand
//! pushing) runs on this machine. Prints the factor and per-cycle percentiles.
//!
//! Run: `cargo bench -p featherlift-cell --bench sim_step`

use featherlift_cell::driver::{RobotCommand, RobotLink, WrenchSensor};
use featherlift_cell::sim::{SimCell, SimConfig, SimParts, load_load_spec, load_robot_model};
use nalgebra::{Point3, Vector3};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn config_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

fn build() -> Result<SimParts, Box<dyn std::error::Error>> {
    let dir = config_dir();
    let robot = load_robot_model(dir.join("robots/kr300_r2500_ultra.toml"))?;
    let fixture = load_load_spec(dir.join("loads/fixture_frame.toml"))?;
    let panel = load_load_spec(dir.join("loads/cabin_panel_100kg.toml"))?;
    // Standoff 0: the panel starts touching the mounting face, so contact is computed every step.
    let config = SimConfig::new(robot, Some(fixture), Some(panel), -0.0005);
    Ok(SimCell::new(config, 42)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let SimParts {
        mut link,
        mut sensor,
        control,
        ..
    } = build()?;
    let start = control.truth();
    let target =
        Point3::from(start.base_from_sensor.translation.vector) + Vector3::new(0.05, 0.0, 0.0);
    control.push_towards(
        Vector3::new(0.3, 0.0, 0.0),
        target,
        40.0,
        Duration::from_secs(3600),
    )?;
    let cycles = 25_000; // 100 s of simulated time
    let mut per_cycle_ns = Vec::with_capacity(cycles);
    let mut samples = 0usize;
    let mut sink_sum = 0.0;
    let wall = Instant::now();
    for i in 0..cycles {
        let t0 = Instant::now();
        let state = link.wait_state(Duration::from_millis(100))?;
        samples += sensor.poll(&mut |s| sink_sum += s.wrench_in_sensor.force.z)?;
        let mut q = state.joints_rad;
        q[0] += 1e-4 * ((i as f64) * 0.01).sin();
        link.send_command(&RobotCommand::JointTarget(q))?;
        per_cycle_ns.push(t0.elapsed().as_nanos() as u64);
    }
    let elapsed = wall.elapsed().as_secs_f64();
    let simulated = cycles as f64 * link.cycle().as_secs_f64();
    per_cycle_ns.sort_unstable();
    let pct = |p: f64| per_cycle_ns[((per_cycle_ns.len() - 1) as f64 * p) as usize] as f64 / 1000.0;
    println!(
        "sim_step: {cycles} cycles ({simulated:.0} s simulated, {samples} sensor samples) in {elapsed:.3} s wall"
    );
    println!(
        "sim_step: real-time factor {:.1}x (required >= 20x); per cycle p50 {:.1} us, p99 {:.1} us, max {:.1} us (budget 4000 us)",
        simulated / elapsed,
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    println!("(checksum {sink_sum:.1})");
    Ok(())
}
