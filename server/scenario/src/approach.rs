//! Where the part has to go: the path of the approach to the mounting face and the direction
//! it is pressed in to seat it on its locating pins.
//!
//! Data flow: `GET /api/sim/structure` (the face and the payload's pose once seated on the pins,
//! as a technician sees the structure) + `GET /api/state` (tool pose, and the payload's pose in
//! the `sim` flags) ─▶ the tool pose at which the part sits on the pins ─▶ waypoints: first
//! well out along the face normal in the final attitude, then
//! [`CLEARANCE_MM`] off the face, aligned ─▶ [`Plan`]. A server without the structure endpoint
//! falls back to a face `Options::standoff_mm` straight below the start pose.

use crate::client::Api;
use crate::hand::{Target, pose_of};
use crate::{Options, ScenarioError, ScenarioName};
use featherlift_protocol::WirePose;
use featherlift_protocol::telemetry::SimStructure;
use nalgebra::{Isometry3, Translation3, Vector3};

/// The last waypoint stops this far off the face along its normal, mm: the pins stand 20 mm
/// proud of the face, so the part's mating face is 20 mm above their tips.
pub const CLEARANCE_MM: f64 = 40.0;
/// The on-board unit turns into its attitude this far out along the face normal, mm.
const SIDE_APPROACH_MM: f64 = 250.0;

/// The approach of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Tool poses to steer through, the last one aligned [`CLEARANCE_MM`] off the face.
    pub waypoints: Vec<(String, Target)>,
    /// The direction the part is pressed in to seat it (the face's inward normal), base frame.
    pub press_in_base: Vector3<f64>,
    /// The tool pose at which the part sits on its pins, base frame (mm).
    pub seated_tool_mm: Isometry3<f64>,
    /// Where the hand pushes: the tool origin in the payload's frame, mm (so a push adds no
    /// moment about the tool).
    pub tool_point_in_payload_mm: [f64; 3],
}

fn iso(pose: &WirePose) -> Isometry3<f64> {
    let (p, r) = pose_of(pose);
    Isometry3::from_parts(Translation3::from(p), r)
}

fn target(pose: &Isometry3<f64>, fine: bool) -> Target {
    Target {
        position_mm: pose.translation.vector,
        rotation: pose.rotation,
        // The pins have 0.1 mm radial clearance in their holes and a stiff radial contact: a
        // part more than about 0.15 mm off meets them hard enough to pass the stop limit.
        tolerance_mm: if fine { 0.08 } else { 5.0 },
        tolerance_deg: if fine { 0.02 } else { 1.0 },
    }
}

/// Plans the approach of `name` from where the part is now.
pub async fn plan(op: &Api, name: ScenarioName, options: &Options) -> Result<Plan, ScenarioError> {
    let frame = op.state().await?;
    let tool = iso(&frame
        .tool_pose_in_base
        .ok_or_else(|| ScenarioError::Unexpected("no tool pose in telemetry".into()))?);
    let structure = match op.get("/api/sim/structure").await {
        Ok(value) => Some(
            serde_json::from_value::<SimStructure>(value)
                .map_err(|e| ScenarioError::Unexpected(format!("GET /api/sim/structure: {e}")))?,
        ),
        Err(ScenarioError::Api { status: 404, .. }) => None,
        Err(e) => return Err(e),
    };
    let payload_now = frame.sim.and_then(|s| s.payload_pose_in_base);
    let mut tool_point_in_payload_mm = options.tool_point_in_payload_mm;
    let (seated_tool_mm, normal) = match (structure, payload_now) {
        (Some(s), Some(payload_now)) => {
            let seated = s.payload_seated_pose_in_base.ok_or_else(|| {
                ScenarioError::Unexpected("the structure has no seated pose for the payload".into())
            })?;
            let payload_from_tool = iso(&payload_now).inverse() * tool;
            tool_point_in_payload_mm = payload_from_tool.translation.vector.into();
            let normal = iso(&s.face_pose_in_base).rotation * Vector3::z();
            (iso(&seated) * payload_from_tool, normal)
        }
        _ => {
            let down = Translation3::new(0.0, 0.0, -options.standoff_mm);
            (down * tool, Vector3::z())
        }
    };
    let off_face = |mm: f64| Translation3::from(normal * mm) * seated_tool_mm;
    // The calibration leaves the arm at its last pose (tilted): the part is first turned into
    // the mounting attitude on the way, well off the face.
    let first = match name {
        ScenarioName::CabinPanel => "levelled over the mounting face",
        ScenarioName::OnboardUnit => "out to the side, turned into the mounting attitude",
    };
    let mut waypoints = vec![(
        format!("{first}, {SIDE_APPROACH_MM} mm off the face"),
        target(&off_face(SIDE_APPROACH_MM), false),
    )];
    waypoints.push((
        format!("aligned over the pins, {CLEARANCE_MM} mm off the face"),
        target(&off_face(CLEARANCE_MM), true),
    ));
    Ok(Plan {
        waypoints,
        press_in_base: -normal,
        seated_tool_mm,
        tool_point_in_payload_mm,
    })
}
