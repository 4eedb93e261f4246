//! Drawing primitives of the 3D scene, and the matrix that maps each one's unit mesh into the
//! robot base frame.
//!
//! The scene model ([`crate::scene`]) produces a list of [`Shape`]s in the base frame (metres,
//! +Z up for a floor-mounted KUKA). The renderer keeps one GPU mesh per [`ShapeKind`] (unit
//! cylinder and cone along +X in [0, 1] with radius 1, unit sphere, cube in [-1, 1]³, the
//! conventions of three-d's `CpuMesh`) and draws every shape as an instance with the matrix from
//! [`Shape::unit_transform`], so nothing is re-uploaded but a few matrices per frame.

use nalgebra::{Isometry3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// An sRGB colour with alpha (alpha < 255 is drawn translucent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub u8);

impl Rgba {
    /// True when the shape must go through the transparent pass.
    pub fn is_translucent(self) -> bool {
        self.3 < 255
    }
}

/// Which unit mesh a shape instantiates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ShapeKind {
    /// Cylinder along +X, x in [0, 1], radius 1.
    Cylinder,
    /// Cone along +X, base radius 1 at x = 0, apex at x = 1.
    Cone,
    /// Sphere of radius 1 at the origin.
    Sphere,
    /// Cube [-1, 1]³.
    Cuboid,
}

/// A primitive in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geometry {
    /// A round bar from `from` to `to`.
    Cylinder {
        /// Start of the axis, m.
        from: Point3<f64>,
        /// End of the axis, m.
        to: Point3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
    /// A cone from its base centre `from` to its apex `to`.
    Cone {
        /// Centre of the base, m.
        from: Point3<f64>,
        /// Apex, m.
        to: Point3<f64>,
        /// Base radius, m.
        radius_m: f64,
    },
    /// A ball.
    Sphere {
        /// Centre, m.
        center: Point3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
    /// A box.
    Cuboid {
        /// Pose of the box centre in the base frame.
        base_from_box: Isometry3<f64>,
        /// Half the edge lengths along the box's own axes, m.
        half_extents_m: Vector3<f64>,
    },
}

/// What a shape stands for, so tests (and the legend) can find it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Floor and robot base.
    Floor,
    /// A link or joint of the arm.
    Arm,
    /// The F/T sensor between flange and fixture.
    Sensor,
    /// The assembly fixture.
    Fixture,
    /// The satellite part carried.
    Part,
    /// The satellite main structure.
    Structure,
    /// The estimated centre of mass of the fixture.
    FixtureCom,
    /// The estimated centre of mass of the part.
    PartCom,
    /// The external force arrow at the tool.
    Force,
    /// The external torque arc at the tool.
    Torque,
    /// The Fmin dead-band sphere around the tool.
    FminSphere,
    /// The Fmax stop shell around the tool.
    FmaxShell,
    /// The gravity vector at the load's centre of mass.
    Gravity,
    /// The virtual hand's push (simulation).
    Hand,
}

/// One drawable shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// What it is.
    pub geometry: Geometry,
    /// Colour.
    pub color: Rgba,
    /// What it stands for.
    pub role: Role,
}

impl Shape {
    /// The unit mesh this shape instantiates.
    pub fn kind(&self) -> ShapeKind {
        match self.geometry {
            Geometry::Cylinder { .. } => ShapeKind::Cylinder,
            Geometry::Cone { .. } => ShapeKind::Cone,
            Geometry::Sphere { .. } => ShapeKind::Sphere,
            Geometry::Cuboid { .. } => ShapeKind::Cuboid,
        }
    }

    /// The matrix mapping the unit mesh of [`Shape::kind`] onto this shape, in the base frame.
    /// Degenerate shapes (zero length, non-finite input) give `None` and are not drawn.
    pub fn unit_transform(&self) -> Option<Matrix4<f64>> {
        let m = match self.geometry {
            Geometry::Cylinder { from, to, radius_m } | Geometry::Cone { from, to, radius_m } => {
                along_x(from, to, radius_m)?
            }
            Geometry::Sphere { center, radius_m } => {
                Translation3::from(center.coords).to_homogeneous() * Matrix4::new_scaling(radius_m)
            }
            Geometry::Cuboid {
                base_from_box,
                half_extents_m,
            } => base_from_box.to_homogeneous() * Matrix4::new_nonuniform_scaling(&half_extents_m),
        };
        m.iter().all(|v| v.is_finite()).then_some(m)
    }
}

