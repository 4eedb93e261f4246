//! The collision check of every commanded step and of the declared carried boxes.
//!
//! ```text
//!  next tool pose + next joints ─▶ scene.worst(carried boxes, link capsules) ─▶ closer than its
//!  margin and closer than now?  ─▶ refuse (LimitHit::Collision naming the pair and distance)
//! ```
//! Moving away from an obstacle is always allowed, as for the other limits. The approach mode
//! (the carried boxes' margin to a mounting face reduced to the approach margin) holds while the part
//! is hand-guided or unloaded with its insertion axis along the face's inward normal: the
//! insertion sub-mode's axis, otherwise the payload box's +z (the load frame's axis through the
//! part towards its mating face). Automatic motion (calibration) never uses it. Nothing here
//! allocates.

use super::controller::{Controller, Target};
use super::events::LimitHit;
use super::modes::Mode;
use super::refusal::Refused;
use super::snapshot::{GuidingSubMode, UnloadPhase};
use featherlift_core::JointPositions;
use featherlift_core::geometry::{Approach, CarriedRole, CarriedShapes, Inadmissible, PoseContext};
use nalgebra::Isometry3;

/// A step may deepen a pair's overlap of its margin by no more than this, m (rounding).
const DEEPER_TOLERANCE_M: f64 = 1e-9;

/// The approach mode of this cycle, if any.
fn approach(c: &Controller, base_from_tool: &Isometry3<f64>) -> Option<Approach> {
    let axis_in_tool = match c.mode {
        Mode::Guiding {
            sub_mode: GuidingSubMode::Insertion { axis_in_tool },
            ..
        } => axis_in_tool.try_normalize(1e-9)?,
        Mode::Guiding { .. } | Mode::Unloading(_) => {
            let payload = c.carried.iter().find(|b| b.role == CarriedRole::Payload)?;
            payload.tool_from_box.rotation * nalgebra::Vector3::z()
        }
        _ => return None,
    };
    Some(Approach {
        axis_in_base: base_from_tool.rotation * axis_in_tool,
    })
}

/// Refuses the step to `next_tool` / `next_joints` when a pair ends closer than its margin and
/// closer than it is at `target`.
pub(crate) fn check_step(
    c: &Controller,
    target: &Target,
    next_tool: &Isometry3<f64>,
    next_joints: &JointPositions,
) -> Result<(), LimitHit> {
    let scene = &c.collision.scene;
    let next_points = c.kinematics.chain_points(next_joints);
    let mode = approach(c, next_tool);
    let Some(worst) = scene.worst(
        &c.carried,
        next_tool,
        next_points.as_ref(),
        &c.collision.margins,
        mode.as_ref(),
    ) else {
        return Ok(());
    };
    if !worst.violates() {
        return Ok(());
    }
    let now_points = c.kinematics.chain_points(&target.joints);
    let now = scene
        .distance_of(
            &worst,
            &c.carried,
            &target.base_from_tool,
            now_points.as_ref(),
        )
        .unwrap_or(f64::INFINITY);
    if worst.distance_m < now - DEEPER_TOLERANCE_M {
        return Err(LimitHit::Collision {
            shape: worst.shape,
            obstacle: worst.obstacle,
            distance_m: worst.distance_m,
            margin_m: worst.margin_m,
        });
    }
    Ok(())
}

impl Controller {
    /// The same rule the planner applies: joint margin, clearance of what is carried now,
    /// singularity distance.
    pub(crate) fn admissible(&self, joints: &JointPositions, index: usize) -> Result<(), Refused> {
        let rule = self.space.admissibility(self.collision.margins);
        let context = PoseContext {
            scene: &self.collision.scene,
            carried: &self.carried,
            flange_from_tool: self.flange_from_tool,
        };
        rule.check(&*self.kinematics, joints, &context)
            .map_err(|e| match e {
                Inadmissible::JointMargin { .. } => Refused::PoseOutsideLimits { index },
                Inadmissible::Singularity {
                    condition,
                    hold_condition,
                } => Refused::PoseNearSingularity {
                    index,
                    condition,
                    hold_condition,
                },
                Inadmissible::Clearance(c) => Refused::Collision {
                    index: Some(index),
                    shape: c.shape,
                    obstacle: c.obstacle,
                    distance_m: c.distance_m,
                    margin_m: c.margin_m,
                },
            })
    }

    /// Declares the carried boxes (where loads may be declared; they stay until declared again).
    /// Refused, changing nothing, when one would overlap an obstacle where the arm stands
    /// (deeper than the approach margin allows).
    pub(crate) fn set_carried_shapes(&mut self, shapes: CarriedShapes) -> Result<(), Refused> {
        let unload_complete =
            matches!(self.mode, Mode::Unloading(run) if run.phase == UnloadPhase::Complete);
        if self.mode.is_active() && !unload_complete {
            return Err(self.wrong_mode(
                "set_carried_shapes",
                "Idle (or unload complete), ProtectiveStop, Fault or Disconnected",
            ));
        }
        if let Some(target) = self.target {
            let points = self.kinematics.chain_points(&target.joints);
            let worst = self.collision.scene.worst(
                &shapes,
                &target.base_from_tool,
                points.as_ref(),
                &self.collision.margins,
                None,
            );
            if let Some(w) = worst
                && w.distance_m < self.collision.margins.approach_m.min(0.0)
            {
                return Err(Refused::Collision {
                    index: None,
                    shape: w.shape,
                    obstacle: w.obstacle,
                    distance_m: w.distance_m,
                    margin_m: w.margin_m,
                });
            }
        }
        self.carried = shapes;
        Ok(())
    }
}
