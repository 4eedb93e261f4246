//! The motion stage: from a mode's desired twist to the next commanded pose, or to standstill.
//!
//! ```text
//!  desired twist ─▶ gate: every condition holds (+ calibration gate for guiding)? else Hold
//!     ─▶ singularity slow-down ─▶ workspace / keep-out braking ─▶ accel + jerk limiter
//!     ─▶ integrate the tool pose over one cycle ─▶ IK near the last command
//!     ─▶ checks: box, keep-out, joint limits with margin, joint speed, singularity hold
//!     ─▶ commit the new target, or Hold
//! ```
//! A limit blocks only motion that goes further into it: moving away is always allowed. Every
//! check works on the candidate step, so a refused step leaves the target where it was.

use super::config::{BoxInBase, SpaceLimits};
use super::controller::{Controller, Target};
use super::sequences::Desired;
use featherlift_core::{JointPositions, Twist};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};

/// Below these the twist counts as standstill (m/s, rad/s).
const STILL_LINEAR: f64 = 1e-6;
const STILL_ANGULAR: f64 = 1e-6;

/// Runs the motion stage; returns true when the target moved this cycle.
pub(crate) fn apply(c: &mut Controller, desired: Desired) -> bool {
    c.within_limits = true;
    let Some(target) = c.target else {
        c.hold();
        return false;
    };
    let gate_ok = !desired.needs_gate || c.book.gate(&c.thresholds).is_ok();
    if !(c.conditions().all_hold() && gate_ok && desired.twist.is_finite()) {
        c.hold();
        return false;
    }
    let kappa_now = condition_number(&c.kinematics.jacobian(&target.joints));
    let mut wish = desired.twist * singularity_scale(kappa_now, &c.space);
    brake_for_space(
        &c.space,
        &target,
        &c.limiter.twist(),
        c.thresholds.linear_accel_max_m_per_s2,
        c.cycle_s,
        &mut wish,
    );
    let twist = c.limiter.update(&wish, c.cycle_s);
    if twist.linear.norm() < STILL_LINEAR && twist.angular.norm() < STILL_ANGULAR {
        if wish.is_zero() {
            c.limiter.reset();
        }
        c.twist = Twist::ZERO;
        return false;
    }
    let next_tool = integrate(&target.base_from_tool, &twist, c.cycle_s);
    match check_step(c, &target, &next_tool, kappa_now) {
        Some(joints) => {
            c.target = Some(Target {
                joints,
                base_from_tool: next_tool,
            });
            c.twist = twist;
            true
        }
        None => {
            c.within_limits = false;
            c.hold();
            false
        }
    }
}

/// The tool pose after moving with `twist` (base frame, about the TCP) for `dt_s`.
pub(crate) fn integrate(
    base_from_tool: &Isometry3<f64>,
    twist: &Twist,
    dt_s: f64,
) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_scaled_axis(twist.angular * dt_s) * base_from_tool.rotation;
    let translation = base_from_tool.translation.vector + twist.linear * dt_s;
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// The Jacobian's condition number (σ_max / σ_min; infinite when singular).
pub(crate) fn condition_number(jacobian: &Matrix6<f64>) -> f64 {
    let sv = jacobian.singular_values();
    let (max, min) = (sv.max(), sv.min());
    if min > 0.0 && max.is_finite() {
        max / min
    } else {
        f64::INFINITY
    }
}

/// 1 below the slow-down threshold, falling linearly to 0.1 at the hold threshold.
pub(crate) fn singularity_scale(kappa: f64, space: &SpaceLimits) -> f64 {
    let (slow, hold) = (
        space.singularity_slow_condition,
        space.singularity_hold_condition,
    );
    if kappa.is_nan() || kappa <= slow {
        return 1.0;
    }
    let fraction = ((hold - kappa) / (hold - slow)).clamp(0.0, 1.0);
    0.1 + 0.9 * fraction
}

