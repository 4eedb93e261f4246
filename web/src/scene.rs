//! The live 3D scene as pure data: what to draw, where, in the robot base frame.
//!
//! Data flow: telemetry and the robot model (decoded in the wasm layer, converted to SI) fill a
//! [`SceneInput`]; [`build`] turns it into a list of [`Shape`]s; the renderer instantiates them.
//! Nothing here touches the GPU, so every geometric rule (the arm follows the kinematic chain,
//! the force arrow scales against the Fmax shell, the COM markers ride with the tool) is tested
//! natively.

use crate::shapes::{Geometry, Rgba, Role, Shape, arrow};
use featherlift_core::Wrench;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// Radius at which the Fmax shell is drawn, m; the force arrow uses the same scale, so the arrow
/// tip leaves the shell exactly when |F| exceeds Fmax.
pub const FMAX_SHELL_RADIUS_M: f64 = 0.45;
/// Radius of the torque arc around its axis, m.
pub const TORQUE_ARC_RADIUS_M: f64 = 0.22;
/// Arc sweep at Mmax, rad (300°).
pub const TORQUE_ARC_SWEEP_AT_MMAX_RAD: f64 = 300.0 * std::f64::consts::PI / 180.0;
/// Drawn length of the gravity vector, m (its direction is what matters; the weight is in the
/// panel).
pub const GRAVITY_ARROW_M: f64 = 0.6;

/// A load (fixture or part) as a box fixed to the tool, with its estimated centre of mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadView {
    /// Pose of the box centre in the tool frame.
    pub tool_from_box: Isometry3<f64>,
    /// Half edge lengths, m.
    pub half_extents_m: Vector3<f64>,
    /// Estimated centre of mass in the tool frame, m; `None` before calibration.
    pub com_in_tool_m: Option<Vector3<f64>>,
}

/// The force and torque thresholds of the follow law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Dead band, N.
    pub fmin_n: f64,
    /// Stop limit, N.
    pub fmax_n: f64,
    /// Torque dead band, N·m.
    pub mmin_nm: f64,
    /// Torque stop limit, N·m.
    pub mmax_nm: f64,
}

impl Default for Thresholds {
    /// The paper's settings: (10 N, 30 N), (2 N·m, 5 N·m).
    fn default() -> Self {
        Self {
            fmin_n: 10.0,
            fmax_n: 30.0,
            mmin_nm: 2.0,
            mmax_nm: 5.0,
        }
    }
}

/// Everything the scene shows, in SI and the base frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneInput {
    /// Joint origins from the base up to the flange (the kinematic chain at the current joints).
    pub chain_in_base_m: Vec<Point3<f64>>,
    /// The flange (sensor mounting face) pose.
    pub base_from_flange: Option<Isometry3<f64>>,
    /// The tool (control) frame pose.
    pub base_from_tool: Option<Isometry3<f64>>,
    /// The fixture, when mounted.
    pub fixture: Option<LoadView>,
    /// The part, when mounted.
    pub part: Option<LoadView>,
    /// The satellite main structure: pose of its centre and half extents.
    pub structure: Option<(Isometry3<f64>, Vector3<f64>)>,
    /// The external wrench in the tool frame; `None` when there is no valid estimate.
    pub wrench_in_tool: Option<Wrench>,
    /// Gravity in the base frame (direction used), m/s².
    pub gravity_in_base: Option<Vector3<f64>>,
    /// The thresholds, for the sphere and shell.
    pub thresholds: Thresholds,
    /// A limit has tripped: the shell turns solid red.
    pub limit_tripped: bool,
    /// The virtual hand's push in the base frame, N (simulation only).
    pub hand_force_in_base: Option<Vector3<f64>>,
}

