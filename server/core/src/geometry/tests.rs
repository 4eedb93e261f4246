#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use nalgebra::{Translation3, UnitQuaternion};

fn structure() -> ObstacleBox {
    // A plate 2 x 2 m, 0.1 m thick, its top (mounting) face at z = 0.
    ObstacleBox {
        name: "structure".into(),
        base_from_box: Isometry3::translation(0.0, 0.0, -0.05),
        half_extents_m: Vector3::new(1.0, 1.0, 0.05),
        mounting_face: true,
    }
}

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

/// The tool frame 0.45 m above the face, tool z pointing down (towards the face).
fn tool_above(height_m: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, height_m),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

#[test]
fn the_gap_under_a_level_panel_is_its_height_above_the_face() {
    let scene = CollisionScene::new(vec![structure()], [0.0; 3], 5.0).unwrap();
    let worst = scene
        .worst(&panel(), &tool_above(0.45), None, &Margins::default(), None)
        .unwrap();
    // The panel's far face is 0.15 m below the tool: 0.30 m above the face.
    assert!((worst.distance_m - 0.30).abs() < 1e-9, "{worst:?}");
    assert_eq!(worst.shape.as_str(), "panel");
    assert_eq!(worst.obstacle.as_str(), "structure");
    assert!(!worst.violates());
}

#[test]
fn a_tilted_panel_corner_is_nearer_than_its_tool_origin() {
    let scene = CollisionScene::new(vec![structure()], [0.0; 3], 5.0).unwrap();
    // Tilted 30 degrees about the tool's x axis: one edge dips ~0.375 m.
    let tilted = tool_above(0.45) * Isometry3::rotation(Vector3::x() * 30f64.to_radians());
    let worst = scene
        .worst(&panel(), &tilted, None, &Margins::default(), None)
        .unwrap();
    assert!(worst.violates(), "{worst:?}");
    assert!(
        worst.distance_m < 0.0,
        "the edge is inside the structure: {worst:?}"
    );
    // The tool origin itself is 0.45 m above the face.
    assert!(tilted.translation.z > 0.4);
}

#[test]
fn overlap_depth_grows_as_the_panel_sinks() {
    let scene = CollisionScene::new(vec![structure()], [0.0; 3], 5.0).unwrap();
    let m = Margins::default();
    let d = |h: f64| {
        scene
            .worst(&panel(), &tool_above(h), None, &m, None)
            .unwrap()
            .distance_m
    };
    assert!((d(0.14) + 0.01).abs() < 1e-9, "{}", d(0.14));
    assert!(d(0.13) < d(0.14));
}

#[test]
fn the_approach_margin_applies_only_along_the_face_normal_and_only_to_a_mounting_face() {
    let scene = CollisionScene::new(vec![structure()], [0.0; 3], 5.0).unwrap();
    let m = Margins::default();
    let down = Approach {
        axis_in_base: -Vector3::z(),
    };
    let sideways = Approach {
        axis_in_base: Vector3::x(),
    };
    let at = tool_above(0.17); // 20 mm gap
    assert!(
        scene
            .worst(&panel(), &at, None, &m, None)
            .unwrap()
            .violates()
    );
    assert!(
        !scene
            .worst(&panel(), &at, None, &m, Some(&down))
            .unwrap()
            .violates()
    );
    assert!(
        scene
            .worst(&panel(), &at, None, &m, Some(&sideways))
            .unwrap()
            .violates()
    );
    let mut fixture = CarriedShapes::EMPTY;
    fixture
        .push(CarriedBox {
            name: ShapeName::new("fixture"),
            role: CarriedRole::Fixture,
            tool_from_box: Isometry3::translation(0.0, 0.0, 0.14),
            half_extents_m: Vector3::new(0.3, 0.3, 0.01),
        })
        .unwrap();
    // The fixture (20 mm from the face) moves along the same axis behind the part: the same
    // margin.
    let no_approach = scene.worst(&fixture, &at, None, &m, None).unwrap();
    assert!(no_approach.violates(), "{no_approach:?}");
    let fixture_clearance = scene.worst(&fixture, &at, None, &m, Some(&down)).unwrap();
    assert!(!fixture_clearance.violates(), "{fixture_clearance:?}");
    // Any other obstacle keeps the full margin.
    let mut plain = structure();
    plain.mounting_face = false;
    let scene = CollisionScene::new(vec![plain], [0.0; 3], 5.0).unwrap();
    let plain_clearance = scene.worst(&panel(), &at, None, &m, Some(&down)).unwrap();
    assert!(plain_clearance.violates(), "{plain_clearance:?}");
}

