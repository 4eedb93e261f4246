//! KUKA's A/B/C angles and poses at the controller's edge.
//!
//! KUKA writes an orientation as three angles in degrees: A about Z, then B about the new Y′, then
//! C about the newest X″ (intrinsic Z-Y′-X″), so `R = Rz(A) · Ry(B) · Rx(C)`. Positions are in
//! millimetres. Inside Featherlift everything is SI; these functions are the only place where
//! A/B/C degrees and millimetres meet rotations and metres.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A KUKA Cartesian frame as the controller writes it: X/Y/Z in mm, A/B/C in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct KukaFrame {
    /// X, mm.
    pub x_mm: f64,
    /// Y, mm.
    pub y_mm: f64,
    /// Z, mm.
    pub z_mm: f64,
    /// A (about Z), degrees.
    pub a_deg: f64,
    /// B (about Y′), degrees.
    pub b_deg: f64,
    /// C (about X″), degrees.
    pub c_deg: f64,
}

impl KukaFrame {
    /// True when all six values are finite.
    pub fn is_finite(&self) -> bool {
        [
            self.x_mm, self.y_mm, self.z_mm, self.a_deg, self.b_deg, self.c_deg,
        ]
        .iter()
        .all(|v| v.is_finite())
    }

    /// The rigid transform this frame describes (metres, radians).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.x_mm * 1e-3, self.y_mm * 1e-3, self.z_mm * 1e-3),
            rotation_from_abc_deg(self.a_deg, self.b_deg, self.c_deg),
        )
    }

    /// The KUKA frame of a rigid transform.
    pub fn from_isometry(pose: &Isometry3<f64>) -> Self {
        let t: Vector3<f64> = pose.translation.vector * 1e3;
        let (a_deg, b_deg, c_deg) = abc_deg_from_rotation(&pose.rotation);
        Self {
            x_mm: t.x,
            y_mm: t.y,
            z_mm: t.z,
            a_deg,
            b_deg,
            c_deg,
        }
    }
}

/// `R = Rz(A) · Ry(B) · Rx(C)` from KUKA angles in degrees.
pub fn rotation_from_abc_deg(a_deg: f64, b_deg: f64, c_deg: f64) -> UnitQuaternion<f64> {
    // nalgebra's from_euler_angles(roll, pitch, yaw) is Rz(yaw) · Ry(pitch) · Rx(roll).
    UnitQuaternion::from_euler_angles(c_deg.to_radians(), b_deg.to_radians(), a_deg.to_radians())
}

/// KUKA angles (A, B, C) in degrees of a rotation, with B in [-90°, 90°] and A, C in (-180°, 180°].
/// At B = ±90° (gimbal lock) only A ∓ C is defined; C is then reported as 0.
pub fn abc_deg_from_rotation(rotation: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let m = rotation.to_rotation_matrix();
    let m = m.matrix();
    // m[(2,0)] = -sin B
    let sin_b = (-m[(2, 0)]).clamp(-1.0, 1.0);
    let b = sin_b.asin();
    let cos_b = b.cos();
    let (a, c) = if cos_b > 1e-9 {
        (m[(1, 0)].atan2(m[(0, 0)]), m[(2, 1)].atan2(m[(2, 2)]))
    } else {
        // Gimbal lock: R = Rz(A ∓ C) · Ry(±90°) (sign per B); put everything into A.
        let a = (-m[(0, 1)]).atan2(m[(1, 1)]);
        (a, 0.0)
    };
    (
        normalize_deg(a.to_degrees()),
        b.to_degrees(),
        normalize_deg(c.to_degrees()),
    )
}

fn normalize_deg(angle_deg: f64) -> f64 {
    let mut a = angle_deg % 360.0;
    if a <= -180.0 {
        a += 360.0;
    } else if a > 180.0 {
        a -= 360.0;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> bool {
        a.angle_to(b) < 1e-9
    }

    #[test]
    fn a_alone_is_a_rotation_about_z() {
        let r = rotation_from_abc_deg(90.0, 0.0, 0.0);
        let x = r * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn order_is_z_then_new_y_then_newest_x() {
        // R = Rz(90)·Ry(90): A = 90° about Z first, then B = 90° about the new Y.
        let r = rotation_from_abc_deg(90.0, 90.0, 0.0).to_rotation_matrix();
        // Ry(90) maps z to x; Rz(90) maps x to y: tool Z points along world +Y.
        let z_tool_in_world = r * Vector3::z();
        assert!((z_tool_in_world - Vector3::y()).norm() < 1e-12);
        // Tool X: Ry(90) maps x to -z; Rz keeps -z.
        assert!((r * Vector3::x() - (-Vector3::z())).norm() < 1e-12);
    }

    #[test]
    fn known_flange_down_pose() {
        // A common KUKA pose: A=0, B=90, C=0 points the tool Z axis along world +X, and
        // A=0, B=0, C=180 points it straight down.
        let r = rotation_from_abc_deg(0.0, 0.0, 180.0);
        assert!((r * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn gimbal_lock_round_trips_the_rotation() {
        for &(a, c) in &[(30.0, 20.0), (-120.0, 45.0), (0.0, 0.0)] {
            for &b in &[90.0, -90.0] {
                let r = rotation_from_abc_deg(a, b, c);
                let (a2, b2, c2) = abc_deg_from_rotation(&r);
                assert!(
                    close(&r, &rotation_from_abc_deg(a2, b2, c2)),
                    "a={a} b={b} c={c}"
                );
            }
        }
    }

    #[test]
    fn frame_round_trip_in_millimetres() {
        let f = KukaFrame {
            x_mm: 1200.5,
            y_mm: -3.25,
            z_mm: 1650.2,
            a_deg: 10.0,
            b_deg: 80.0,
            c_deg: -170.0,
        };
        let back = KukaFrame::from_isometry(&f.to_isometry());
        assert!((back.x_mm - f.x_mm).abs() < 1e-9);
        assert!((back.a_deg - f.a_deg).abs() < 1e-9);
        assert!((back.b_deg - f.b_deg).abs() < 1e-9);
        assert!((back.c_deg - f.c_deg).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn abc_round_trip(a in -179.9f64..180.0, b in -89.9f64..89.9, c in -179.9f64..180.0) {
            let r = rotation_from_abc_deg(a, b, c);
            let (a2, b2, c2) = abc_deg_from_rotation(&r);
            prop_assert!((a2 - a).abs() < 1e-6 && (b2 - b).abs() < 1e-6 && (c2 - c).abs() < 1e-6,
                "({a},{b},{c}) -> ({a2},{b2},{c2})");
        }

        #[test]
        fn rotation_round_trip(v in prop::array::uniform3(-3.1f64..3.1)) {
            let r = UnitQuaternion::from_scaled_axis(Vector3::from(v));
            let (a, b, c) = abc_deg_from_rotation(&r);
            prop_assert!(close(&r, &rotation_from_abc_deg(a, b, c)));
        }
    }
}