const ORANGE: Rgba = Rgba(242, 120, 24, 255);
const DARK: Rgba = Rgba(60, 64, 70, 255);
const FLOOR: Rgba = Rgba(200, 204, 208, 255);
const SENSOR: Rgba = Rgba(30, 30, 34, 255);
const FIXTURE: Rgba = Rgba(110, 118, 128, 255);
const PART: Rgba = Rgba(214, 176, 64, 255);
const STRUCTURE: Rgba = Rgba(150, 170, 196, 255);
const FORCE: Rgba = Rgba(220, 30, 40, 255);
const TORQUE: Rgba = Rgba(160, 40, 200, 255);
const GRAVITY: Rgba = Rgba(30, 90, 220, 255);
const FMIN: Rgba = Rgba(40, 180, 80, 60);
const FMAX: Rgba = Rgba(230, 120, 20, 45);
const FMAX_TRIPPED: Rgba = Rgba(230, 20, 20, 110);
const HAND: Rgba = Rgba(20, 160, 170, 255);

/// The shapes of the scene, opaque ones first, translucent shells last.
pub fn build(input: &SceneInput) -> Vec<Shape> {
    let mut shapes = floor_and_structure(input);
    shapes.extend(arm(&input.chain_in_base_m));
    if let (Some(flange), Some(tool)) = (input.base_from_flange, input.base_from_tool) {
        shapes.extend(sensor(&flange));
        shapes.extend(loads(input, &tool));
        shapes.extend(wrench_overlay(input, &tool));
    }
    shapes.sort_by_key(|s| s.color.is_translucent());
    shapes
}

fn floor_and_structure(input: &SceneInput) -> Vec<Shape> {
    let mut out = vec![Shape {
        geometry: Geometry::Cuboid {
            base_from_box: Isometry3::translation(0.8, 0.0, -0.01),
            half_extents_m: Vector3::new(3.0, 3.0, 0.01),
        },
        color: FLOOR,
        role: Role::Floor,
    }];
    if let Some((base_from_box, half_extents_m)) = input.structure {
        out.push(Shape {
            geometry: Geometry::Cuboid {
                base_from_box,
                half_extents_m,
            },
            color: STRUCTURE,
            role: Role::Structure,
        });
    }
    out
}

/// Links as bars between consecutive joint origins, joints as balls; radii taper to the wrist.
fn arm(chain: &[Point3<f64>]) -> Vec<Shape> {
    let mut out = Vec::new();
    let n = chain.len();
    for (i, pair) in chain.windows(2).enumerate() {
        let taper = 1.0 - 0.6 * i as f64 / n.max(1) as f64;
        out.push(Shape {
            geometry: Geometry::Cylinder {
                from: pair[0],
                to: pair[1],
                radius_m: 0.16 * taper,
            },
            color: if i == 0 { DARK } else { ORANGE },
            role: Role::Arm,
        });
    }
    for (i, p) in chain.iter().enumerate().skip(1) {
        let taper = 1.0 - 0.6 * i as f64 / n.max(1) as f64;
        out.push(Shape {
            geometry: Geometry::Sphere {
                center: *p,
                radius_m: 0.2 * taper,
            },
            color: DARK,
            role: Role::Arm,
        });
    }
    out
}

fn sensor(flange: &Isometry3<f64>) -> Vec<Shape> {
    // The Omega191 is a 191 mm disc, ~56 mm thick, on the flange's +Z.
    let from = Point3::from(flange.translation.vector);
    let to = flange * Point3::new(0.0, 0.0, 0.056);
    vec![Shape {
        geometry: Geometry::Cylinder {
            from,
            to,
            radius_m: 0.0955,
        },
        color: SENSOR,
        role: Role::Sensor,
    }]
}

fn loads(input: &SceneInput, tool: &Isometry3<f64>) -> Vec<Shape> {
    let mut out = Vec::new();
    let pairs = [
        (input.fixture, FIXTURE, Role::Fixture, Role::FixtureCom),
        (input.part, PART, Role::Part, Role::PartCom),
    ];
    for (load, color, role, com_role) in pairs {
        let Some(load) = load else { continue };
        out.push(Shape {
            geometry: Geometry::Cuboid {
                base_from_box: tool * load.tool_from_box,
                half_extents_m: load.half_extents_m,
            },
            color,
            role,
        });
        if let Some(com) = load.com_in_tool_m {
            let center = tool * Point3::from(com);
            out.push(Shape {
                geometry: Geometry::Sphere {
                    center,
                    radius_m: 0.045,
                },
                color: if com_role == Role::PartCom {
                    GRAVITY
                } else {
                    DARK
                },
                role: com_role,
            });
            if let Some(g) = input.gravity_in_base.filter(|g| g.norm() > 1e-9) {
                out.extend(arrow(
                    center,
                    g.normalize() * GRAVITY_ARROW_M,
                    0.012,
                    GRAVITY,
                    Role::Gravity,
                ));
            }
        }
    }
    out
}

