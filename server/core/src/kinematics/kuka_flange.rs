//! The two flange frames, named after what they are.
//!
//! - `flange_z_out`: the model's flange frame, what [`super::Kinematics::base_from_flange`]
//!   returns: origin at the flange centre, **Z out of the flange face** (ROS-Industrial's
//!   `tool0`).
//! - `kuka_flange`: KUKA's `$FLANGE`, what the controller's `RIst`/`RSol` report for
//!   `$TOOL = $NULLFRAME`: the same origin, **X out of the flange face** (ROS-Industrial's
//!   `flange` link). At the home pose {0, −90, 90, 0, 90, 0} it reads A 0, B 90, C 0.
//!
//! `kuka_flange = flange_z_out · Ry(−90°)`: the X axis of `$FLANGE` is the Z axis of the model's
//! frame. The wire (RSI) speaks `$FLANGE`, everything inside the product speaks `flange_z_out`;
//! the RSI driver converts at the edge with these functions.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// The rotation of KUKA's `$FLANGE` in the model's Z-out flange frame: −90° about Y.
pub fn flange_z_out_from_kuka_flange() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2)
}

/// KUKA's `$FLANGE` pose of a model flange pose (Z out).
pub fn base_from_kuka_flange(base_from_flange_z_out: &Isometry3<f64>) -> Isometry3<f64> {
    base_from_flange_z_out
        * Isometry3::from_parts(Default::default(), flange_z_out_from_kuka_flange())
}

/// The model flange pose (Z out) of KUKA's `$FLANGE` pose.
pub fn base_from_flange_z_out(base_from_kuka_flange: &Isometry3<f64>) -> Isometry3<f64> {
    base_from_kuka_flange
        * Isometry3::from_parts(
            Default::default(),
            flange_z_out_from_kuka_flange().inverse(),
        )
}

/// How far apart two poses are: the distance of their origins, mm, and the angle of the
/// rotation between them, degrees.
pub fn pose_distance_mm_deg(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let position_mm = (a.translation.vector - b.translation.vector).norm() * 1e3;
    let rotation_deg = a.rotation.angle_to(&b.rotation).to_degrees();
    (position_mm, rotation_deg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kuka_flange_x_is_the_model_flange_z_and_the_two_conversions_invert() {
        let q = flange_z_out_from_kuka_flange();
        assert!((q * Vector3::x() - Vector3::z()).norm() < 1e-12);
        let pose = Isometry3::new(Vector3::new(1.0, -0.2, 0.7), Vector3::new(0.3, -1.1, 0.4));
        let back = base_from_flange_z_out(&base_from_kuka_flange(&pose));
        assert!((back.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn a_z_out_flange_facing_down_is_a_kuka_flange_at_b_90() {
        // Flange face down, model X along base +X: Z out = base −Z.
        let down = Isometry3::from_parts(
            Default::default(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
        );
        let kuka = crate::frames::KukaFrame::from_isometry(&base_from_kuka_flange(&down));
        assert!((kuka.b_deg - 90.0).abs() < 1e-9, "{kuka:?}");
        assert!(
            (kuka.a_deg - kuka.c_deg).abs() < 1e-9 || kuka.a_deg.abs() < 1e-9,
            "{kuka:?}"
        );
    }
}
