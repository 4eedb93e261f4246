//! Speed of the collision check of one commanded step on the default scene (`config/default.toml`:
//! the floor of `config/cell/obstacles.toml` and the simulated structure 150 mm below the panel),
//! carrying the fixture and the 100 kg panel, with the arm's three link capsules: what the cell
//! thread does per cycle (chain points of the next and the present joints, the worst pair at the
//! next pose, the same pair's distance now). The poses sweep a tilt of the panel from level to
//! 40 degrees, so both the gap and the overlap branch run. Prints p50, p99 and max per check,
//! against the cell thread's 1 ms compute budget.
//!
//! Run: `cargo bench -p featherlift-cell --bench collision_check`

use featherlift_cell::sim::{SimConfig, load_load_spec, load_robot_model};
use featherlift_core::Kinematics;
use featherlift_core::geometry::{
    CarriedBox, CarriedRole, CarriedShapes, CollisionScene, Margins, ObstacleBox, ShapeName,
};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let robot = load_robot_model(dir.join("robots/kr300_r2500_ultra.toml"))?;
    let fixture = load_load_spec(dir.join("loads/fixture_frame.toml"))?;
    let panel = load_load_spec(dir.join("loads/cabin_panel_100kg.toml"))?;
    let sim = SimConfig::new(
        robot.clone(),
        Some(fixture.clone()),
        Some(panel.clone()),
        0.15,
    );
    let structure = sim.structure.as_ref().ok_or("no structure")?.obstacle();
    let floor = ObstacleBox {
        name: "floor".into(),
        base_from_box: Isometry3::translation(0.0, 0.0, -0.75),
        half_extents_m: Vector3::new(6.0, 6.0, 0.25),
        mounting_face: false,
    };
    let scene = CollisionScene::new(vec![floor, structure], [0.2, 0.18, 0.12], 5.0)?;
    let mut carried = CarriedShapes::EMPTY;
    for (load, z0, role) in [
        (&fixture, 0.0, CarriedRole::Fixture),
        (&panel, fixture.mating_face_m, CarriedRole::Payload),
    ] {
        let half = load.envelope_m * 0.5;
        carried.push(CarriedBox {
            name: ShapeName::new(&load.name),
            role,
            tool_from_box: Isometry3::translation(0.0, 0.0, z0 + half.z),
            half_extents_m: half,
        })?;
    }
    let flange_from_tool = sim.flange_from_sensor;
    let start = sim.initial_joints_rad;
    let base_from_start = robot.base_from_flange(&start) * flange_from_tool;
    let margins = Margins::default();
    let n = 200_000;
    let mut samples = Vec::with_capacity(n);
    let mut joints = start;
    let mut worst_seen = f64::INFINITY;
    for i in 0..n {
        let tilt = 40f64.to_radians() * (i as f64 / n as f64);
        let next_tool = base_from_start
            * Isometry3::from_parts(
                Point3::new(0.0, 0.0, 0.15).coords.into(),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt),
            )
            * Isometry3::translation(0.0, 0.0, -0.15);
        let now_tool = next_tool;
        let t0 = Instant::now();
        let next_points = robot.chain_points(&joints);
        let worst = scene.worst(&carried, &next_tool, next_points.as_ref(), &margins, None);
        if let Some(w) = worst
            && w.violates()
        {
            let now_points = robot.chain_points(&start);
            let now = scene.distance_of(&w, &carried, &now_tool, now_points.as_ref());
            std::hint::black_box(now);
        }
        samples.push(t0.elapsed().as_nanos() as f64 / 1000.0);
        if let Some(w) = worst {
            worst_seen = worst_seen.min(w.distance_m);
        }
        joints[5] = std::hint::black_box(joints[5]);
    }
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q) as usize];
    println!(
        "collision check, default scene (2 obstacles x (2 carried boxes + 3 link capsules)), {n} checks:"
    );
    println!(
        "  p50 {:.2} us   p99 {:.2} us   max {:.2} us   (cell compute budget 1000 us per 4 ms cycle)",
        at(0.5),
        at(0.99),
        samples[samples.len() - 1]
    );
    println!(
        "  nearest pair over the sweep: {:.1} mm",
        worst_seen * 1000.0
    );
    Ok(())
}
