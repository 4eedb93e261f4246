//! Turns the cell's absolute joint targets into the wire's corrections.
//!
//! On the first packet the zero is latched (the setpoint `ASPos`/`RSol`, or the measured value,
//! per [`ZeroReference`]). Then, per reply:
//! - absolute mode: correction = target − zero (held by HOLDON=1 if a reply is late);
//! - relative mode: correction = target − previous target, and zero when holding (a held non-zero
//!   increment would keep moving the arm).
//!
//! Joint corrections are degrees through the [`AxisMapping`]. Cartesian corrections (mm, degrees)
//! are in the frame the controller reports `RSol` in ([`WireFrames`]: the configured `$TOOL`
//! from KUKA's X-out `$FLANGE`, in `$BASE`): the target's pose there (forward kinematics of the
//! model, Z-out flange, converted) relative to the latched zero, as a translation difference and
//! the rotation `R_target · R_zero⁻¹` in A/B/C (POSCORR `RefCorrSys` = Base). The zero is latched
//! in the same terms, from the forward kinematics of the first packet's axes (`ASPos` or
//! `AIPos`), and only when the controller's own `RSol` (or `RIst`) agrees with it within
//! 1 mm / 0.1°: otherwise the frames disagree (model, `$TOOL`, `$BASE`, or the flange
//! convention) and the session refuses to start rather than command a jump.

use super::types::{
    AxisMapping, CorrectionMode, CorrectionSpace, RobFrame, WireFrames, ZeroReference,
};
use featherlift_core::frames::abc_deg_from_rotation;
use featherlift_core::{JointPositions, Kinematics};
use nalgebra::Isometry3;
use std::sync::Arc;

/// A kinematic model usable from the cell thread.
pub type SharedKinematics = Arc<dyn Kinematics + Send + Sync>;

/// The latched zero and the running target, in the correction space's own terms.
#[derive(Debug, Clone, Copy)]
enum Reference {
    /// Axis angles, degrees.
    Axes {
        zero_deg: [f64; 6],
        previous_deg: [f64; 6],
    },
    /// Poses as the controller reports them ([`WireFrames`]), SI.
    Pose {
        zero: Isometry3<f64>,
        previous: Isometry3<f64>,
    },
}

/// Why a target could not become a correction.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    /// The target holds a NaN or infinity.
    #[error("joint target {index} is not finite")]
    NotFinite {
        /// Joint index.
        index: usize,
    },
    /// No packet has been latched yet.
    #[error("no zero latched yet")]
    NotLatched,
    /// The first packet lacks a position the correction space needs.
    #[error("the first <Rob> lacks {what} (add it to the ETHERNET config's SEND)")]
    Missing {
        /// What is missing.
        what: &'static str,
    },
    /// The controller's reported pose and the model's forward kinematics of its axes disagree.
    #[error(
        "the controller reports a pose {position_mm:.1} mm / {rotation_deg:.2} deg from the model's \
         forward kinematics of its axes (allowed {FRAME_TOLERANCE_MM} mm / {FRAME_TOLERANCE_DEG} deg): \
         Cartesian corrections would jump; check the robot model, `kuka_tool`/`kuka_base` against \
         $TOOL/$BASE, and that RIst/RSol are in KUKA's X-out $FLANGE convention"
    )]
    FrameMismatch {
        /// Distance of the origins, mm.
        position_mm: f64,
        /// Angle between the orientations, degrees.
        rotation_deg: f64,
    },
}

/// The reported and the modelled pose must agree within this, mm.
pub const FRAME_TOLERANCE_MM: f64 = 1.0;
/// The reported and the modelled pose must agree within this, degrees.
pub const FRAME_TOLERANCE_DEG: f64 = 0.1;

/// Correction state of one RSI session.
pub(crate) struct Corrector {
    mode: CorrectionMode,
    space: CorrectionSpace,
    zero_reference: ZeroReference,
    mapping: AxisMapping,
    kinematics: Option<SharedKinematics>,
    frames: WireFrames,
    reference: Option<Reference>,
    last_sent: [f64; 6],
}

impl std::fmt::Debug for Corrector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Corrector")
            .field("mode", &self.mode)
            .field("space", &self.space)
            .field("reference", &self.reference)
            .field("last_sent", &self.last_sent)
            .finish_non_exhaustive()
    }
}