/// Maps the unit X segment [0, 1] with radius 1 onto the segment `from`→`to` with `radius_m`.
fn along_x(from: Point3<f64>, to: Point3<f64>, radius_m: f64) -> Option<Matrix4<f64>> {
    let axis = to - from;
    let length = axis.norm();
    if !length.is_finite() || length <= 1e-9 || !radius_m.is_finite() {
        return None;
    }
    let rotation = UnitQuaternion::rotation_between(&Vector3::x(), &axis).unwrap_or_else(|| {
        // Exactly opposite to +X: turn half a revolution about Z.
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(
            &Vector3::z_axis(),
            std::f64::consts::PI,
        ))
    });
    Some(
        Translation3::from(from.coords).to_homogeneous()
            * rotation.to_homogeneous()
            * Matrix4::new_nonuniform_scaling(&Vector3::new(length, radius_m, radius_m)),
    )
}

/// An arrow from `tail` along `vector`: a shaft and a cone head (head ≤ 35 % of the length).
pub fn arrow(
    tail: Point3<f64>,
    vector: Vector3<f64>,
    radius_m: f64,
    color: Rgba,
    role: Role,
) -> Vec<Shape> {
    let length = vector.norm();
    if !length.is_finite() || length <= 1e-6 {
        return Vec::new();
    }
    let dir = vector / length;
    let head_m = (radius_m * 5.0).min(length * 0.35);
    let neck = tail + dir * (length - head_m);
    vec![
        Shape {
            geometry: Geometry::Cylinder {
                from: tail,
                to: neck,
                radius_m,
            },
            color,
            role,
        },
        Shape {
            geometry: Geometry::Cone {
                from: neck,
                to: tail + vector,
                radius_m: radius_m * 2.4,
            },
            color,
            role,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;

    fn apply(m: &Matrix4<f64>, p: [f64; 3]) -> Vector3<f64> {
        (m * Vector4::new(p[0], p[1], p[2], 1.0)).xyz()
    }

    #[test]
    fn cylinder_unit_ends_land_on_the_segment() {
        let from = Point3::new(1.0, 2.0, 3.0);
        for to in [
            Point3::new(1.0, 2.0, 4.5),
            Point3::new(-2.0, 2.0, 3.0),
            Point3::new(0.3, -1.0, 0.2),
        ] {
            let s = Shape {
                geometry: Geometry::Cylinder {
                    from,
                    to,
                    radius_m: 0.1,
                },
                color: Rgba(0, 0, 0, 255),
                role: Role::Arm,
            };
            let m = s.unit_transform().unwrap();
            assert!((apply(&m, [0.0, 0.0, 0.0]) - from.coords).norm() < 1e-12);
            assert!((apply(&m, [1.0, 0.0, 0.0]) - to.coords).norm() < 1e-12);
            // A point on the unit rim is one radius from the axis.
            let rim = apply(&m, [0.0, 1.0, 0.0]);
            assert!(((rim - from.coords).norm() - 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn degenerate_shapes_are_skipped() {
        let p = Point3::new(0.0, 0.0, 0.0);
        let s = Shape {
            geometry: Geometry::Cylinder {
                from: p,
                to: p,
                radius_m: 0.1,
            },
            color: Rgba(0, 0, 0, 255),
            role: Role::Arm,
        };
        assert!(s.unit_transform().is_none());
        let nan = Shape {
            geometry: Geometry::Sphere {
                center: Point3::new(f64::NAN, 0.0, 0.0),
                radius_m: 1.0,
            },
            ..s
        };
        assert!(nan.unit_transform().is_none());
    }

    #[test]
    fn cuboid_corners_follow_the_pose() {
        let pose = Isometry3::new(
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::z() * std::f64::consts::FRAC_PI_2,
        );
        let s = Shape {
            geometry: Geometry::Cuboid {
                base_from_box: pose,
                half_extents_m: Vector3::new(2.0, 1.0, 0.5),
            },
            color: Rgba(0, 0, 0, 255),
            role: Role::Part,
        };
        let corner = apply(&s.unit_transform().unwrap(), [1.0, 0.0, 0.0]);
        assert!((corner - Vector3::new(0.0, 2.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn arrow_tip_is_at_tail_plus_vector() {
        let tail = Point3::new(0.5, 0.0, 1.0);
        let v = Vector3::new(0.0, -0.3, 0.0);
        let parts = arrow(tail, v, 0.01, Rgba(255, 0, 0, 255), Role::Force);
        assert_eq!(parts.len(), 2);
        let Geometry::Cone { to, .. } = parts[1].geometry else {
            panic!("head is a cone")
        };
        assert!((to - (tail + v)).norm() < 1e-12);
        assert!(
            arrow(
                tail,
                Vector3::zeros(),
                0.01,
                Rgba(0, 0, 0, 255),
                Role::Force
            )
            .is_empty()
        );
    }
}
