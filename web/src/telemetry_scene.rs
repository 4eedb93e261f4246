//! From a telemetry frame (wire units: mm, degrees) to the scene model's input (SI, base frame).
//!
//! The arm's chain comes from the same [`RobotModel`] the server drives the cell with (sent as
//! JSON), evaluated at the measured joints; tool and flange poses come straight from the frame.
//! Loads are boxes hung on the tool; their centres of mass are the calibration's estimates.

use crate::scene::{LoadView, SceneInput};
use featherlift_core::Wrench;
use featherlift_core::frames::KukaFrame;
use featherlift_core::kinematics::model::RobotModel;
use featherlift_protocol::calibration::Stage;
use featherlift_protocol::telemetry::{FitSummary, Mode, TelemetryFrame};
use featherlift_protocol::{WirePose, WireWrench};
use nalgebra::{Isometry3, Point3, Vector3};

/// A fixture without a declared envelope is drawn as the shipped fixture frame, m
/// (config/loads/fixture_frame.toml).
pub const FIXTURE_ENVELOPE_M: [f64; 3] = [0.6, 0.6, 0.12];
/// A heavy payload without a declared envelope is drawn as the paper's cabin panel, m.
pub const PANEL_ENVELOPE_M: [f64; 3] = [1.5, 1.5, 0.03];
/// A lighter payload without a declared envelope is drawn as the paper's on-board unit, m.
pub const UNIT_ENVELOPE_M: [f64; 3] = [0.45, 0.3, 0.45];

/// What the loads library says about the mounted loads' shapes: each load's envelope (extent
/// along the tool axes, m; drawn to scale from the library's `envelope_mm`), and the payload's
/// nominal mass (picks a stand-in shape when no envelope is declared).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MountedShapes {
    /// The fixture's envelope, m.
    pub fixture_envelope_m: Option<[f64; 3]>,
    /// The payload's envelope, m.
    pub payload_envelope_m: Option<[f64; 3]>,
    /// The payload's nominal mass, kg.
    pub payload_mass_kg: Option<f64>,
}

impl MountedShapes {
    /// An envelope in mm from the library as metres, if every extent is finite and positive.
    pub fn envelope_m(envelope_mm: Option<[f64; 3]>) -> Option<[f64; 3]> {
        envelope_mm
            .filter(|e| e.iter().all(|v| v.is_finite() && *v > 0.0))
            .map(|e| e.map(|v| v * 1e-3))
    }

    fn fixture(&self) -> [f64; 3] {
        self.fixture_envelope_m.unwrap_or(FIXTURE_ENVELOPE_M)
    }

    fn payload(&self) -> [f64; 3] {
        self.payload_envelope_m
            .unwrap_or_else(|| envelope_of_payload(self.payload_mass_kg))
    }
}
/// Gap between the part's mating face and the structure at the first pose, m (config `standoff_mm`).
pub const STRUCTURE_STANDOFF_M: f64 = 0.15;
/// Half extents of the satellite structure as drawn, m.
pub const STRUCTURE_HALF_M: [f64; 3] = [1.1, 1.1, 0.6];

/// The structure as the cell configures it (`GET /api/sim/structure`): a block
/// `2 * STRUCTURE_HALF_M[2]` deep behind its mounting face (face frame: origin on the face, +z its
/// outward normal), as wide as the face. None when a number is not finite or an extent not
/// positive. This is where the part seats; the guess from the first pose is only a stand-in.
pub fn structure_from_face(
    face_pose_in_base: &WirePose,
    half_extent_mm: [f64; 2],
) -> Option<(Isometry3<f64>, Vector3<f64>)> {
    let base_from_face = isometry(face_pose_in_base)?;
    let [hx, hy] = half_extent_mm.map(|v| v * 1e-3);
    if !(hx.is_finite() && hy.is_finite() && hx > 0.0 && hy > 0.0) {
        return None;
    }
    let half = Vector3::new(hx, hy, STRUCTURE_HALF_M[2]);
    Some((
        base_from_face * Isometry3::translation(0.0, 0.0, -half.z),
        half,
    ))
}

/// A wire pose as an isometry, if every number is finite.
pub fn isometry(p: &WirePose) -> Option<Isometry3<f64>> {
    let [x_mm, y_mm, z_mm] = p.position_mm;
    let [a_deg, b_deg, c_deg] = p.abc_deg;
    let frame = KukaFrame {
        x_mm,
        y_mm,
        z_mm,
        a_deg,
        b_deg,
        c_deg,
    };
    frame.is_finite().then(|| frame.to_isometry())
}

/// A wire wrench as a core wrench, if every number is finite.
pub fn wrench(w: &WireWrench) -> Option<Wrench> {
    let wrench = Wrench::new(Vector3::from(w.force_n), Vector3::from(w.torque_nm));
    wrench.is_finite().then_some(wrench)
}

