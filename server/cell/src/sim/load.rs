//! What the arm carries: a fixture or a payload with its mass properties and the features that
//! touch the satellite structure (contact points of the mating face, locating-pin holes).
//!
//! Loads come from `config/loads/*.toml` through [`super::files::load_spec_from_toml_str`]; the
//! simulated cell reads them every step (gravity, inertia, contact), the HMI may draw them.
//!
//! Load frame: origin at the centre of the face the carrier holds, +z through the load towards
//! its mating face (so the mating face is the plane `z = mating_face_m`).

use nalgebra::{Isometry3, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Whether a load is the fixture (between sensor and part) or the part being assembled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// The assembly fixture, always on the arm during assembly.
    Fixture,
    /// The part to be assembled (cabin panel, on-board unit).
    Payload,
}

/// A locating hole in the part's mating face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinHole {
    /// Centre of the hole's mouth, in the load frame, m.
    pub mouth_in_load_m: Vector3<f64>,
    /// Hole radius, m.
    pub radius_m: f64,
    /// Hole depth into the part (along −z of the load frame), m.
    pub depth_m: f64,
}

/// A rigid load: mass properties and contact features, SI units, load frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadSpec {
    /// Human-readable name.
    pub name: String,
    /// Fixture or payload.
    pub kind: LoadKind,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Bounding box extent (x, y centred; z from 0), m — for drawing.
    pub envelope_m: Vector3<f64>,
    /// Centre of mass in the load frame, m.
    pub com_in_load_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, load axes, kg·m².
    pub inertia_about_com_kg_m2: Matrix3<f64>,
    /// Height of the mating face along the load's z, m.
    pub mating_face_m: f64,
    /// Points of the mating face that can touch the structure's mounting face, load frame, m.
    pub contact_points_in_load_m: Vec<Vector3<f64>>,
    /// Locating holes.
    pub pin_holes: Vec<PinHole>,
}

/// A load placed on its carrier: where it sits relative to the F/T sensor's tool face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MountedLoad {
    /// The load.
    pub load: LoadSpec,
    /// The load frame in the sensor frame.
    pub sensor_from_load: Isometry3<f64>,
}

/// Why a load is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// A number is NaN/infinite or outside what is physical.
    #[error("load '{load}': {field} = {value} is invalid ({allowed})")]
    Invalid {
        /// The load's name.
        load: String,
        /// Which field.
        field: &'static str,
        /// Its (first offending) value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

impl LoadSpec {
    /// Checks mass (0 < m ≤ 1000 kg), finiteness of every vector, and that the inertia tensor is
    /// symmetric with positive principal moments that satisfy the triangle inequality.
    pub fn validate(&self) -> Result<(), LoadError> {
        let bad = |field, value, allowed| LoadError::Invalid {
            load: self.name.clone(),
            field,
            value,
            allowed,
        };
        if !(self.mass_kg.is_finite() && self.mass_kg > 0.0 && self.mass_kg <= 1000.0) {
            return Err(bad("mass_kg", self.mass_kg, "0 < mass <= 1000 kg"));
        }
        let finite_vec = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        if !finite_vec(&self.com_in_load_m) || !finite_vec(&self.envelope_m) {
            return Err(bad("com_in_load_m/envelope_m", f64::NAN, "finite"));
        }
        if !self.mating_face_m.is_finite() {
            return Err(bad("mating_face_m", self.mating_face_m, "finite"));
        }
        let i = &self.inertia_about_com_kg_m2;
        if !i.iter().all(|c| c.is_finite()) || (i - i.transpose()).norm() > 1e-12 {
            return Err(bad(
                "inertia_about_com_kg_m2",
                f64::NAN,
                "finite and symmetric",
            ));
        }
        let eig = i.symmetric_eigenvalues();
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        let tolerance = 1e-6 * (a + b + c).abs();
        if a <= 0.0
            || b <= 0.0
            || c <= 0.0
            || a + b < c - tolerance
            || a + c < b - tolerance
            || b + c < a - tolerance
        {
            return Err(bad(
                "inertia_about_com_kg_m2",
                eig.min(),
                "positive principal moments obeying the triangle inequality",
            ));
        }
        for p in &self.contact_points_in_load_m {
            if !finite_vec(p) {
                return Err(bad("contact_points", f64::NAN, "finite"));
            }
        }
        for h in &self.pin_holes {
            let positive = h.radius_m > 0.0 && h.depth_m > 0.0; // false for NaN too
            if !finite_vec(&h.mouth_in_load_m) || !positive {
                return Err(bad(
                    "pin_holes",
                    h.radius_m.min(h.depth_m),
                    "finite, radius and depth > 0",
                ));
            }
        }
        Ok(())
    }

    /// Weight, N, under gravity of magnitude `g_m_per_s2`.
    pub fn weight_n(&self, g_m_per_s2: f64) -> f64 {
        self.mass_kg * g_m_per_s2
    }
}
