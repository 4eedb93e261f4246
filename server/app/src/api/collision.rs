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
use featherlift_protocol::loads::{LoadKind, LoadSpec};
use nalgebra::{Isometry3, Vector3};
use serde_json::{Value, json};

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

fn pose_json(pose: &Isometry3<f64>) -> (Value, Value) {
    let t = pose.translation.vector * 1000.0;
    let (a, b, c) = abc_deg_from_rotation(&pose.rotation);
    (json!([t.x, t.y, t.z]), json!([a, b, c]))
}

/// `GET /api/collision`: obstacles (base frame), carried boxes (tool frame), link radii and
/// margins, mm and degrees.
pub async fn shapes(State(state): State<AppState>, _auth: Auth) -> ApiResult<Json<Value>> {
    let collision = &state.cell.collision;
    let obstacles: Vec<Value> = collision
        .scene
        .obstacles()
        .map(|o| {
            let (centre, abc) = pose_json(&o.base_from_box);
            let s = o.half_extents_m * 2000.0;
            json!({"name": o.name, "centre_mm": centre, "abc_deg": abc,
                   "size_mm": [s.x, s.y, s.z], "mounting_face": o.mounting_face})
        })
        .collect();
    let carried: Vec<Value> = mounted_shapes(&state)
        .await?
        .iter()
        .map(|b| {
            let (centre, abc) = pose_json(&b.tool_from_box);
            let s = b.half_extents_m * 2000.0;
            json!({"name": b.name.as_str(), "role": match b.role {
                CarriedRole::Fixture => "fixture",
                CarriedRole::Payload => "payload",
            }, "centre_in_tool_mm": centre,
                   "abc_deg": abc, "size_mm": [s.x, s.y, s.z]})
        })
        .collect();
    let r = collision.scene.link_radii_m().map(|r| r * 1000.0);
    Ok(Json(json!({
        "obstacles": obstacles,
        "carried": carried,
        "links": featherlift_core::geometry::LINK_NAMES.iter().zip(r).map(|(n, r)| json!({"name": n, "radius_mm": r})).collect::<Vec<_>>(),
        "clearance_margin_mm": collision.margins.clearance_m * 1000.0,
        "approach_margin_mm": collision.margins.approach_m * 1000.0,
    })))
}
