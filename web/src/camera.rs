//! The orbit camera and picking, as pure geometry (base frame, +Z up, metres).
//!
//! Pointer drags orbit the camera about its target, the wheel zooms; the renderer reads
//! [`OrbitCamera::eye`] each frame. For the virtual hand, [`OrbitCamera::ray`] turns a pixel into
//! a ray, [`ray_hits_box`] tells whether it lands on the part, and [`OrbitCamera::screen_axes`]
//! turns a drag on screen into a push direction in the base frame.

use nalgebra::{Isometry3, Point3, Vector3};

/// Vertical field of view, rad.
pub const FOV_Y_RAD: f64 = 45.0 * std::f64::consts::PI / 180.0;

/// A camera orbiting a target point at a distance, with a fixed +Z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at, m.
    pub target: Point3<f64>,
    /// Angle about +Z from +X, rad.
    pub azimuth_rad: f64,
    /// Angle above the XY plane, rad, kept within ±85°.
    pub elevation_rad: f64,
    /// Distance from the target, m, kept within [0.5, 20].
    pub distance_m: f64,
}

impl Default for OrbitCamera {
    /// Looking at the work area in front of the robot from the operator's side, slightly above.
    fn default() -> Self {
        Self {
            target: Point3::new(1.7, 0.0, 0.8),
            azimuth_rad: -65f64.to_radians(),
            elevation_rad: 24f64.to_radians(),
            distance_m: 5.2,
        }
    }
}

const MAX_ELEVATION_RAD: f64 = 85.0 * std::f64::consts::PI / 180.0;

impl OrbitCamera {
    /// The camera position, m.
    pub fn eye(&self) -> Point3<f64> {
        let (se, ce) = self.elevation_rad.sin_cos();
        let (sa, ca) = self.azimuth_rad.sin_cos();
        self.target + Vector3::new(ce * ca, ce * sa, se) * self.distance_m
    }

    /// Orbits by a pointer drag of `dx_px`, `dy_px` pixels (0.3° per pixel).
    pub fn orbit(&mut self, dx_px: f64, dy_px: f64) {
        if !(dx_px.is_finite() && dy_px.is_finite()) {
            return;
        }
        let k = 0.3f64.to_radians();
        self.azimuth_rad -= dx_px * k;
        self.elevation_rad =
            (self.elevation_rad + dy_px * k).clamp(-MAX_ELEVATION_RAD, MAX_ELEVATION_RAD);
    }

    /// Zooms by a wheel delta (positive: away), 0.1 % per unit.
    pub fn zoom(&mut self, wheel_delta: f64) {
        if wheel_delta.is_finite() {
            self.distance_m = (self.distance_m * (1.0 + wheel_delta * 1e-3)).clamp(0.5, 20.0);
        }
    }

    /// Unit vectors in the base frame of the screen's right and up directions.
    pub fn screen_axes(&self) -> (Vector3<f64>, Vector3<f64>) {
        let forward = (self.target - self.eye()).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        (right, up)
    }

    /// The ray through a point of the view, given in normalised device coordinates (x right,
    /// y up, both in [-1, 1]) for a view of width/height `aspect`: (origin, unit direction).
    pub fn ray(&self, ndc_x: f64, ndc_y: f64, aspect: f64) -> (Point3<f64>, Vector3<f64>) {
        let eye = self.eye();
        let forward = (self.target - eye).normalize();
        let (right, up) = self.screen_axes();
        let half_h = (FOV_Y_RAD / 2.0).tan();
        let dir = forward + right * (ndc_x * half_h * aspect) + up * (ndc_y * half_h);
        (eye, dir.normalize())
    }

    /// Where `point` appears in the view, in normalised device coordinates (x right, y up),
    /// or `None` when it is behind the camera.
    pub fn project(&self, point: &Point3<f64>, aspect: f64) -> Option<(f64, f64)> {
        let eye = self.eye();
        let forward = (self.target - eye).normalize();
        let (right, up) = self.screen_axes();
        let v = point - eye;
        let depth = v.dot(&forward);
        if depth <= 1e-9 {
            return None;
        }
        let half_h = (FOV_Y_RAD / 2.0).tan();
        Some((
            v.dot(&right) / (depth * half_h * aspect),
            v.dot(&up) / (depth * half_h),
        ))
    }
}

