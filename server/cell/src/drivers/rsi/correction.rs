//! Turns the cell's absolute joint targets into the wire's corrections.
//!
//! On the first packet the zero is latched (the setpoint `ASPos`/`RSol`, or the measured value,
//! per [`ZeroReference`]). Then, per reply:
//! - absolute mode: correction = target − zero (held by HOLDON=1 if a reply is late);
//! - relative mode: correction = target − previous target, and zero when holding (a held non-zero
//!   increment would keep moving the arm).
//!
//! Joint corrections are degrees through the [`AxisMapping`]. Cartesian corrections (mm, degrees)
//! are the flange pose of the target (forward kinematics) relative to the latched pose, in the
//! robot base frame: translation difference, and the base-frame rotation `R_target · R_zero⁻¹` as
//! A/B/C. This assumes the KRL runs with `$TOOL` = flange and `$BASE` = robot root, and POSCORR
//! `RefCorrSys` = Base; verify on hardware before relying on Cartesian mode.

use super::types::{AxisMapping, CorrectionMode, CorrectionSpace, RobFrame, ZeroReference};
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
    /// Flange poses in the base frame, SI.
    Pose {
        zero: Isometry3<f64>,
        previous: Isometry3<f64>,
    },
}

/// Why a target could not become a correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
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
}

/// Correction state of one RSI session.
pub(crate) struct Corrector {
    mode: CorrectionMode,
    space: CorrectionSpace,
    zero_reference: ZeroReference,
    mapping: AxisMapping,
    kinematics: Option<SharedKinematics>,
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
    ) -> Self {
        Self {
            mode,
            space,
            zero_reference,
            mapping,
            kinematics,
            reference: None,
            last_sent: [0.0; 6],
        }
    }

    /// Latches the zero from the first usable packet; later calls do nothing.
    /// Returns false when the packet lacks what the correction space needs.
    pub(crate) fn latch(&mut self, frame: &RobFrame) -> bool {
        if self.reference.is_some() {
            return true;
        }
        let prefer_setpoint = self.zero_reference == ZeroReference::Setpoint;
        self.reference = match self.space {
            CorrectionSpace::Joint => {
                let axes = if prefer_setpoint {
                    frame.setpoint_axes_deg.or(frame.measured_axes_deg)
                } else {
                    frame.measured_axes_deg
                };
                axes.map(|a| Reference::Axes {
                    zero_deg: a,
                    previous_deg: a,
                })
            }
            CorrectionSpace::Cartesian => {
                let pose = if prefer_setpoint {
                    frame.setpoint_pose.or(frame.measured_pose)
                } else {
                    frame.measured_pose
                };
                pose.map(|p| {
                    let iso = p.to_isometry();
                    Reference::Pose {
                        zero: iso,
                        previous: iso,
                    }
                })
            }
        };
        self.reference.is_some()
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
                let pose = kinematics.base_from_flange(target);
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