impl Corrector {
    pub(crate) fn new(
        mode: CorrectionMode,
        space: CorrectionSpace,
        zero_reference: ZeroReference,
        mapping: AxisMapping,
        kinematics: Option<SharedKinematics>,
        frames: WireFrames,
    ) -> Self {
        Self {
            mode,
            space,
            zero_reference,
            mapping,
            kinematics,
            frames,
            reference: None,
            last_sent: [0.0; 6],
        }
    }

    /// Latches the zero from the first usable packet; later calls do nothing. Refuses a packet
    /// that lacks what the correction space needs, or whose reported pose disagrees with the
    /// model (Cartesian).
    pub(crate) fn latch(&mut self, frame: &RobFrame) -> Result<(), CorrectionError> {
        if self.reference.is_some() {
            return Ok(());
        }
        let prefer_setpoint = self.zero_reference == ZeroReference::Setpoint;
        let (axes, reported) = if prefer_setpoint && frame.setpoint_axes_deg.is_some() {
            (
                frame.setpoint_axes_deg,
                frame.setpoint_pose.or(frame.measured_pose),
            )
        } else {
            (frame.measured_axes_deg, frame.measured_pose)
        };
        let axes = axes.ok_or(CorrectionError::Missing { what: "AIPos" })?;
        self.reference = Some(match self.space {
            CorrectionSpace::Joint => Reference::Axes {
                zero_deg: axes,
                previous_deg: axes,
            },
            CorrectionSpace::Cartesian => {
                let reported = reported.ok_or(CorrectionError::Missing {
                    what: "RIst/RSol needed for Cartesian corrections",
                })?;
                let kinematics = self
                    .kinematics
                    .as_ref()
                    .ok_or(CorrectionError::NotLatched)?;
                let joints = self.mapping.model_rad_from_kuka_deg(&axes);
                let zero = self.frames.reported(&kinematics.base_from_flange(&joints));
                let (position_mm, rotation_deg) =
                    featherlift_core::kinematics::kuka_flange::pose_distance_mm_deg(
                        &zero,
                        &reported.to_isometry(),
                    );
                if !(position_mm <= FRAME_TOLERANCE_MM && rotation_deg <= FRAME_TOLERANCE_DEG) {
                    return Err(CorrectionError::FrameMismatch {
                        position_mm,
                        rotation_deg,
                    });
                }
                Reference::Pose {
                    zero,
                    previous: zero,
                }
            }
        });
        Ok(())
    }

    /// The correction that holds the arm where it is commanded now.
    pub(crate) fn hold(&self) -> [f64; 6] {
        match self.mode {
            CorrectionMode::Absolute => self.last_sent,
            CorrectionMode::Relative => [0.0; 6],
        }
    }

    /// Records what was sent, so that `hold` repeats it in absolute mode.
    pub(crate) fn sent(&mut self, correction: [f64; 6]) {
        self.last_sent = correction;
    }

    /// The correction that moves the arm to `target` (model joints, rad).
    pub(crate) fn toward(&mut self, target: &JointPositions) -> Result<[f64; 6], CorrectionError> {
        if let Some(index) = target.iter().position(|v| !v.is_finite()) {
            return Err(CorrectionError::NotFinite { index });
        }
        let mode = self.mode;
        match self.reference.as_mut().ok_or(CorrectionError::NotLatched)? {
            Reference::Axes {
                zero_deg,
                previous_deg,
            } => {
                let kuka = self.mapping.kuka_deg_from_model_rad(target);
                let base = if mode == CorrectionMode::Absolute {
                    *zero_deg
                } else {
                    *previous_deg
                };
                *previous_deg = kuka;
                Ok(std::array::from_fn(|i| kuka[i] - base[i]))
            }
            Reference::Pose { zero, previous } => {
                let kinematics = self
                    .kinematics
                    .as_ref()
                    .ok_or(CorrectionError::NotLatched)?;
                let pose = self.frames.reported(&kinematics.base_from_flange(target));
                let base = if mode == CorrectionMode::Absolute {
                    *zero
                } else {
                    *previous
                };
                *previous = pose;
                Ok(pose_difference(&pose, &base))
            }
        }
    }
}

/// X, Y, Z (mm) and A, B, C (deg) taking `from` to `to` in the base frame.
fn pose_difference(to: &Isometry3<f64>, from: &Isometry3<f64>) -> [f64; 6] {
    let dt = (to.translation.vector - from.translation.vector) * 1e3;
    let (a, b, c) = abc_deg_from_rotation(&(to.rotation * from.rotation.inverse()));
    [dt.x, dt.y, dt.z, a, b, c]
}