/// The distance along the ray to a box (pose of its centre, half extents), if the ray hits it
/// in front of its origin (slab test in the box frame).
pub fn ray_hits_box(
    origin: Point3<f64>,
    dir: Vector3<f64>,
    base_from_box: &Isometry3<f64>,
    half_extents_m: &Vector3<f64>,
) -> Option<f64> {
    let o = base_from_box.inverse_transform_point(&origin);
    let d = base_from_box.inverse_transform_vector(&dir);
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i].abs() > half_extents_m[i] {
                return None;
            }
            continue;
        }
        let t1 = (-half_extents_m[i] - o[i]) / d[i];
        let t2 = (half_extents_m[i] - o[i]) / d[i];
        t_near = t_near.max(t1.min(t2));
        t_far = t_far.min(t1.max(t2));
    }
    (t_near <= t_far && t_far >= 0.0).then_some(t_near.max(0.0))
}

/// The push a drag of (`dx_px`, `dy_px`) on screen stands for, in the base frame: the drag
/// direction mapped onto the screen axes, `newton_per_px` per pixel, capped at `max_n`.
pub fn drag_force(
    camera: &OrbitCamera,
    dx_px: f64,
    dy_px: f64,
    newton_per_px: f64,
    max_n: f64,
) -> Vector3<f64> {
    let (right, up) = camera.screen_axes();
    // Screen y grows downwards.
    let f = (right * dx_px - up * dy_px) * newton_per_px;
    f.cap_magnitude(max_n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eye_is_at_distance_and_orbit_keeps_it() {
        let mut cam = OrbitCamera::default();
        assert!(((cam.eye() - cam.target).norm() - cam.distance_m).abs() < 1e-12);
        cam.orbit(100.0, -50.0);
        assert!(((cam.eye() - cam.target).norm() - cam.distance_m).abs() < 1e-12);
        cam.orbit(0.0, 1e6);
        assert!(cam.elevation_rad <= MAX_ELEVATION_RAD);
        cam.zoom(1e9);
        assert_eq!(cam.distance_m, 20.0);
        cam.zoom(f64::NAN);
        assert_eq!(cam.distance_m, 20.0);
    }

    #[test]
    fn the_centre_ray_goes_through_the_target() {
        let cam = OrbitCamera::default();
        let (o, d) = cam.ray(0.0, 0.0, 1.6);
        let to_target = cam.target - o;
        assert!((to_target.normalize() - d).norm() < 1e-12);
    }

    #[test]
    fn screen_axes_are_orthonormal_and_right_is_horizontal() {
        let cam = OrbitCamera::default();
        let (r, u) = cam.screen_axes();
        assert!((r.norm() - 1.0).abs() < 1e-12 && (u.norm() - 1.0).abs() < 1e-12);
        assert!(r.dot(&u).abs() < 1e-12);
        assert!(r.z.abs() < 1e-12);
        assert!(u.z > 0.0);
    }

    #[test]
    fn projection_inverts_the_ray() {
        let cam = OrbitCamera::default();
        for (x, y) in [(0.3, -0.2), (-0.9, 0.7), (0.0, 0.0)] {
            let (o, d) = cam.ray(x, y, 1.5);
            let (px, py) = cam.project(&(o + d * 3.7), 1.5).unwrap();
            assert!((px - x).abs() < 1e-9 && (py - y).abs() < 1e-9);
        }
        let behind = cam.eye() + (cam.eye() - cam.target);
        assert!(cam.project(&behind, 1.5).is_none());
    }

    #[test]
    fn rays_hit_and_miss_boxes() {
        let pose = Isometry3::translation(0.0, 0.0, 1.0);
        let half = Vector3::new(0.5, 0.5, 0.1);
        let down = Vector3::new(0.0, 0.0, -1.0);
        assert_eq!(
            ray_hits_box(Point3::new(0.0, 0.0, 3.0), down, &pose, &half),
            Some(1.9)
        );
        assert_eq!(
            ray_hits_box(Point3::new(0.6, 0.0, 3.0), down, &pose, &half),
            None
        );
        // Behind the origin: no hit.
        assert_eq!(
            ray_hits_box(Point3::new(0.0, 0.0, 3.0), -down, &pose, &half),
            None
        );
        // From inside: distance 0.
        assert_eq!(
            ray_hits_box(Point3::new(0.0, 0.0, 1.0), down, &pose, &half),
            Some(0.0)
        );
    }

    #[test]
    fn a_rightward_drag_pushes_along_the_screen_right_and_is_capped() {
        let cam = OrbitCamera::default();
        let f = drag_force(&cam, 100.0, 0.0, 0.2, 1000.0);
        let (r, _) = cam.screen_axes();
        assert!((f - r * 20.0).norm() < 1e-9);
        let up = drag_force(&cam, 0.0, -100.0, 0.2, 1000.0);
        assert!(up.z > 0.0);
        assert!((drag_force(&cam, 1e6, 0.0, 0.2, 40.0).norm() - 40.0).abs() < 1e-9);
    }
}