/// The arm's joint origins, base to flange, at `joints_deg` (model convention).
pub fn chain(model: &RobotModel, joints_deg: &[f64; 6]) -> Option<Vec<Point3<f64>>> {
    if joints_deg.iter().any(|j| !j.is_finite()) {
        return None;
    }
    let q = joints_deg.map(f64::to_radians);
    let frames = model.chain_frames(&q);
    let column_top = Point3::new(0.0, 0.0, model.geometry.shoulder_height_m);
    let p = frames.axis_points;
    let flange = Point3::from(frames.base_from_flange.translation.vector);
    Some(vec![Point3::origin(), column_top, p[1], p[2], p[3], flange])
}

fn envelope_of_payload(mass_kg: Option<f64>) -> [f64; 3] {
    match mass_kg {
        Some(m) if m < 80.0 => UNIT_ENVELOPE_M,
        _ => PANEL_ENVELOPE_M,
    }
}

fn load_box(envelope: [f64; 3], z_from_m: f64) -> LoadView {
    LoadView {
        tool_from_box: Isometry3::translation(0.0, 0.0, z_from_m + envelope[2] / 2.0),
        half_extents_m: Vector3::from(envelope) / 2.0,
        com_in_tool_m: None,
    }
}

fn com_m(fit: &FitSummary) -> Option<Vector3<f64>> {
    let v = Vector3::from(fit.com_in_tool_mm) * 1e-3;
    v.iter().all(|c| c.is_finite()).then_some(v)
}

/// Updates `scene` from `frame`. `shapes` are the mounted loads' envelopes from the library;
/// `structure` is the cell's ([`structure_from_face`]) when known, else a stand-in fixed the
/// first time a payload and a tool pose are known.
pub fn update(
    scene: &mut SceneInput,
    frame: &TelemetryFrame,
    robot: Option<&RobotModel>,
    shapes: &MountedShapes,
    structure: &mut Option<(Isometry3<f64>, Vector3<f64>)>,
) {
    scene.chain_in_base_m = match (robot, frame.joints_deg.as_ref()) {
        (Some(model), Some(j)) => chain(model, j).unwrap_or_default(),
        _ => Vec::new(),
    };
    scene.base_from_tool = frame.tool_pose_in_base.as_ref().and_then(isometry);
    scene.base_from_flange = frame
        .flange_pose_in_base
        .as_ref()
        .and_then(isometry)
        .or(scene.base_from_tool);
    scene.wrench_in_tool = frame.external_wrench_in_tool.as_ref().and_then(wrench);
    scene.gravity_in_base.get_or_insert(Vector3::new(
        0.0,
        0.0,
        -featherlift_core::STANDARD_GRAVITY_M_PER_S2,
    ));
    scene.limit_tripped =
        matches!(&frame.mode, Mode::ProtectiveStop { cause } if cause.code.contains("limit"));
    let fixture_com = scene.fixture.and_then(|f| f.com_in_tool_m);
    let part_com = scene.part.and_then(|p| p.com_in_tool_m);
    scene.fixture = frame.mounted.fixture.map(|_| LoadView {
        com_in_tool_m: fixture_com,
        ..load_box(shapes.fixture(), 0.0)
    });
    let fixture_depth = if scene.fixture.is_some() {
        shapes.fixture()[2]
    } else {
        0.0
    };
    let payload_envelope = shapes.payload();
    scene.part = frame.mounted.payload.map(|_| LoadView {
        com_in_tool_m: part_com,
        ..load_box(payload_envelope, fixture_depth)
    });
    for fit in [
        &frame.fixture_calibration,
        &frame.payload_calibration,
        &frame.pending_calibration,
    ]
    .into_iter()
    .flatten()
    {
        match fit.stage {
            Stage::Fixture => {
                if let Some(f) = scene.fixture.as_mut() {
                    f.com_in_tool_m = com_m(fit);
                }
            }
            Stage::Payload => {
                if let Some(p) = scene.part.as_mut() {
                    p.com_in_tool_m = com_m(fit);
                }
            }
            Stage::Offset => {}
        }
    }
    if structure.is_none()
        && scene.part.is_some()
        && let Some(tool) = scene.base_from_tool
    {
        let mating = tool * Point3::new(0.0, 0.0, fixture_depth + payload_envelope[2]);
        let half = Vector3::from(STRUCTURE_HALF_M);
        let centre = mating - Vector3::z() * (STRUCTURE_STANDOFF_M + half.z);
        *structure = Some((Isometry3::translation(centre.x, centre.y, centre.z), half));
    }
    scene.structure = *structure;
}

#[cfg(test)]
#[path = "telemetry_scene_tests.rs"]
mod tests;
