//! Where the part has to go: the path of the approach to the mounting face and the direction
//! it is pressed in to seat it on its locating pins.
//!
//! Data flow: `GET /api/sim/structure` (the face and the payload's pose once seated on the pins,
//! as a technician sees the structure) + `GET /api/state` (tool pose, and the payload's pose in
//! the `sim` flags) ─▶ the tool pose at which the part sits on the pins ─▶ waypoints: first
//! well out along the face normal in the final attitude, then close to the face, then
//! [`CLEARANCE_MM`] off it, aligned over the pins ─▶ [`Plan`]. A server without the structure endpoint
//! falls back to a face `Options::standoff_mm` straight below the start pose.

use crate::client::Api;
use crate::hand::{Holes, Target, pose_of};

use crate::{Options, ScenarioError, ScenarioName};
use featherlift_protocol::WirePose;
use featherlift_protocol::telemetry::SimStructure;
use nalgebra::{Isometry3, Translation3, Vector3};

/// The last waypoint stops this far off the face along its normal, mm: the pins stand 20 mm
/// proud of the face, so the part's mating face is 20 mm above their tips.
pub const CLEARANCE_MM: f64 = 40.0;
/// The on-board unit turns into its attitude this far out along the face normal, mm.
const SIDE_APPROACH_MM: f64 = 250.0;

/// The last coarse waypoint stops this far off the face, mm; from there the part is aligned
/// over the pins at the fine speed.
const ALIGN_FROM_MM: f64 = 45.0;

/// Every hole's mouth over its pin within this, sideways, mm: half the pins' radial clearance
/// (0.1 mm). A part off by more meets a pin's side as it enters, and the stiff radial contact
/// (5·10⁵ N/m, no lead-in chamfer on the simulated pins) answers at once with tens of newtons
/// over a lever of a few hundred millimetres: the stop limit on torque.
pub const HOLE_TOLERANCE_MM: f64 = 0.04;

/// How precisely a waypoint is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// On the way: millimetres and a degree.
    Coarse,
    /// Close to it: a millimetre and a fifth of a degree, still at the travelling speed.
    Close,
    /// Over the pins: hundredths of a millimetre, at the fine speed scale.
    Fine,
}

/// One pose to steer through.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// What it is, for the step log.
    pub what: String,
    /// The pose and its tolerance.
    pub target: Target,
    /// How precisely (and so at which speed scale) it is reached.
    pub precision: Precision,
}

/// The approach of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Tool poses to steer through, the last one aligned [`CLEARANCE_MM`] off the face.
    pub waypoints: Vec<Waypoint>,
    /// How far the locating pins stand proud of the face, mm (None: no pins known).
    pub pin_length_mm: Option<f64>,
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

fn waypoint(what: String, pose: &Isometry3<f64>, precision: Precision) -> Waypoint {
    // The pins have 0.1 mm radial clearance in their holes and a stiff radial contact: a
    // part more than about 0.15 mm off meets them hard enough to pass the stop limit.
    let (tolerance_mm, tolerance_deg) = match precision {
        Precision::Coarse => (5.0, 1.0),
        Precision::Close => (1.0, 0.2),
        Precision::Fine => (0.08, 0.02),
    };
    Waypoint {
        what,
        target: Target {
            position_mm: pose.translation.vector,
            rotation: pose.rotation,
            tolerance_mm,
            tolerance_deg,
            holes: None,
        },
        precision,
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
    let pin_length_mm = structure
        .as_ref()
        .and_then(|s| s.pins.iter().map(|p| p.length_mm).reduce(f64::max));
    let mut tool_point_in_payload_mm = options.tool_point_in_payload_mm;
    let pin_tips_in_base: Vec<Vector3<f64>> = structure.as_ref().map_or_else(Vec::new, |s| {
        let face = iso(&s.face_pose_in_base);
        s.pins
            .iter()
            .map(|p| {
                let [x, y] = p.position_on_face_mm;
                (face * nalgebra::Point3::new(x, y, p.length_mm)).coords
            })
            .collect()
    });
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
    // The pins' tips in the tool frame once seated: where the holes' mouths must be over them.
    let holes_in_tool_mm: Vec<Vector3<f64>> = pin_tips_in_base
        .iter()
        .map(|tip| (seated_tool_mm.inverse() * nalgebra::Point3::from(*tip)).coords)
        .collect();
    // The calibration leaves the arm at its last pose (tilted): the part is first turned into
    // the mounting attitude on the way, well off the face.
    let first = match name {
        ScenarioName::CabinPanel => "levelled over the mounting face",
        ScenarioName::OnboardUnit => "out to the side, turned into the mounting attitude",
    };
    let waypoints = vec![
        waypoint(
            format!("{first}, {SIDE_APPROACH_MM} mm off the face"),
            &off_face(SIDE_APPROACH_MM),
            Precision::Coarse,
        ),
        waypoint(
            format!("over the pins, {ALIGN_FROM_MM} mm off the face"),
            &off_face(ALIGN_FROM_MM),
            Precision::Close,
        ),
        waypoint(
            format!("aligned over the pins, {CLEARANCE_MM} mm off the face"),
            &off_face(CLEARANCE_MM),
            Precision::Fine,
        ),
    ];
    let mut waypoints = waypoints;
    if let Some(last) = waypoints.last_mut() {
        last.target.holes = Some(Holes {
            in_tool_mm: holes_in_tool_mm,
            normal_in_base: normal,
            tolerance_mm: HOLE_TOLERANCE_MM,
        });
    }
    Ok(Plan {
        waypoints,
        pin_length_mm,
        press_in_base: -normal,
        seated_tool_mm,
        tool_point_in_payload_mm,
    })
}
