//! The collision check of every commanded step: the carried panel, not only the tool origin,
//! keeps the clearance margin from every obstacle; a refused step names the pair and the
//! distance; calibration poses are admitted by the same rule the planner uses; a declaration
//! that would put the panel inside an obstacle where the arm stands is refused.

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{
    CalibrationStage, CellCommand, CellConfig, CollisionSettings, LimitHit, RefusalCode,
};
use featherlift_cell::driver::RobotCommand;
use featherlift_core::geometry::{
    CarriedBox, CarriedRole, CarriedShapes, CollisionScene, Margins, ObstacleBox, ShapeName,
};
use featherlift_core::{JointPositions, Kinematics, Wrench};
use nalgebra::{Isometry3, Vector3};
use std::sync::Arc;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];

/// The 1500 x 1500 x 30 mm panel, 120 mm beyond the tool origin along the tool's z.
fn panel() -> CarriedShapes {
    let mut c = CarriedShapes::EMPTY;
    c.push(CarriedBox {
        name: ShapeName::new("panel"),
        role: CarriedRole::Payload,
        tool_from_box: Isometry3::translation(0.0, 0.0, 0.135),
        half_extents_m: Vector3::new(0.75, 0.75, 0.015),
    })
    .unwrap();
    c
}

/// A post whose near face is 150 mm beyond the panel's +x edge:
/// clear at the start and after a quarter turn about the tool's z, hit by the panel's corner
/// half-way.
fn post_beside(config: &CellConfig) -> ObstacleBox {
    let tool = config.kinematics.base_from_flange(&START);
    let edge_x = tool * nalgebra::Point3::new(0.95, 0.0, 0.135);
    ObstacleBox {
        name: "post".into(),
        base_from_box: Isometry3::translation(edge_x.x, edge_x.y, edge_x.z),
        half_extents_m: Vector3::new(0.05, 0.05, 0.3),
        mounting_face: false,
    }
}

fn with_post(c: &mut CellConfig) {
    let post = post_beside(c);
    c.collision = CollisionSettings {
        scene: Arc::new(CollisionScene::new(vec![post], [0.0; 3], 5.0).unwrap()),
        margins: Margins::default(),
        ..CollisionSettings::default()
    };
}

/// Runs `n` cycles with fresh samples and the enabling alive; returns the commanded joints.
fn run(rig: &mut ScriptedRig, n: usize) -> Vec<JointPositions> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i % 10 == 0 {
            let _ = rig
                .handle
                .submit(CellCommand::EnablingHeartbeat { holder_id: 1 });
        }
        let now = rig.next_state_ns();
        let reading = Wrench::new(Vector3::new(0.0, 0.0, -180.0), Vector3::zeros());
        rig.sensor.lock().unwrap().push(now, 0, reading, 0);
        rig.cell.cycle();
        if let Some(RobotCommand::JointTarget(q)) = rig.robot.lock().unwrap().last_command {
            out.push(q);
        }
    }
    out
}

fn send(
    rig: &mut ScriptedRig,
    command: CellCommand,
) -> Result<(), featherlift_cell::control::Refusal> {
    let handle = rig.handle.clone();
    let pending = handle.submit(command).unwrap();
    run(rig, 1);
    pending.try_answer().expect("answered").map(|_| ())
}

fn declared(rig: &mut ScriptedRig, shapes: CarriedShapes) {
    run(rig, 3);
    send(
        rig,
        CellCommand::SetLoads {
            fixture: Some(featherlift_cell::control::DeclaredLoad {
                id: 1,
                mass_kg: 18.0,
            }),
            payload: None,
        },
    )
    .unwrap();
    send(rig, CellCommand::SetCarriedShapes(Box::new(shapes))).unwrap();
    send(rig, CellCommand::AcquireEnable { holder_id: 1 }).unwrap();
}

/// A quarter turn of A6 (the flange faces down: a turn about the tool's z).
fn quarter_turn() -> JointPositions {
    let mut q = START;
    q[5] += std::f64::consts::FRAC_PI_2;
    q
}

fn clearance_of(rig: &ScriptedRig, config_scene: &CollisionScene, q: &JointPositions) -> f64 {
    let tool = rig.model.base_from_flange(q);
    config_scene
        .worst(&panel(), &tool, None, &Margins::default(), None)
        .unwrap()
        .distance_m
}

