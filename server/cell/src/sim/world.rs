//! The satellite structure and what it does to the part: spring-damper contact of the part's
//! mating-face points on the mounting face (with stick-slip Coulomb friction: a tangential spring
//! anchored where contact began, sliding when it would exceed μ·N), locating pins in the part's
//! holes (radial spring, axial friction; a misaligned pin tip pushes on the mating face), and the
//! fastening joint (a stiff 6-DOF spring-damper to the pose where the part was fastened).
//!
//! Input each sensor sample: the payload pose now and one sample ago. Output: the wrench on the
//! part (base frame, torque about the base origin), split into contact and fastening.
//!
//! The collision model sees the same structure: [`StructureConfig::obstacle`] is the box behind
//! its mounting face (face extent, contact depth) that the cell keeps carried shapes away from.

use super::config::StructureConfig;
use super::load::LoadSpec;
use featherlift_core::Wrench;
use featherlift_core::geometry::ObstacleBox;
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

/// The structure's name in the collision model.
pub const STRUCTURE_OBSTACLE_NAME: &str = "structure";

impl StructureConfig {
    /// The structure as a collision box: the face's extent, from the face down to the contact
    /// depth, its +z face the mounting face.
    pub fn obstacle(&self) -> ObstacleBox {
        let half_depth = 0.5 * self.thickness_m;
        ObstacleBox {
            name: STRUCTURE_OBSTACLE_NAME.into(),
            base_from_box: self.base_from_face * Isometry3::translation(0.0, 0.0, -half_depth),
            half_extents_m: Vector3::new(self.half_extent_m.x, self.half_extent_m.y, half_depth),
            mounting_face: true,
        }
    }
}

/// Forces of the structure on the part in one sample.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StructureForces {
    pub contact_in_base: Wrench,
    pub fastening_in_base: Wrench,
    pub pins_engaged: bool,
    pub in_contact: bool,
    pub seated: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct World {
    config: StructureConfig,
    face_from_base: Isometry3<f64>,
    /// Stick anchor (face x, y) of each contact point of the payload, while in contact.
    anchors: Vec<Option<Vector2<f64>>>,
    /// The payload pose when fastened.
    fastened_at: Option<Isometry3<f64>>,
}

impl World {
    pub fn new(config: StructureConfig, max_contact_points: usize) -> Self {
        Self {
            face_from_base: config.base_from_face.inverse(),
            config,
            anchors: Vec::with_capacity(max_contact_points.max(64)),
            fastened_at: None,
        }
    }

    /// Prepares per-point state for a (new) payload; called when a payload is mounted.
    pub fn reset_for(&mut self, load: Option<&LoadSpec>) {
        self.anchors.clear();
        if let Some(load) = load {
            self.anchors
                .resize(load.contact_points_in_load_m.len(), None);
        }
        self.fastened_at = None;
    }

    pub fn fasten(&mut self, base_from_payload: Option<Isometry3<f64>>) {
        self.fastened_at = base_from_payload;
    }

    pub fn fastened(&self) -> bool {
        self.fastened_at.is_some()
    }

    /// Forces on the payload at pose `now`, which was at `before` one sample (`dt` s) ago.
    pub fn forces(
        &mut self,
        load: &LoadSpec,
        now: &Isometry3<f64>,
        before: &Isometry3<f64>,
        dt: f64,
    ) -> StructureForces {
        let mut out = StructureForces::default();
        let c = &self.config.contact;
        let face_rot = self.config.base_from_face.rotation;
        for (i, p) in load.contact_points_in_load_m.iter().enumerate() {
            let p_face = self.face_from_base * (now * Point3::from(*p));
            let p_face_before = self.face_from_base * (before * Point3::from(*p));
            let inside = p_face.x.abs() <= self.config.half_extent_m.x
                && p_face.y.abs() <= self.config.half_extent_m.y;
            if !inside || p_face.z >= 0.0 || p_face.z < -self.config.thickness_m {
                self.anchors[i] = None;
                continue;
            }
            let v = (p_face - p_face_before) / dt;
            let normal = (c.normal_stiffness_n_per_m * -p_face.z
                - c.normal_damping_n_s_per_m * v.z)
                .max(0.0);
            let xy = Vector2::new(p_face.x, p_face.y);
            let anchor = *self.anchors[i].get_or_insert(xy);
            let mut tangential = -(xy - anchor) * c.tangential_stiffness_n_per_m;
            let limit = c.friction_coefficient * normal;
            if tangential.norm() > limit {
                // Slip: the force sits on the friction cone, the anchor follows.
                tangential *= limit / tangential.norm();
                self.anchors[i] = Some(xy + tangential / c.tangential_stiffness_n_per_m);
            }
            let force = face_rot * Vector3::new(tangential.x, tangential.y, normal);
            let at = now * Point3::from(*p);
            out.contact_in_base =
                out.contact_in_base + Wrench::from_force_at_point(force, at.coords);
            out.in_contact = true;
        }
        out.pins_engaged = !self.config.pins.is_empty() && !load.pin_holes.is_empty();
        for pin in &self.config.pins {
            let engaged = self.pin_forces(pin, load, now, before, dt, &mut out);
            out.pins_engaged &= engaged;
        }
        out.seated = if self.config.pins.is_empty() {
            out.in_contact
        } else {
            out.pins_engaged
        };
        if let Some(at) = self.fastened_at {
            out.fastening_in_base = self.fastening(&at, now, before, dt, load);
        }
        out
    }

