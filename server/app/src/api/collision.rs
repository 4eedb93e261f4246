//! The collision model as the HMI draws it (`GET /api/collision`), and the carried boxes the
//! cell checks, built from the mounted loads' library entries.
//!
//! A library entry with an envelope is one box along the tool axes (its centre
//! `envelope_centre_in_tool_mm`, else the centre of mass); an entry without one carries no box.
//! Mounting sends the boxes to the cell (`SetCarriedShapes`); the calibration planner plans
//! with the same boxes.

use super::error::ApiResult;
use super::extract::Auth;
use crate::state::AppState;
use crate::store::records;
use axum::Json;
use axum::extract::State;
use featherlift_core::abc_deg_from_rotation;
use featherlift_core::geometry::{CarriedBox, CarriedRole, CarriedShapes, ShapeName};
use featherlift_protocol::collision::{CarriedShape, CollisionModel, LinkShape, ObstacleShape};
use featherlift_protocol::loads::{LoadKind, LoadSpec};
use nalgebra::{Isometry3, Vector3};

/// The boxes of `entries` (mounted fixture and payload); entries without an envelope, or with
/// one the cell could not use, carry none.
pub fn carried_shapes(entries: &[&LoadSpec]) -> CarriedShapes {
    let mut out = CarriedShapes::EMPTY;
    for spec in entries {
        let Some(e) = spec.envelope_mm else { continue };
        let c = spec
            .envelope_centre_in_tool_mm
            .unwrap_or(spec.com_in_tool_mm);
        let carried = CarriedBox {
            name: ShapeName::new(&spec.name),
            role: match spec.kind {
                LoadKind::Fixture => CarriedRole::Fixture,
                LoadKind::Payload => CarriedRole::Payload,
            },
            tool_from_box: Isometry3::translation(c[0] * 1e-3, c[1] * 1e-3, c[2] * 1e-3),
            half_extents_m: Vector3::new(e[0], e[1], e[2]) * 0.5e-3,
        };
        let _ = out.push(carried);
    }
    out
}

/// The carried boxes of the loads the cell has mounted now.
pub async fn mounted_shapes(state: &AppState) -> ApiResult<CarriedShapes> {
    let m = state.cell.handle.snapshot().mounted_loads;
    let loads = state.store.read(records::list_loads).await?;
    let entries: Vec<&LoadSpec> = loads
        .iter()
        .filter(|l| Some(l.id) == m.fixture || Some(l.id) == m.payload)
        .map(|l| &l.spec)
        .collect();
    Ok(carried_shapes(&entries))
}

fn pose_mm_deg(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 3]) {
    let t = pose.translation.vector * 1000.0;
    let (a, b, c) = abc_deg_from_rotation(&pose.rotation);
    ([t.x, t.y, t.z], [a, b, c])
}

/// `GET /api/collision`: obstacles (base frame), carried boxes (tool frame), link radii and
/// margins, mm and degrees.
pub async fn shapes(State(state): State<AppState>, _auth: Auth) -> ApiResult<Json<CollisionModel>> {
    let collision = &state.cell.collision;
    let obstacles = collision
        .scene
        .obstacles()
        .map(|o| {
            let (centre_mm, abc_deg) = pose_mm_deg(&o.base_from_box);
            let s = o.half_extents_m * 2000.0;
            ObstacleShape {
                name: o.name.clone(),
                centre_mm,
                abc_deg,
                size_mm: [s.x, s.y, s.z],
                mounting_face: o.mounting_face,
            }
        })
        .collect();
    let carried = mounted_shapes(&state)
        .await?
        .iter()
        .map(|b| {
            let (centre_in_tool_mm, abc_deg) = pose_mm_deg(&b.tool_from_box);
            let s = b.half_extents_m * 2000.0;
            CarriedShape {
                name: b.name.as_str().to_owned(),
                role: match b.role {
                    CarriedRole::Fixture => LoadKind::Fixture,
                    CarriedRole::Payload => LoadKind::Payload,
                },
                centre_in_tool_mm,
                abc_deg,
                size_mm: [s.x, s.y, s.z],
            }
        })
        .collect();
    let radii_mm = collision.scene.link_radii_m().map(|r| r * 1000.0);
    let links = featherlift_core::geometry::LINK_NAMES
        .iter()
        .zip(radii_mm)
        .map(|(name, radius_mm)| LinkShape {
            name: (*name).to_owned(),
            radius_mm,
        })
        .collect();
    Ok(Json(CollisionModel {
        obstacles,
        carried,
        links,
        clearance_margin_mm: collision.margins.clearance_m * 1000.0,
        approach_margin_mm: collision.margins.approach_m * 1000.0,
    }))
}