/// The force arrow (scaled so that |F| = Fmax reaches the shell), the torque arc, the Fmin
/// sphere and the Fmax shell, all centred on the tool origin.
fn wrench_overlay(input: &SceneInput, tool: &Isometry3<f64>) -> Vec<Shape> {
    let th = input.thresholds;
    let origin = Point3::from(tool.translation.vector);
    let m_per_n = FMAX_SHELL_RADIUS_M / th.fmax_n.max(1e-6);
    let mut out = Vec::new();
    if let Some(w) = input.wrench_in_tool.filter(|w| w.is_finite()) {
        let force_in_base = tool.rotation * w.force;
        // Beyond 1.5 Fmax the arrow stops growing (it would leave the view).
        let shown = force_in_base * m_per_n;
        let shown = shown.cap_magnitude(1.5 * FMAX_SHELL_RADIUS_M);
        out.extend(arrow(origin, shown, 0.014, FORCE, Role::Force));
        out.extend(torque_arc(origin, tool.rotation * w.torque, th.mmax_nm));
    }
    if let Some(h) = input
        .hand_force_in_base
        .filter(|h| h.iter().all(|c| c.is_finite()))
    {
        let tip = origin - h.cap_magnitude(1.5 * th.fmax_n) * m_per_n;
        out.extend(arrow(tip, origin - tip, 0.02, HAND, Role::Hand));
    }
    out.push(Shape {
        geometry: Geometry::Sphere {
            center: origin,
            radius_m: th.fmin_n * m_per_n,
        },
        color: FMIN,
        role: Role::FminSphere,
    });
    out.push(Shape {
        geometry: Geometry::Sphere {
            center: origin,
            radius_m: FMAX_SHELL_RADIUS_M,
        },
        color: if input.limit_tripped {
            FMAX_TRIPPED
        } else {
            FMAX
        },
        role: Role::FmaxShell,
    });
    out
}

/// An arc of bars around the torque axis whose sweep grows with |M| (300° at Mmax), with a cone
/// at its end showing the sense of rotation (right-hand rule).
pub fn torque_arc(center: Point3<f64>, torque_in_base: Vector3<f64>, mmax_nm: f64) -> Vec<Shape> {
    let magnitude = torque_in_base.norm();
    if !magnitude.is_finite() || magnitude <= 1e-6 || !mmax_nm.is_finite() || mmax_nm <= 0.0 {
        return Vec::new();
    }
    let axis = torque_in_base / magnitude;
    let sweep = (magnitude / mmax_nm).min(1.2) * TORQUE_ARC_SWEEP_AT_MMAX_RAD;
    // A radius vector perpendicular to the axis.
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let radial = axis.cross(&helper).normalize() * TORQUE_ARC_RADIUS_M;
    let steps = ((sweep / 0.2).ceil() as usize).clamp(2, 40);
    let point = |k: usize| {
        let angle = sweep * k as f64 / steps as f64;
        let rot = UnitQuaternion::from_scaled_axis(axis * angle);
        center + rot * radial
    };
    let mut out = Vec::with_capacity(steps + 1);
    for k in 0..steps {
        out.push(Shape {
            geometry: Geometry::Cylinder {
                from: point(k),
                to: point(k + 1),
                radius_m: 0.01,
            },
            color: TORQUE,
            role: Role::Torque,
        });
    }
    let end = point(steps);
    let tangent = axis.cross(&(end - center)).normalize() * 0.06;
    out.push(Shape {
        geometry: Geometry::Cone {
            from: end,
            to: end + tangent,
            radius_m: 0.025,
        },
        color: TORQUE,
        role: Role::Torque,
    });
    out
}

#[cfg(test)]
#[path = "scene_tests.rs"]
mod tests;
