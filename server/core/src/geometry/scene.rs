//! The obstacle scene and its clearance queries (parry3d-f64 at the boundary, no allocation per
//! query).

use super::{CarriedShapes, GeometryError, Margins, ObstacleBox, ShapeName};
use nalgebra::{Isometry3, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vec3};
use parry3d_f64::query;
use parry3d_f64::shape::{Cuboid, Segment};

/// The arm's link capsules, between the chain points shoulder, elbow, wrist centre, flange.
pub const LINK_NAMES: [&str; 3] = [
    "arm link A2-A3",
    "arm link A3-wrist",
    "arm link wrist-flange",
];

/// The approach mode of this step: the part is guided by hand with its insertion axis here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// The insertion direction in the base frame (unit).
    pub axis_in_base: Vector3<f64>,
}

/// The pair with the least clearance beyond its margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// The carried box or arm link.
    pub shape: ShapeName,
    /// The obstacle.
    pub obstacle: ShapeName,
    /// Signed distance, m (negative: overlap depth).
    pub distance_m: f64,
    /// The margin that applies to this pair, m.
    pub margin_m: f64,
    pair: Pair,
}

impl Clearance {
    /// True when the pair is closer than its margin.
    pub fn violates(&self) -> bool {
        self.distance_m < self.margin_m
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pair {
    Carried { index: usize, obstacle: usize },
    Link { index: usize, obstacle: usize },
}

#[derive(Debug, Clone)]
struct Obstacle {
    spec: ObstacleBox,
    name: ShapeName,
    cuboid: Cuboid,
    pose: Pose,
}

/// The cell's static obstacles and the arm's link radii, built once.
#[derive(Debug, Clone)]
pub struct CollisionScene {
    obstacles: Vec<Obstacle>,
    link_radii_m: [f64; 3],
    approach_cos_max: f64,
}

/// The one conversion from nalgebra to parry's glam types.
fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.coords; // x, y, z, w
    Pose::from_parts(
        Vec3::new(t.x, t.y, t.z),
        Rot3::from_xyzw(q.x, q.y, q.z, q.w),
    )
}

fn to_vec(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

impl CollisionScene {
    /// A scene of `obstacles`, link capsules of `link_radii_m` (0 leaves a link out), and the
    /// approach mode applying while the insertion axis is within `approach_tilt_max_deg` of a
    /// mounting face's inward normal.
    pub fn new(
        obstacles: Vec<ObstacleBox>,
        link_radii_m: [f64; 3],
        approach_tilt_max_deg: f64,
    ) -> Result<Self, GeometryError> {
        for (i, &r) in link_radii_m.iter().enumerate() {
            if !(r.is_finite() && r >= 0.0) {
                return Err(GeometryError::Invalid {
                    shape: LINK_NAMES[i].into(),
                    field: "radius_m",
                    value: r,
                    allowed: "finite and >= 0",
                });
            }
        }
        if !(approach_tilt_max_deg.is_finite() && (0.0..=30.0).contains(&approach_tilt_max_deg)) {
            return Err(GeometryError::Invalid {
                shape: "approach".into(),
                field: "approach_tilt_max_deg",
                value: approach_tilt_max_deg,
                allowed: "0..=30",
            });
        }
        let obstacles = obstacles
            .into_iter()
            .map(|spec| {
                super::check_box(&spec.name, &spec.half_extents_m)?;
                super::check_pose(&spec.name, &spec.base_from_box)?;
                Ok(Obstacle {
                    name: ShapeName::new(&spec.name),
                    cuboid: Cuboid::new(to_vec(&spec.half_extents_m)),
                    pose: to_pose(&spec.base_from_box),
                    spec,
                })
            })
            .collect::<Result<Vec<_>, GeometryError>>()?;
        Ok(Self {
            obstacles,
            link_radii_m,
            approach_cos_max: approach_tilt_max_deg.to_radians().cos(),
        })
    }

    /// A scene without obstacles (nothing to check).
    pub fn empty() -> Self {
        Self {
            obstacles: Vec::new(),
            link_radii_m: [0.0; 3],
            approach_cos_max: 1.0,
        }
    }

    /// The obstacles, as configured.
    pub fn obstacles(&self) -> impl Iterator<Item = &ObstacleBox> {
        self.obstacles.iter().map(|o| &o.spec)
    }

    /// The link capsules' radii, m.
    pub fn link_radii_m(&self) -> [f64; 3] {
        self.link_radii_m
    }

    /// The pair with the least clearance beyond its margin at `base_from_tool` (carried boxes)
    /// and `chain_points` (shoulder, elbow, wrist centre, flange in the base frame; None: links
    /// unchecked). None when there is no pair to check.
    pub fn worst(
        &self,
        carried: &CarriedShapes,
        base_from_tool: &Isometry3<f64>,
        chain_points: Option<&[Vector3<f64>; 4]>,
        margins: &Margins,
        approach: Option<&Approach>,
    ) -> Option<Clearance> {
        let tool = to_pose(base_from_tool);
        let mut worst: Option<Clearance> = None;
        let mut keep = |c: Clearance| {
            if worst.is_none_or(|w| c.distance_m - c.margin_m < w.distance_m - w.margin_m) {
                worst = Some(c);
            }
        };
        for (obstacle, o) in self.obstacles.iter().enumerate() {
            for (index, b) in carried.iter().enumerate() {
                let pair = Pair::Carried { index, obstacle };
                let distance_m = self.carried_distance(b, &tool, o);
                let margin_m = self.margin(margins, approach, o);
                keep(Clearance {
                    shape: b.name,
                    obstacle: o.name,
                    distance_m,
                    margin_m,
                    pair,
                });
            }
            let Some(points) = chain_points else { continue };
            for (index, name) in LINK_NAMES.iter().enumerate() {
                if self.link_radii_m[index] <= 0.0 {
                    continue;
                }
                keep(Clearance {
                    shape: ShapeName::new(name),
                    obstacle: o.name,
                    distance_m: self.link_distance(index, points, o),
                    margin_m: margins.clearance_m,
                    pair: Pair::Link { index, obstacle },
                });
            }
        }
        worst
    }

    /// The signed distance of the same pair as `of` at another pose.
    pub fn distance_of(
        &self,
        of: &Clearance,
        carried: &CarriedShapes,
        base_from_tool: &Isometry3<f64>,
        chain_points: Option<&[Vector3<f64>; 4]>,
    ) -> Option<f64> {
        match of.pair {
            Pair::Carried { index, obstacle } => {
                let b = carried.iter().nth(index)?;
                let o = self.obstacles.get(obstacle)?;
                Some(self.carried_distance(b, &to_pose(base_from_tool), o))
            }
            Pair::Link { index, obstacle } => {
                let o = self.obstacles.get(obstacle)?;
                Some(self.link_distance(index, chain_points?, o))
            }
        }
    }

    /// The least signed distance from a carried payload box to a mounting face at
    /// `base_from_tool`, m, with the payload's lever: the distance from the tool centre point to
    /// its farthest corner, m. None when no payload is carried or the scene has no mounting face.
    pub fn payload_face_gap_m(
        &self,
        carried: &CarriedShapes,
        base_from_tool: &Isometry3<f64>,
    ) -> Option<(f64, f64)> {
        let tool = to_pose(base_from_tool);
        let mut least: Option<(f64, f64)> = None;
        for b in carried
            .iter()
            .filter(|b| b.role == super::CarriedRole::Payload)
        {
            let lever = b.tool_from_box.translation.vector.norm() + b.half_extents_m.norm();
            for o in self.obstacles.iter().filter(|o| o.spec.mounting_face) {
                let gap = self.carried_distance(b, &tool, o);
                if least.is_none_or(|(g, _)| gap < g) {
                    least = Some((gap, lever));
                }
            }
        }
        least
    }

    fn margin(&self, margins: &Margins, approach: Option<&Approach>, o: &Obstacle) -> f64 {
        let inward = -(o.spec.base_from_box.rotation * Vector3::z());
        match approach {
            Some(a)
                if o.spec.mounting_face && a.axis_in_base.dot(&inward) >= self.approach_cos_max =>
            {
                margins.approach_m
            }
            _ => margins.clearance_m,
        }
    }

    fn carried_distance(&self, b: &super::CarriedBox, tool: &Pose, o: &Obstacle) -> f64 {
        let pose = *tool * to_pose(&b.tool_from_box);
        let cuboid = Cuboid::new(to_vec(&b.half_extents_m));
        let gap = query::distance(&pose, &cuboid, &o.pose, &o.cuboid).map_or(0.0, |d| d.distance);
        if gap > 0.0 {
            return gap;
        }
        // Overlap: the separating-axis separation is minus the penetration depth.
        let pos12 = pose.inv_mul(&o.pose);
        let pos21 = pos12.inverse();
        let sep = |a: &Cuboid, b: &Cuboid, p: &Pose| {
            query::sat::cuboid_cuboid_find_local_separating_normal_oneway(a, b, p).0
        };
        let edges =
            query::sat::cuboid_cuboid_find_local_separating_edge_twoway(&cuboid, &o.cuboid, &pos12)
                .0;
        sep(&cuboid, &o.cuboid, &pos12)
            .max(sep(&o.cuboid, &cuboid, &pos21))
            .max(edges)
            .min(0.0)
    }

    fn link_distance(&self, index: usize, points: &[Vector3<f64>; 4], o: &Obstacle) -> f64 {
        let segment = Segment::new(to_vec(&points[index]), to_vec(&points[index + 1]));
        let radius = self.link_radii_m[index];
        let gap = query::distance(&Pose::IDENTITY, &segment, &o.pose, &o.cuboid)
            .map_or(0.0, |d| d.distance);
        gap - radius
    }
}