    /// Adds the forces of one pin; returns true when the pin is inside one of the holes.
    fn pin_forces(
        &self,
        pin: &super::config::LocatingPin,
        load: &LoadSpec,
        now: &Isometry3<f64>,
        before: &Isometry3<f64>,
        dt: f64,
        out: &mut StructureForces,
    ) -> bool {
        let c = &self.config.contact;
        let face_rot = self.config.base_from_face.rotation;
        let tip = Point3::new(
            pin.position_on_face_m.x,
            pin.position_on_face_m.y,
            pin.length_m,
        );
        // The hole nearest the pin decides.
        let mut nearest: Option<(f64, Point3<f64>, Point3<f64>, f64)> = None;
        for hole in &load.pin_holes {
            let mouth = self.face_from_base * (now * Point3::from(hole.mouth_in_load_m));
            let d = Vector2::new(mouth.x - tip.x, mouth.y - tip.y).norm();
            if nearest.is_none_or(|(best, ..)| d < best) {
                let before_mouth =
                    self.face_from_base * (before * Point3::from(hole.mouth_in_load_m));
                nearest = Some((d, mouth, before_mouth, hole.radius_m));
            }
        }
        let Some((d, mouth, before_mouth, hole_radius)) = nearest else {
            return false;
        };
        if mouth.z >= pin.length_m || mouth.z < -self.config.thickness_m {
            return false; // the part is above the pin tip (or not near the structure at all)
        }
        let v = (mouth - before_mouth) / dt;
        // The hole's edge over the pin's flat top (narrowed by the chamfer) as the part arrives,
        // or the hole beside the pin: the tip presses on the mating face.
        let tip_radius = pin.radius_m - pin.chamfer_m;
        let arriving = mouth.z > pin.length_m - pin.chamfer_m.max(1e-3);
        if d > hole_radius || (arriving && d > hole_radius - tip_radius) {
            // The pin tip presses on the mating face beside the hole.
            let pen = pin.length_m - mouth.z;
            let normal =
                (c.normal_stiffness_n_per_m * pen - c.normal_damping_n_s_per_m * v.z).max(0.0);
            let force = face_rot * Vector3::new(0.0, 0.0, normal);
            let at = self.config.base_from_face * tip;
            out.contact_in_base =
                out.contact_in_base + Wrench::from_force_at_point(force, at.coords);
            out.in_contact = true;
            return false;
        }
        // On the lead-in the pin is narrower: at the mouth's height a 45° cone.
        let on_cone = (mouth.z - (pin.length_m - pin.chamfer_m)).clamp(0.0, pin.chamfer_m);
        if on_cone > 0.0 {
            // On the lead-in: the hole's edge on the cone, or clear of it (the straight part of
            // the pin is still below the mouth).
            let edge = d - (hole_radius - (pin.radius_m - on_cone));
            if edge > 0.0 {
                // The normal force pushes the part back along the pin and across towards its
                // axis, equally (45°); friction is left out.
                let towards_pin = Vector2::new(tip.x - mouth.x, tip.y - mouth.y) / d;
                let pen = edge * std::f64::consts::FRAC_1_SQRT_2;
                let normal = c.pin_stiffness_n_per_m * pen * std::f64::consts::FRAC_1_SQRT_2;
                let force =
                    face_rot * Vector3::new(towards_pin.x * normal, towards_pin.y * normal, normal);
                let at = self.config.base_from_face * Point3::new(mouth.x, mouth.y, mouth.z);
                out.contact_in_base =
                    out.contact_in_base + Wrench::from_force_at_point(force, at.coords);
                out.in_contact = true;
            }
            return true;
        }
        let clearance = hole_radius - pin.radius_m;
        if d > clearance {
            let towards_pin = Vector2::new(tip.x - mouth.x, tip.y - mouth.y) / d;
            let radial = c.pin_stiffness_n_per_m * (d - clearance);
            let axial_speed = v.z;
            let axial = -c.friction_coefficient * radial * (axial_speed / 1e-3).tanh();
            let force =
                face_rot * Vector3::new(towards_pin.x * radial, towards_pin.y * radial, axial);
            let at = self.config.base_from_face
                * Point3::new(mouth.x, mouth.y, 0.5 * (mouth.z + pin.length_m));
            out.contact_in_base =
                out.contact_in_base + Wrench::from_force_at_point(force, at.coords);
            out.in_contact = true;
        }
        true
    }

    fn fastening(
        &self,
        at: &Isometry3<f64>,
        now: &Isometry3<f64>,
        before: &Isometry3<f64>,
        dt: f64,
        load: &LoadSpec,
    ) -> Wrench {
        let f = &self.config.fastening;
        // Spring acts at the centre of mass so that pure translation needs no torque.
        let com = Point3::from(load.com_in_load_m);
        let (p, p0, p_before) = (now * com, at * com, before * com);
        let v = (p - p_before) / dt;
        let force = -(p - p0) * f.linear_stiffness_n_per_m - v * f.linear_damping_n_s_per_m;
        let rot_error = (now.rotation * at.rotation.inverse()).scaled_axis();
        let omega = (now.rotation * before.rotation.inverse()).scaled_axis() / dt;
        let torque =
            -rot_error * f.angular_stiffness_n_m_per_rad - omega * f.angular_damping_n_m_s_per_rad;
        Wrench::from_force_at_point(force, p.coords) + Wrench::new(Vector3::zeros(), torque)
    }
}
