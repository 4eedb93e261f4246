//! The collision model as the HMI draws it (`GET /api/collision`): the cell's obstacles in the
//! base frame, the mounted loads' boxes in the tool frame, the arm's link capsules and the
//! clearance margins, in mm and degrees.

use serde::{Deserialize, Serialize};

/// An obstacle box of the cell, base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ObstacleShape {
    /// Its name in refusals and drawings.
    pub name: String,
    /// Centre of the box in the base frame, mm.
    pub centre_mm: [f64; 3],
    /// Orientation of the box's axes, KUKA `[A, B, C]`, degrees.
    pub abc_deg: [f64; 3],
    /// Full extent along the box's own axes, mm.
    pub size_mm: [f64; 3],
    /// The box's +z face is a mounting face (the approach margin applies to it).
    pub mounting_face: bool,
}

/// A box carried by the arm (a mounted fixture or payload with an envelope), tool frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CarriedShape {
    /// The load's library name.
    pub name: String,
    /// Fixture or payload.
    pub role: crate::loads::LoadKind,
    /// Centre of the box in the tool frame, mm.
    pub centre_in_tool_mm: [f64; 3],
    /// Orientation of the box's axes in the tool frame, KUKA `[A, B, C]`, degrees.
    pub abc_deg: [f64; 3],
    /// Full extent along the box's own axes, mm.
    pub size_mm: [f64; 3],
}

/// One link capsule of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LinkShape {
    /// The link's name.
    pub name: String,
    /// Capsule radius, mm.
    pub radius_mm: f64,
}

/// `GET /api/collision`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CollisionModel {
    /// The cell's obstacles.
    pub obstacles: Vec<ObstacleShape>,
    /// The boxes the arm carries now.
    pub carried: Vec<CarriedShape>,
    /// The arm's link capsules.
    pub links: Vec<LinkShape>,
    /// Every pair keeps at least this clearance, mm.
    pub clearance_margin_mm: f64,
    /// Carried boxes to a mounting face when aligned with it, mm.
    pub approach_margin_mm: f64,
}