#[test]
fn link_capsules_keep_their_radius_from_obstacles() {
    let scene = CollisionScene::new(vec![structure()], [0.2, 0.0, 0.0], 5.0).unwrap();
    let points = [
        Vector3::new(0.0, 0.0, 0.5),
        Vector3::new(1.0, 0.0, 0.5),
        Vector3::new(1.0, 0.0, 1.0),
        Vector3::new(1.0, 0.0, 1.2),
    ];
    let worst = scene
        .worst(
            &CarriedShapes::EMPTY,
            &tool_above(2.0),
            Some(&points),
            &Margins::default(),
            None,
        )
        .unwrap();
    assert_eq!(worst.shape.as_str(), LINK_NAMES[0]);
    assert!((worst.distance_m - 0.3).abs() < 1e-9, "{worst:?}");
}

#[test]
fn bad_sizes_are_refused_naming_the_shape() {
    let mut bad = structure();
    bad.half_extents_m.y = -1.0;
    let err = CollisionScene::new(vec![bad], [0.0; 3], 5.0).unwrap_err();
    assert!(err.to_string().contains("structure"), "{err}");
    let mut c = CarriedShapes::EMPTY;
    let nan = CarriedBox {
        name: ShapeName::new("x"),
        role: CarriedRole::Payload,
        tool_from_box: Isometry3::identity(),
        half_extents_m: Vector3::new(f64::NAN, 1.0, 1.0),
    };
    assert!(c.push(nan).is_err());
    assert!(c.is_empty());
}

#[test]
fn a_query_allocates_nothing() {
    let scene = CollisionScene::new(vec![structure(), structure()], [0.2, 0.15, 0.1], 5.0).unwrap();
    let carried = panel();
    let points = [Vector3::new(0.0, 0.0, 0.7); 4];
    let info = allocation_counter::measure(|| {
        for h in [0.45, 0.14, 0.0] {
            let w = scene.worst(
                &carried,
                &tool_above(h),
                Some(&points),
                &Margins::default(),
                None,
            );
            std::hint::black_box(w);
        }
    });
    assert_eq!(info.count_total, 0);
}

#[test]
fn names_are_cut_at_a_character_boundary() {
    let long = "é".repeat(40);
    let n = ShapeName::new(&long);
    assert_eq!(n.as_str().len(), 32);
}

#[test]
fn the_payload_face_gap_is_the_panel_height_above_a_mounting_face_only() {
    let scene = CollisionScene::new(vec![structure()], [0.0; 3], 5.0).unwrap();
    let (gap, lever) = scene
        .payload_face_gap_m(&panel(), &tool_above(0.45))
        .unwrap();
    assert!((gap - 0.30).abs() < 1e-9, "{gap}");
    // The box's centre 0.135 m from the tool origin, its half diagonal sqrt(2 * 0.75² + 0.015²).
    let expected = 0.135 + (2.0 * 0.75_f64.powi(2) + 0.015_f64.powi(2)).sqrt();
    assert!((lever - expected).abs() < 1e-9, "{lever}");
    let mut floor = structure();
    floor.mounting_face = false;
    let no_face = CollisionScene::new(vec![floor], [0.0; 3], 5.0).unwrap();
    assert_eq!(
        no_face.payload_face_gap_m(&panel(), &tool_above(0.45)),
        None
    );
    assert_eq!(
        scene.payload_face_gap_m(&CarriedShapes::EMPTY, &tool_above(0.45)),
        None
    );
}
