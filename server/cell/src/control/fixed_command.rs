//! Commands in the form the cell thread takes them: [`validate`] checks everything in a
//! [`CellCommand`] that does not depend on the cell's state (pose counts, finite poses and
//! numbers, threshold ranges) on the caller's thread and copies it into the fixed-size,
//! unboxed [`FixedCommand`] (a calibration plan as a [`PosePlan`] array), so the cell thread
//! never allocates or frees for a command.
//!
//! ```text
//!  CellHandle::submit(CellCommand) ─▶ validate ─▶ FixedCommand ─▶ queue ─▶ Controller::handle
//!                                        └─▶ Err(Refused) to the caller, nothing queued
//! ```

use super::api::DeclaredLoad;
use super::api::{CellCommand, MAX_CALIBRATION_POSES};
use super::refusal::Refused;
use super::snapshot::{CalibrationStage, GuidingSubMode};
use featherlift_core::{JointPositions, Thresholds};
use serde::{Deserialize, Serialize};

/// The largest mass a declared load may have, kg.
const MAX_LOAD_MASS_KG: f64 = 1000.0;

/// The fixed-size form of a calibration plan, as the cell thread stores it (no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PosePlan {
    /// The poses; the first `count` are the plan.
    #[serde(with = "plan_joints")]
    pub(crate) joints: [JointPositions; MAX_CALIBRATION_POSES],
    /// How many.
    pub(crate) count: usize,
}

/// [`CellCommand`] with its pose list in a fixed array (unboxed on purpose, see [`Request`]).
/// The cell's tape records it as handled ([`super::tape`]).
#[allow(clippy::large_enum_variant, missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum FixedCommand {
    ProtectiveStop,
    ResetStop,
    AcquireEnable {
        holder_id: u64,
    },
    EnablingHeartbeat {
        holder_id: u64,
    },
    ReleaseEnable {
        holder_id: u64,
    },
    StartCalibration {
        stage: CalibrationStage,
        plan: PosePlan,
    },
    AcceptCalibration,
    RejectCalibration,
    StartVerification,
    StartGuiding {
        sub_mode: GuidingSubMode,
        speed_scale: f64,
    },
    StopGuiding,
    StartUnload {
        duration_s: f64,
    },
    PauseUnload,
    ResumeUnload,
    AbortUnload,
    Retare,
    SetThresholds(Thresholds),
    SetLoads {
        fixture: Option<DeclaredLoad>,
        payload: Option<DeclaredLoad>,
    },
    ConfirmFastened,
    SetCarriedShapes(featherlift_core::geometry::CarriedShapes),
    SetLoadInertia {
        inertia_at_com_in_sensor: nalgebra::Matrix3<f64>,
    },
}

