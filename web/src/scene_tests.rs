//! Tests of the scene model against hand-computed geometry.

use super::*;
use crate::shapes::Geometry;

fn tool_at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

fn input_with_wrench(force: Vector3<f64>, torque: Vector3<f64>) -> SceneInput {
    SceneInput {
        chain_in_base_m: vec![
            Point3::origin(),
            Point3::new(0.0, 0.0, 0.675),
            Point3::new(0.35, 0.0, 0.675),
            Point3::new(1.5, 0.0, 0.675),
            Point3::new(2.5, 0.0, 0.634),
            Point3::new(2.74, 0.0, 0.634),
        ],
        base_from_flange: Some(tool_at(2.74, 0.0, 0.634)),
        base_from_tool: Some(tool_at(2.74, 0.0, 0.3)),
        part: Some(LoadView {
            tool_from_box: Isometry3::identity(),
            half_extents_m: Vector3::new(0.75, 0.75, 0.015),
            com_in_tool_m: Some(Vector3::new(0.01, 0.0, -0.02)),
        }),
        wrench_in_tool: Some(Wrench::new(force, torque)),
        gravity_in_base: Some(Vector3::new(0.0, 0.0, -9.81)),
        ..SceneInput::default()
    }
}

fn with_role(shapes: &[Shape], role: Role) -> Vec<Shape> {
    shapes.iter().copied().filter(|s| s.role == role).collect()
}

#[test]
fn the_arm_follows_the_chain_end_to_end() {
    let input = input_with_wrench(Vector3::zeros(), Vector3::zeros());
    let shapes = build(&input);
    let bars: Vec<_> = with_role(&shapes, Role::Arm)
        .into_iter()
        .filter_map(|s| match s.geometry {
            Geometry::Cylinder { from, to, .. } => Some((from, to)),
            _ => None,
        })
        .collect();
    assert_eq!(bars.len(), input.chain_in_base_m.len() - 1);
    assert_eq!(bars[0].0, input.chain_in_base_m[0]);
    assert_eq!(
        bars.last().unwrap().1,
        *input.chain_in_base_m.last().unwrap()
    );
}

#[test]
fn force_at_fmax_reaches_the_shell_exactly() {
    let th = Thresholds::default();
    let input = input_with_wrench(Vector3::new(0.0, th.fmax_n, 0.0), Vector3::zeros());
    let shapes = build(&input);
    let force = with_role(&shapes, Role::Force);
    let Geometry::Cone { to, .. } = force[1].geometry else {
        panic!("arrow head")
    };
    let origin = Point3::new(2.74, 0.0, 0.3);
    assert!(((to - origin).norm() - FMAX_SHELL_RADIUS_M).abs() < 1e-12);
    // And points along +Y of the tool (here the tool axes are the base axes).
    assert!((to - origin).normalize().dot(&Vector3::y()) > 0.9999);
    let fmin = with_role(&shapes, Role::FminSphere);
    let Geometry::Sphere { radius_m, .. } = fmin[0].geometry else {
        panic!("sphere")
    };
    assert!((radius_m - FMAX_SHELL_RADIUS_M * th.fmin_n / th.fmax_n).abs() < 1e-12);
}

#[test]
fn force_is_rotated_from_tool_to_base() {
    let mut input = input_with_wrench(Vector3::new(20.0, 0.0, 0.0), Vector3::zeros());
    // Tool turned 90° about base Z: tool +X is base +Y.
    let tool = Isometry3::new(
        Vector3::new(2.74, 0.0, 0.3),
        Vector3::z() * std::f64::consts::FRAC_PI_2,
    );
    input.base_from_tool = Some(tool);
    let shapes = build(&input);
    let Geometry::Cone { to, .. } = with_role(&shapes, Role::Force)[1].geometry else {
        panic!("arrow head")
    };
    let dir = (to - Point3::new(2.74, 0.0, 0.3)).normalize();
    assert!(dir.dot(&Vector3::y()) > 0.9999, "{dir}");
}

#[test]
fn huge_forces_are_capped_and_shell_turns_red_when_tripped() {
    let mut input = input_with_wrench(Vector3::new(0.0, 0.0, 7000.0), Vector3::zeros());
    input.limit_tripped = true;
    let shapes = build(&input);
    let Geometry::Cone { to, .. } = with_role(&shapes, Role::Force)[1].geometry else {
        panic!("arrow head")
    };
    assert!((to - Point3::new(2.74, 0.0, 0.3)).norm() <= 1.5 * FMAX_SHELL_RADIUS_M + 1e-9);
    let shell = with_role(&shapes, Role::FmaxShell)[0];
    assert!(shell.color.0 > 200 && shell.color.1 < 50);
    // Translucent shells are drawn last.
    assert!(shapes.last().unwrap().color.is_translucent());
}

#[test]
fn torque_arc_sweep_grows_with_the_moment_and_turns_right_handed() {
    let center = Point3::origin();
    let small = torque_arc(center, Vector3::new(0.0, 0.0, 1.0), 5.0);
    let big = torque_arc(center, Vector3::new(0.0, 0.0, 5.0), 5.0);
    assert!(big.len() > small.len());
    assert!(torque_arc(center, Vector3::zeros(), 5.0).is_empty());
    // All points lie on the circle in the plane normal to the axis.
    for s in &big {
        if let Geometry::Cylinder { from, .. } = s.geometry {
            assert!((from.coords.norm() - TORQUE_ARC_RADIUS_M).abs() < 1e-9);
            assert!(from.z.abs() < 1e-12);
        }
    }
    // Right-hand rule about +Z: from the start point, the arc first moves counter-clockwise.
    let Geometry::Cylinder { from, to, .. } = big[0].geometry else {
        panic!("bar")
    };
    assert!(from.coords.cross(&to.coords).z > 0.0);
}

#[test]
fn com_marker_and_gravity_ride_with_the_tool() {
    let input = input_with_wrench(Vector3::zeros(), Vector3::zeros());
    let shapes = build(&input);
    let Geometry::Sphere { center, .. } = with_role(&shapes, Role::PartCom)[0].geometry else {
        panic!("com")
    };
    assert!((center - Point3::new(2.75, 0.0, 0.28)).norm() < 1e-12);
    let g = with_role(&shapes, Role::Gravity);
    let Geometry::Cone { to, .. } = g[1].geometry else {
        panic!("gravity head")
    };
    assert!((to - (center - Vector3::z() * GRAVITY_ARROW_M)).norm() < 1e-12);
}

#[test]
fn no_wrench_estimate_draws_no_arrow_but_keeps_the_bands() {
    let mut input = input_with_wrench(Vector3::zeros(), Vector3::zeros());
    input.wrench_in_tool = None;
    let shapes = build(&input);
    assert!(with_role(&shapes, Role::Force).is_empty());
    assert_eq!(with_role(&shapes, Role::FmaxShell).len(), 1);
    let nan = input_with_wrench(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    assert!(with_role(&build(&nan), Role::Force).is_empty());
}

#[test]
fn every_shape_of_a_full_scene_is_drawable() {
    let mut input = input_with_wrench(Vector3::new(5.0, -12.0, 3.0), Vector3::new(0.5, 1.0, -2.0));
    input.structure = Some((
        Isometry3::translation(2.7, 0.0, -0.6),
        Vector3::new(1.0, 1.0, 0.6),
    ));
    input.hand_force_in_base = Some(Vector3::new(0.0, 15.0, 0.0));
    for s in build(&input) {
        assert!(s.unit_transform().is_some(), "{s:?}");
    }
}
