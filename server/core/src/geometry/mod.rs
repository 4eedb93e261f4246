//! Collision geometry of the cell: what the arm carries, the arm's links, and the cell's static
//! obstacles, with the clearance queries that guard every commanded step.
//!
//! ```text
//!  carried boxes (tool frame) ─┐
//!  arm link capsules (base)   ─┼─▶ CollisionScene::worst ─▶ the pair with least clearance
//!  obstacle boxes (base)      ─┘        beyond its margin (names, signed distance, margin)
//! ```
//! Shapes are built once (the scene when the cell is configured, the carried boxes when loads
//! are declared); a query allocates nothing. Distances are signed: positive is the gap, negative
//! the depth of an overlap (boxes by separating axes; a link capsule overlapping a box reports
//! minus its radius). The geometry crate is parry3d-f64; its glam types appear only in
//! [`scene`]'s conversion at the boundary, everything else is nalgebra.
//!
//! The margin is the same for every pair ([`Margins::clearance_m`], default 50 mm), except in
//! the approach mode ([`Approach`]: the insertion axis along a mounting face's inward normal):
//! the carried boxes and that obstacle use [`Margins::approach_m`] (the part seats on the face,
//! the fixture behind it moves along the same axis). Arm links keep the full margin.

mod admissible;
mod names;
mod scene;

pub use admissible::{AdmissibilityRule, Inadmissible, PoseContext};
pub use names::ShapeName;
pub use scene::{Approach, Clearance, CollisionScene, LINK_NAMES};

use nalgebra::{Isometry3, Vector3};

/// What a carried box is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum CarriedRole {
    /// The fixture on the sensor.
    Fixture,
    /// The part held by the fixture.
    Payload,
}

/// A box the arm carries, fixed in the tool frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CarriedBox {
    /// Its name in refusals (the load's name).
    pub name: ShapeName,
    /// Fixture or payload.
    pub role: CarriedRole,
    /// The box's centre and axes in the tool frame.
    pub tool_from_box: Isometry3<f64>,
    /// Half the box's extent along its own axes, m (each > 0).
    pub half_extents_m: Vector3<f64>,
}

/// The most boxes the arm carries at once.
pub const MAX_CARRIED_BOXES: usize = 4;

/// The boxes the arm carries now (fixed capacity: declaring loads never allocates).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CarriedShapes {
    boxes: [Option<CarriedBox>; MAX_CARRIED_BOXES],
}

impl CarriedShapes {
    /// No carried shape.
    pub const EMPTY: Self = Self {
        boxes: [None; MAX_CARRIED_BOXES],
    };

    /// Adds a box; an error when it is not finite, not positive, or all slots are taken.
    pub fn push(&mut self, carried: CarriedBox) -> Result<(), GeometryError> {
        check_box(carried.name.as_str(), &carried.half_extents_m)?;
        check_pose(carried.name.as_str(), &carried.tool_from_box)?;
        let slot = self
            .boxes
            .iter_mut()
            .find(|b| b.is_none())
            .ok_or(GeometryError::TooMany {
                what: "carried boxes",
                max: MAX_CARRIED_BOXES,
            })?;
        *slot = Some(carried);
        Ok(())
    }

    /// The boxes in use.
    pub fn iter(&self) -> impl Iterator<Item = &CarriedBox> {
        self.boxes.iter().flatten()
    }

    /// True when nothing is carried.
    pub fn is_empty(&self) -> bool {
        self.boxes.iter().all(Option::is_none)
    }
}

/// A static obstacle of the cell: a box in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleBox {
    /// Its name in refusals and drawings.
    pub name: String,
    /// The box's centre and axes in the base frame.
    pub base_from_box: Isometry3<f64>,
    /// Half the box's extent along its own axes, m (each > 0).
    pub half_extents_m: Vector3<f64>,
    /// The box's +z face is a mounting face the payload seats on (approach mode applies).
    pub mounting_face: bool,
}

/// The clearance margins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Every pair keeps at least this clearance, m (default 0.05).
    pub clearance_m: f64,
    /// Carried boxes and a mounting face in the approach mode, m (default 0: contact allowed).
    pub approach_m: f64,
}

impl Default for Margins {
    fn default() -> Self {
        Self {
            clearance_m: 0.05,
            approach_m: 0.0,
        }
    }
}

/// Why geometry could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A size or pose value that is not finite or not positive.
    #[error("shape {shape}: {field} is {value}, allowed: {allowed}")]
    Invalid {
        /// The shape's name.
        shape: String,
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// More shapes than the fixed capacity.
    #[error("more than {max} {what}")]
    TooMany {
        /// What.
        what: &'static str,
        /// The capacity.
        max: usize,
    },
}

fn check_box(name: &str, half_extents_m: &Vector3<f64>) -> Result<(), GeometryError> {
    for &h in half_extents_m.iter() {
        if !(h.is_finite() && h > 0.0) {
            return Err(GeometryError::Invalid {
                shape: name.into(),
                field: "half_extents_m",
                value: h,
                allowed: "finite and > 0",
            });
        }
    }
    Ok(())
}

fn check_pose(name: &str, pose: &Isometry3<f64>) -> Result<(), GeometryError> {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    for &v in t.iter().chain(q.iter()) {
        if !v.is_finite() {
            return Err(GeometryError::Invalid {
                shape: name.into(),
                field: "pose",
                value: v,
                allowed: "finite",
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
