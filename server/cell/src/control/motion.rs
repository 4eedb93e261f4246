//! The motion stage: from a mode's desired twist to the next commanded pose, or to standstill.
//!
//! ```text
//!  desired twist ─▶ gate: every condition holds (+ calibration gate for guiding)? else Hold
//!     ─▶ singularity slow-down ─▶ workspace / keep-out / joint-limit braking ─▶ accel + jerk limiter
//!     ─▶ integrate the tool pose over one cycle ─▶ IK near the last command
//!     ─▶ checks: box, keep-out, joint limits with margin, joint speed, clearance of the
//!        carried boxes and arm links to every obstacle ([`super::collision`]), singularity hold
//!     ─▶ commit the new target, or Hold
//! ```
//! A limit blocks only motion that goes further into it: moving away is always allowed. Braking
//! (jerk-limited stopping distance, in Cartesian space for the box and keep-out volumes, in joint
//! space for the joint limits) zeroes the wish early enough that the S-curve stops the arm before
//! the boundary; the step checks are the backstop (a refused step holds at once). The limit that
//! braked or refused is reported in the snapshot ([`LimitHit`]).
//!
//! When a motion condition is lost while the arm moves (the enabling, or fresh robot or sensor
//! data) the stage does not hold at once: it runs a controlled stop ([`super::braking`]) whose
//! every step goes through the same step checks. A step the checks refuse begins that stop too;
//! a braking step the checks refuse holds at once (a boundary wins over the jolt), as does a
//! latched stop or fault. A stop in progress completes to standstill before any new motion.

use super::braking::{ControlledStop, StopTrigger};
use super::config::{BoxInBase, SpaceLimits};
use super::controller::{Controller, Mode, Target};
use super::events::LimitHit;
use super::sequences::Desired;
use featherlift_core::follow::MotionLimits;
use featherlift_core::{JointPositions, Twist};
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};

/// Below these the twist counts as standstill (m/s, rad/s).
const STILL_LINEAR: f64 = 1e-6;
const STILL_ANGULAR: f64 = 1e-6;

/// Runs the motion stage; returns true when the target moved this cycle.
pub(crate) fn apply(c: &mut Controller, desired: Desired) -> bool {
    c.within_limits = true;
    c.motion_limit = None;
    c.approach_cap_m_per_s = None;
    let Some(target) = c.target else {
        c.hold();
        return false;
    };
    if c.braking.is_some() || stop_on_condition_loss(c) {
        return brake(c, &target);
    }
    let gate_ok = !desired.needs_gate || c.book.gate(&c.thresholds).is_ok();
    if !(c.conditions().all_hold() && gate_ok && desired.twist.is_finite()) {
        c.hold();
        return false;
    }
    let kappa_now = condition_number(&c.kinematics.jacobian(&target.joints));
    let mut wish = desired.twist * singularity_scale(kappa_now, &c.space);
    c.approach_cap_m_per_s = approach_slowdown(c, &mut wish);
    let now = c.limiter.twist();
    let accel_now = c.limiter.acceleration();
    let limits = c.motion_limits;
    let stop_s = stop_time_s(&limits, &now, &accel_now, c.cycle_s);
    let space_hit = brake_for_space(&c.space, &target, &now, stop_s, &mut wish);
    c.motion_limit = space_hit.or_else(|| brake_for_joints(c, &target, stop_s, &mut wish));
    let twist = c.limiter.update_within(&wish, &limits, c.cycle_s);
    if twist.linear.norm() < STILL_LINEAR && twist.angular.norm() < STILL_ANGULAR {
        if wish.is_zero() {
            c.limiter.reset();
        }
        c.twist = Twist::ZERO;
        c.joint_rate_rad_per_s = [0.0; 6];
        return false;
    }
    if commit(c, &target, &twist, kappa_now) {
        return true;
    }
    // A refused step: brake from the motion under way through the same checks.
    let refused = c.motion_limit;
    if c.twist.is_zero() {
        c.hold();
        return false;
    }
    begin_stop(c, StopTrigger::Data);
    let moved = brake(c, &target);
    c.motion_limit = c.motion_limit.or(refused);
    c.within_limits = false;
    moved
}