/// Zeroes the components of `wish` that would carry the TCP into a boundary before it can brake.
fn brake_for_space(
    space: &SpaceLimits,
    target: &Target,
    now: &Twist,
    accel: f64,
    dt: f64,
    wish: &mut Twist,
) {
    let p = target.base_from_tool.translation.vector;
    let brake = |v: f64| v * v / (2.0 * accel.max(1e-6)) + v.abs() * dt * 3.0 + 1e-3;
    let w = &space.workspace;
    for i in 0..3 {
        let v = now.linear[i].abs();
        if wish.linear[i] > 0.0 && w.max_m[i] - p[i] <= brake(v) {
            wish.linear[i] = 0.0;
        }
        if wish.linear[i] < 0.0 && p[i] - w.min_m[i] <= brake(v) {
            wish.linear[i] = 0.0;
        }
    }
    for zone in &space.keep_out[..space.keep_out_count.min(space.keep_out.len())] {
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let overlaps = |a: usize| {
                p[a] >= zone.min_m[a] - brake(now.linear[a].abs())
                    && p[a] <= zone.max_m[a] + brake(now.linear[a].abs())
            };
            if !(overlaps(j) && overlaps(k)) {
                continue;
            }
            let v = now.linear[i].abs();
            if wish.linear[i] > 0.0 && p[i] < zone.min_m[i] && zone.min_m[i] - p[i] <= brake(v) {
                wish.linear[i] = 0.0;
            }
            if wish.linear[i] < 0.0 && p[i] > zone.max_m[i] && p[i] - zone.max_m[i] <= brake(v) {
                wish.linear[i] = 0.0;
            }
        }
    }
}

/// How far `p` is outside `zone` (0 inside).
fn outside_by(zone: &BoxInBase, p: &Vector3<f64>) -> f64 {
    (0..3)
        .map(|i| (zone.min_m[i] - p[i]).max(p[i] - zone.max_m[i]).max(0.0))
        .fold(0.0, f64::max)
}

/// How deep `p` is inside `zone` (0 outside).
fn inside_by(zone: &BoxInBase, p: &Vector3<f64>) -> f64 {
    if !zone.contains(p) {
        return 0.0;
    }
    (0..3)
        .map(|i| (p[i] - zone.min_m[i]).min(zone.max_m[i] - p[i]))
        .fold(f64::INFINITY, f64::min)
}

/// The joints of the candidate step, or None when a limit refuses it.
fn check_step(
    c: &Controller,
    target: &Target,
    next_tool: &Isometry3<f64>,
    kappa_now: f64,
) -> Option<JointPositions> {
    let space = &c.space;
    let (p_now, p_next) = (
        target.base_from_tool.translation.vector,
        next_tool.translation.vector,
    );
    if outside_by(&space.workspace, &p_next) > outside_by(&space.workspace, &p_now) {
        return None;
    }
    for zone in &space.keep_out[..space.keep_out_count.min(space.keep_out.len())] {
        if inside_by(zone, &p_next) > inside_by(zone, &p_now) {
            return None;
        }
    }
    let next_flange = next_tool * c.flange_from_tool.inverse();
    let joints = c.kinematics.inverse(&next_flange, &target.joints).ok()?;
    for (i, (&next, &now)) in joints.iter().zip(target.joints.iter()).enumerate() {
        let step = (next - now).abs();
        let step_ok = step <= space.joint_speed_max_rad_per_s[i] * c.cycle_s;
        let lo = space.joint_min_rad[i] + space.joint_margin_rad;
        let hi = space.joint_max_rad[i] - space.joint_margin_rad;
        let violation = |q: f64| (lo - q).max(q - hi).max(0.0);
        if !step_ok || violation(next) > violation(now) {
            return None;
        }
    }
    let kappa_next = condition_number(&c.kinematics.jacobian(&joints));
    let towards_singularity = kappa_next.is_nan() || kappa_next >= kappa_now;
    if kappa_next >= space.singularity_hold_condition && towards_singularity {
        return None;
    }
    Some(joints)
}