/// Checks everything that does not depend on the cell's state and copies into fixed form.
pub(crate) fn validate(cmd: CellCommand) -> Result<FixedCommand, Refused> {
    use CellCommand as C;
    use FixedCommand as F;
    Ok(match cmd {
        C::ProtectiveStop => F::ProtectiveStop,
        C::ResetStop => F::ResetStop,
        C::AcquireEnable { holder_id } => F::AcquireEnable { holder_id },
        C::EnablingHeartbeat { holder_id } => F::EnablingHeartbeat { holder_id },
        C::ReleaseEnable { holder_id } => F::ReleaseEnable { holder_id },
        C::StartCalibration { stage, poses } => F::StartCalibration {
            stage,
            plan: pose_plan(stage, &poses)?,
        },
        C::AcceptCalibration => F::AcceptCalibration,
        C::RejectCalibration => F::RejectCalibration,
        C::StartVerification => F::StartVerification,
        C::StartGuiding {
            sub_mode,
            speed_scale,
        } => {
            if !(speed_scale.is_finite() && speed_scale > 0.0 && speed_scale <= 1.0) {
                return Err(Refused::InvalidSpeedScale { value: speed_scale });
            }
            if let GuidingSubMode::Insertion { axis_in_tool } = sub_mode {
                let norm = axis_in_tool.norm();
                if !(norm.is_finite() && norm > 1e-6) {
                    return Err(Refused::InvalidInsertionAxis);
                }
            }
            F::StartGuiding {
                sub_mode,
                speed_scale,
            }
        }
        C::StopGuiding => F::StopGuiding,
        C::StartUnload { duration_s } => {
            if !(duration_s.is_finite() && (5.0..=600.0).contains(&duration_s)) {
                return Err(Refused::InvalidUnloadDuration {
                    value_s: duration_s,
                });
            }
            F::StartUnload { duration_s }
        }
        C::PauseUnload => F::PauseUnload,
        C::ResumeUnload => F::ResumeUnload,
        C::AbortUnload => F::AbortUnload,
        C::Retare => F::Retare,
        C::SetThresholds(t) => {
            t.validate().map_err(Refused::InvalidThresholds)?;
            F::SetThresholds(t)
        }
        C::SetLoads { fixture, payload } => {
            for (slot, load) in [("fixture", fixture), ("payload", payload)] {
                if let Some(l) = load
                    && !(l.mass_kg.is_finite() && l.mass_kg > 0.0 && l.mass_kg <= MAX_LOAD_MASS_KG)
                {
                    return Err(Refused::InvalidLoadMass {
                        slot,
                        mass_kg: l.mass_kg,
                        max_kg: MAX_LOAD_MASS_KG,
                    });
                }
            }
            F::SetLoads { fixture, payload }
        }
        C::ConfirmFastened => F::ConfirmFastened,
        C::SetCarriedShapes(shapes) => F::SetCarriedShapes(*shapes),
        C::SetLoadInertia {
            inertia_at_com_in_sensor: i,
        } => {
            let symmetric = (i - i.transpose()).norm() <= 1e-9 * (1.0 + i.norm());
            if !(i.iter().all(|v| v.is_finite())
                && symmetric
                && i.diagonal().iter().all(|d| *d >= 0.0))
            {
                return Err(Refused::InvalidInertia);
            }
            F::SetLoadInertia {
                inertia_at_com_in_sensor: i,
            }
        }
    })
}

fn pose_plan(stage: CalibrationStage, poses: &[JointPositions]) -> Result<PosePlan, Refused> {
    let min = if stage == CalibrationStage::Offset {
        1
    } else {
        3
    };
    if poses.len() < min || poses.len() > MAX_CALIBRATION_POSES {
        return Err(Refused::InvalidPoseCount {
            count: poses.len(),
            min,
            max: MAX_CALIBRATION_POSES,
        });
    }
    let mut plan = PosePlan {
        joints: [[0.0; 6]; MAX_CALIBRATION_POSES],
        count: poses.len(),
    };
    for (index, pose) in poses.iter().enumerate() {
        if !pose.iter().all(|q| q.is_finite()) {
            return Err(Refused::NonFinitePose { index });
        }
        plan.joints[index] = *pose;
    }
    Ok(plan)
}

/// A plan's poses as a list of the planned ones (the unused slots are zeros in the fixed form).
mod plan_joints {
    use super::{JointPositions, MAX_CALIBRATION_POSES};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(super) fn serialize<S: Serializer>(
        joints: &[JointPositions; MAX_CALIBRATION_POSES],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        joints.as_slice().serialize(s)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<[JointPositions; MAX_CALIBRATION_POSES], D::Error> {
        let list = Vec::<JointPositions>::deserialize(d)?;
        let mut joints = [[0.0; 6]; MAX_CALIBRATION_POSES];
        if list.len() > MAX_CALIBRATION_POSES {
            return Err(serde::de::Error::invalid_length(
                list.len(),
                &"at most 24 poses",
            ));
        }
        joints[..list.len()].copy_from_slice(&list);
        Ok(joints)
    }
}