/// True when a controlled stop must begin: a motion condition is lost, nothing is latched, and
/// the last cycle commanded motion.
fn stop_on_condition_loss(c: &Controller) -> bool {
    !c.conditions().all_hold() && may_brake(c) && !c.twist.is_zero()
}

/// No latch or fault: the mode is a sequence, or Idle (a sequence ended by command while the
/// arm still moves, e.g. `StopGuiding`, does not turn the stop into an instant halt).
fn may_brake(c: &Controller) -> bool {
    !matches!(
        c.mode,
        Mode::Stopped(_) | Mode::Faulted(_) | Mode::Disconnected
    )
}

/// Begins a controlled stop from the limiter's present motion (unless one is under way).
fn begin_stop(c: &mut Controller, trigger: StopTrigger) {
    if c.braking.is_some() {
        return;
    }
    match trigger {
        StopTrigger::Enabling => c.counters.enabling_stops += 1,
        StopTrigger::Data => c.counters.data_stops += 1,
    }
    c.braking = Some(ControlledStop::from_limiter(&c.limiter, trigger));
}

/// One cycle of the controlled stop: the braking twist through the step checks, or the instant
/// hold when a stop or fault latched, a step is refused, or the arm is at rest.
fn brake(c: &mut Controller, target: &Target) -> bool {
    if !may_brake(c) {
        c.hold();
        return false;
    }
    let k = c.conditions();
    let data_ok = k.robot_fresh && k.sensor_fresh && k.no_latch;
    begin_stop(
        c,
        if data_ok {
            StopTrigger::Enabling
        } else {
            StopTrigger::Data
        },
    );
    let Some(stop) = c.braking.as_mut() else {
        c.hold();
        return false;
    };
    let twist = stop.step(&c.limiter, c.cycle_s);
    // At rest, or too slow to move the target: the stop is over (as for the limiter's standstill).
    if stop.at_rest()
        || (twist.linear.norm() < STILL_LINEAR && twist.angular.norm() < STILL_ANGULAR)
    {
        match stop.trigger {
            StopTrigger::Enabling => c.counters.enabling_stops_completed += 1,
            StopTrigger::Data => c.counters.data_stops_completed += 1,
        }
        c.hold();
        return false;
    }
    let kappa_now = condition_number(&c.kinematics.jacobian(&target.joints));
    if commit(c, target, &twist, kappa_now) {
        return true;
    }
    c.hold();
    false
}