#[test]
fn a_panel_corner_swung_into_a_post_is_refused_naming_the_pair_while_the_tool_origin_stays_clear() {
    let mut scene = None;
    let mut rig = ScriptedRig::new(START, |c| {
        with_post(c);
        scene = Some(c.collision.scene.clone());
    });
    let scene = scene.unwrap();
    declared(&mut rig, panel());
    // Both poses are admissible: the corner reaches the post only half-way.
    assert!(clearance_of(&rig, &scene, &START) > 0.1);
    assert!(clearance_of(&rig, &scene, &quarter_turn()) > 0.1);
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![quarter_turn(), START, quarter_turn()],
        },
    )
    .unwrap();
    let commands = run(&mut rig, 3000);
    let snapshot = rig.handle.snapshot();
    let Some(LimitHit::Collision {
        shape,
        obstacle,
        distance_m,
        margin_m,
    }) = snapshot.motion_limit
    else {
        panic!("no collision refusal: {:?}", snapshot.motion_limit);
    };
    assert_eq!((shape.as_str(), obstacle.as_str()), ("panel", "post"));
    assert!(distance_m < margin_m && (margin_m - 0.05).abs() < 1e-12);
    // Every commanded pose kept the margin (up to one refused step's approach), and the arm
    // turned part of the way: the tool origin never moved towards the post.
    let nearest = commands
        .iter()
        .map(|q| clearance_of(&rig, &scene, q))
        .fold(f64::INFINITY, f64::min);
    assert!(nearest >= 0.05 - 1e-3, "the panel came to {nearest} m");
    let turned = commands.last().unwrap()[5] - START[5];
    assert!(turned > 0.05, "the arm did not turn: {turned}");
    let origin_moved = (rig
        .model
        .base_from_flange(commands.last().unwrap())
        .translation
        .vector
        - rig.model.base_from_flange(&START).translation.vector)
        .norm();
    assert!(origin_moved < 1e-3, "{origin_moved}");
}

#[test]
fn without_the_panel_declared_the_same_turn_passes() {
    let mut rig = ScriptedRig::new(START, with_post);
    declared(&mut rig, CarriedShapes::EMPTY);
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![quarter_turn(), START, quarter_turn()],
        },
    )
    .unwrap();
    let commands = run(&mut rig, 3000);
    let turned = commands
        .iter()
        .map(|q| q[5] - START[5])
        .fold(f64::MIN, f64::max);
    // Within the calibration's pose tolerance of the quarter turn, past the 45 degrees that the
    // panel is refused at.
    assert!(turned > std::f64::consts::FRAC_PI_2 - 0.03, "{turned}");
}

#[test]
fn a_calibration_pose_that_puts_the_panel_into_the_post_is_refused_before_anything_moves() {
    let mut rig = ScriptedRig::new(START, with_post);
    declared(&mut rig, panel());
    let mut eighth = START;
    eighth[5] += std::f64::consts::FRAC_PI_4;
    let refusal = send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![START, eighth, quarter_turn()],
        },
    )
    .unwrap_err();
    assert_eq!(refusal.code, RefusalCode::InvalidArgument);
    assert!(
        refusal.message.contains("calibration pose 1")
            && refusal.message.contains("panel")
            && refusal.message.contains("post"),
        "{}",
        refusal.message
    );
    assert!(run(&mut rig, 50).iter().all(|q| *q == START));
}

#[test]
fn declaring_a_panel_inside_an_obstacle_is_refused_naming_it() {
    let mut rig = ScriptedRig::new(START, |c| {
        let tool = c.kinematics.base_from_flange(&START);
        let inside = tool * nalgebra::Point3::new(0.5, 0.0, 0.135);
        c.collision = CollisionSettings {
            scene: Arc::new(
                CollisionScene::new(
                    vec![ObstacleBox {
                        name: "structure".into(),
                        base_from_box: Isometry3::translation(inside.x, inside.y, inside.z),
                        half_extents_m: Vector3::new(0.2, 0.2, 0.2),
                        mounting_face: true,
                    }],
                    [0.0; 3],
                    5.0,
                )
                .unwrap(),
            ),
            margins: Margins::default(),
            ..CollisionSettings::default()
        };
    });
    run(&mut rig, 3);
    let refusal = send(&mut rig, CellCommand::SetCarriedShapes(Box::new(panel()))).unwrap_err();
    assert_eq!(refusal.code, RefusalCode::InvalidArgument);
    assert!(
        refusal.message.contains("where the arm stands")
            && refusal.message.contains("panel")
            && refusal.message.contains("structure")
            && refusal.message.contains(" mm"),
        "{}",
        refusal.message
    );
}

#[test]
fn the_collision_check_allocates_nothing_on_the_cell_thread() {
    let control = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 64]);
    });
    assert!(
        control.count_total >= 1,
        "the counting allocator is not active"
    );
    let mut rig = ScriptedRig::new(START, with_post);
    declared(&mut rig, panel());
    send(
        &mut rig,
        CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: vec![quarter_turn(), START, quarter_turn()],
        },
    )
    .unwrap();
    // Warm-up, then over the stretch where the steps near the post and are refused.
    run(&mut rig, 1200);
    let handle = rig.handle.clone();
    let reading = Wrench::new(Vector3::new(0.0, 0.0, -180.0), Vector3::zeros());
    let mut pending = None;
    let info = allocation_counter::measure(|| {
        for i in 0..600 {
            if i % 10 == 0 {
                allocation_counter::opt_out(|| {
                    pending = handle
                        .submit(CellCommand::EnablingHeartbeat { holder_id: 1 })
                        .ok();
                });
            }
            let now = rig.next_state_ns();
            rig.sensor.lock().unwrap().push(now, 0, reading, 0);
            rig.cell.cycle();
        }
    });
    drop(pending);
    assert!(
        matches!(
            rig.handle.snapshot().motion_limit,
            Some(LimitHit::Collision { .. })
        ),
        "the stretch did not reach the post: {:?}",
        rig.handle.snapshot().motion_limit
    );
    assert_eq!(info.count_total, 0, "{info:?}");
}