/// Integrates `twist` over one cycle and commits the step if the checks pass; otherwise records
/// the limit (the caller holds or brakes). True when the target moved.
fn commit(c: &mut Controller, target: &Target, twist: &Twist, kappa_now: f64) -> bool {
    let next_tool = integrate(&target.base_from_tool, twist, c.cycle_s);
    match check_step(c, target, &next_tool, kappa_now) {
        Ok(joints) => {
            c.joint_rate_rad_per_s =
                std::array::from_fn(|i| (joints[i] - target.joints[i]) / c.cycle_s);
            c.target = Some(Target {
                joints,
                base_from_tool: next_tool,
            });
            c.twist = *twist;
            true
        }
        Err(hit) => {
            // The backstop: braking above should have stopped the arm before this point.
            c.within_limits = false;
            c.motion_limit = Some(hit);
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

/// Caps `wish` near a mounting face while the part is guided ([`featherlift_core::follow::ApproachSlowdown`]): the
/// linear speed at the cap, the rotation so the part's farthest point moves no faster. Answers
/// the cap when it applies (the part guided, a payload carried, a mounting face in the scene).
fn approach_slowdown(c: &Controller, wish: &mut Twist) -> Option<f64> {
    if !matches!(c.mode, Mode::Guiding { .. }) {
        return None;
    }
    let (gap_m, lever_m) = c.payload_face_gap?;
    let slowdown = &c.collision.approach_slowdown;
    let cap = slowdown.speed_cap_m_per_s(gap_m);
    if !cap.is_finite() {
        return None;
    }
    let turn_cap = slowdown.turn_cap_rad_per_s(gap_m, lever_m);
    let clamp = |v: Vector3<f64>, max: f64| {
        let n = v.norm();
        if n > max { v * (max / n) } else { v }
    };
    *wish = Twist::new(clamp(wish.linear, cap), clamp(wish.angular, turn_cap));
    Some(cap)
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

/// Time a jerk-limited stop from the twist `now` (accelerating at `accel_now`) takes to cover
/// its stopping distance at the current speed (distance / speed), plus three cycles, s. The
/// deceleration first has to ramp through the present acceleration, hence the jerk terms.
fn stop_time_s(l: &MotionLimits, now: &Twist, accel_now: &Twist, dt: f64) -> f64 {
    let one = |v: f64, a0: f64, c: &featherlift_core::follow::ChannelLimits| {
        let (accel, jerk) = (c.accel_max.max(1e-6), c.jerk_max.max(1e-6));
        v / (2.0 * accel) + (accel + 2.0 * a0) / jerk
    };
    let linear = one(now.linear.norm(), accel_now.linear.norm(), &l.linear);
    let angular = one(now.angular.norm(), accel_now.angular.norm(), &l.angular);
    // 25 % margin: the joint-space estimate linearises the arm, and the limiter's tail (its
    // deceleration bounded by sqrt(2 j v)) is slower than the constant-deceleration model.
    STOP_MARGIN * linear.max(angular) + 3.0 * dt
}

/// At rest, motion towards a joint limit closer than this is not begun, rad (0.03°).
const JOINT_REST_ZONE_RAD: f64 = 5e-4;

/// Safety factor on the estimated stopping time.
const STOP_MARGIN: f64 = 1.25;

/// Zeroes the components of `wish` that would carry the TCP into a boundary before it can brake
/// (jerk-limited: the deceleration itself needs a ramp); returns the boundary that braked.
fn brake_for_space(
    space: &SpaceLimits,
    target: &Target,
    now: &Twist,
    stop_s: f64,
    wish: &mut Twist,
) -> Option<LimitHit> {
    let p = target.base_from_tool.translation.vector;
    let brake = |v: f64| v * stop_s + 1e-3;
    let mut hit = None;
    let w = &space.workspace;
    for i in 0..3 {
        let v = now.linear[i].abs();
        if wish.linear[i] > 0.0 && w.max_m[i] - p[i] <= brake(v) {
            wish.linear[i] = 0.0;
            hit = Some(LimitHit::Workspace {
                axis: i,
                upper: true,
            });
        }
        if wish.linear[i] < 0.0 && p[i] - w.min_m[i] <= brake(v) {
            wish.linear[i] = 0.0;
            hit = Some(LimitHit::Workspace {
                axis: i,
                upper: false,
            });
        }
    }
    let zones = &space.keep_out[..space.keep_out_count.min(space.keep_out.len())];
    for (index, zone) in zones.iter().enumerate() {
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
            let towards_min =
                wish.linear[i] > 0.0 && p[i] < zone.min_m[i] && zone.min_m[i] - p[i] <= brake(v);
            let towards_max =
                wish.linear[i] < 0.0 && p[i] > zone.max_m[i] && p[i] - zone.max_m[i] <= brake(v);
            if towards_min || towards_max {
                wish.linear[i] = 0.0;
                hit = Some(LimitHit::KeepOut { index });
            }
        }
    }
    hit
}

/// Brakes (zeroes the wish, so the limiter decelerates along its S-curve) when a joint moving
/// towards its limit minus margin would not stop in the room left, unless the wish moves that
/// joint away from the limit. Returns the joint limit that braked.
fn brake_for_joints(
    c: &Controller,
    target: &Target,
    stop_s: f64,
    wish: &mut Twist,
) -> Option<LimitHit> {
    let s = &c.space;
    for i in 0..6 {
        let rate = c.joint_rate_rad_per_s[i];
        let q = target.joints[i];
        let (lo, hi) = (
            s.joint_min_rad[i] + s.joint_margin_rad,
            s.joint_max_rad[i] - s.joint_margin_rad,
        );
        // At rest a wider zone (hysteresis): a creep towards the limit ends in it, instead of
        // pausing ever closer outside the moving zone.
        let reach = if rate == 0.0 {
            JOINT_REST_ZONE_RAD
        } else {
            rate.abs() * stop_s + 1e-4
        };
        let upper = match rate {
            r if r != 0.0 => r > 0.0,
            _ if hi - q <= reach => true,
            _ if q - lo <= reach => false,
            _ => continue,
        };
        let room = if upper { hi - q } else { q - lo };
        if room > reach {
            continue;
        }
        let hit = LimitHit::JointLimit {
            joint: i,
            upper,
            position_rad: q,
            limit_rad: if upper { hi } else { lo },
        };
        let probe_tool = integrate(&target.base_from_tool, wish, c.cycle_s);
        let probe = c
            .kinematics
            .inverse(&(probe_tool * c.flange_from_tool.inverse()), &target.joints);
        let towards = match probe {
            Ok(p) if upper => p[i] > q,
            Ok(p) => p[i] < q,
            Err(_) => true,
        };
        if towards {
            *wish = Twist::ZERO;
            return Some(hit);
        }
    }
    None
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

/// The joints of the candidate step, or the limit that refuses it.
fn check_step(
    c: &Controller,
    target: &Target,
    next_tool: &Isometry3<f64>,
    kappa_now: f64,
) -> Result<JointPositions, LimitHit> {
    let space = &c.space;
    let (p_now, p_next) = (
        target.base_from_tool.translation.vector,
        next_tool.translation.vector,
    );
    if outside_by(&space.workspace, &p_next) > outside_by(&space.workspace, &p_now) {
        let axis = (0..3)
            .max_by(|&a, &b| {
                let out = |i: usize| {
                    (space.workspace.min_m[i] - p_next[i]).max(p_next[i] - space.workspace.max_m[i])
                };
                out(a).total_cmp(&out(b))
            })
            .unwrap_or(0);
        let upper = p_next[axis] > space.workspace.max_m[axis];
        return Err(LimitHit::Workspace { axis, upper });
    }
    let zones = &space.keep_out[..space.keep_out_count.min(space.keep_out.len())];
    for (index, zone) in zones.iter().enumerate() {
        if inside_by(zone, &p_next) > inside_by(zone, &p_now) {
            return Err(LimitHit::KeepOut { index });
        }
    }
    let next_flange = next_tool * c.flange_from_tool.inverse();
    let joints = c
        .kinematics
        .inverse(&next_flange, &target.joints)
        .map_err(|_| LimitHit::Unreachable)?;
    for (i, (&next, &now)) in joints.iter().zip(target.joints.iter()).enumerate() {
        if (next - now).abs() > space.joint_speed_max_rad_per_s[i] * c.cycle_s {
            return Err(LimitHit::JointSpeed { joint: i });
        }
        let lo = space.joint_min_rad[i] + space.joint_margin_rad;
        let hi = space.joint_max_rad[i] - space.joint_margin_rad;
        let violation = |q: f64| (lo - q).max(q - hi).max(0.0);
        if violation(next) > violation(now) {
            let upper = next > hi;
            return Err(LimitHit::JointLimit {
                joint: i,
                upper,
                position_rad: now,
                limit_rad: if upper { hi } else { lo },
            });
        }
    }
    super::collision::check_step(c, target, next_tool, &joints)?;
    let kappa_next = condition_number(&c.kinematics.jacobian(&joints));
    let towards_singularity = kappa_next.is_nan() || kappa_next >= kappa_now;
    if kappa_next >= space.singularity_hold_condition && towards_singularity {
        return Err(LimitHit::Singularity {
            condition: kappa_next,
            hold_condition: space.singularity_hold_condition,
        });
    }
    Ok(joints)
}
