//! Limits and drift on the simulated cell with the 100 kg cabin panel (HG-4, HG-8):
//!
//! - guiding the panel down into a joint limit brakes along the S-curve and holds before the
//!   limit minus margin on every emitted command, still in HandGuiding, no spurious Fmax trip
//!   from the deceleration, the snapshot naming the joint; pushing away still moves the part;
//! - every end of guiding is recorded (`last_exit`), the operator's own stop included;
//! - a slow sensor offset drift raises the drift warning before the residual at rest reaches
//!   Fmin; the re-tare is refused before verified standstill, accepted at it, bumpless (the
//!   commanded pose does not change) and brings the residual at rest back to about zero.
//!
//! One calibrated cell for all of it (the calibration is the slow part of the suite).

use crate::control_support::{HOLDER, SimRig, fast_settings, push_at_tool};
use featherlift_cell::control::{
    CellCommand, CellMode, ExitCause, GuidingSubMode, LimitHit, RefusalCode, SequenceMode,
};
use featherlift_core::{Thresholds, Wrench};
use nalgebra::Vector3;

/// The configured upper limit of A2 in this cell, deg (the model allows -5 deg): tighter, so the
/// panel reaches it after about 40 cm of descent instead of 1.6 m; the calibration poses stay
/// below it (at most -72.2 deg).
const A2_MAX_DEG: f64 = -66.0;

fn panel_rig() -> SimRig {
    // Only the test's own offset creep drifts (the temperature walk would blur the numbers).
    crate::control_support::panel_rig(
        11,
        |sim| sim.sensor.drift.temperature_std_k = 0.0,
        |c| {
            fast_settings(c);
            c.space.joint_max_rad[1] = A2_MAX_DEG.to_radians();
        },
    )
}

#[test]
fn limits_and_drift_with_the_cabin_panel() {
    let mut rig = panel_rig();
    descending_into_a_joint_limit_brakes_and_holds_and_moving_away_is_allowed(&mut rig);
    drift_warns_before_fmin_and_the_re_tare_is_bumpless_at_standstill(&mut rig);
}

fn descending_into_a_joint_limit_brakes_and_holds_and_moving_away_is_allowed(rig: &mut SimRig) {
    let t = Thresholds::default();
    let limit_rad = (A2_MAX_DEG - 2.0).to_radians();
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    let z0 = rig.snapshot().base_from_tool.unwrap().translation.z;
    push_at_tool(rig, Vector3::new(0.0, 0.0, -22.0));
    let (mut peak_speed, mut previous, mut worst_dv, mut highest_a2) = (0.0, 0.0, 0.0, f64::MIN);
    let mut peak_force: f64 = 0.0;
    let cycles = rig.run_enabled(HOLDER, 2500, |s| {
        let v = s.commanded_twist_in_base.linear.norm();
        peak_speed = f64::max(peak_speed, v);
        // The braking from speed is smooth; the final approach creeps (below 20 mm/s) and may
        // end on the step check's backstop.
        if previous > 0.02 {
            worst_dv = f64::max(worst_dv, (v - previous).abs());
        }
        previous = v;
        highest_a2 = highest_a2.max(s.commanded_joints_rad.unwrap()[1]);
        peak_force = peak_force.max(s.external_wrench_in_tool.unwrap().force.norm());
        assert!(
            matches!(s.mode, CellMode::HandGuiding { .. }),
            "guiding ended: {:?}, last exit {:?}",
            s.mode,
            s.last_exit
        );
        // Held where the joint limit brakes it (the last creep may pause short of it first).
        peak_speed > 0.1 && v == 0.0 && s.motion_limit.is_some()
    });
    let s = rig.snapshot();
    let dz = s.base_from_tool.unwrap().translation.z - z0;
    eprintln!(
        "held after {cycles} cycles, {:.0} mm down, peak {peak_speed:.3} m/s, largest speed step \
         {:.2} mm/s per cycle, peak external force {peak_force:.1} N, A2 {:.4} deg (limit {:.4})",
        -dz * 1e3,
        worst_dv * 1e3,
        highest_a2.to_degrees(),
        limit_rad.to_degrees()
    );
    assert!(cycles < 2500, "never held");
    assert!(dz < -0.2, "moved only {dz} m");
    assert!(highest_a2 <= limit_rad + 1e-9, "A2 crossed the limit");
    assert!(
        worst_dv <= t.linear_accel_max_m_per_s2 * 0.004 * 1.05,
        "braked with a speed step of {worst_dv} m/s in one cycle"
    );
    match s.motion_limit {
        Some(LimitHit::JointLimit {
            joint: 1,
            upper: true,
            limit_rad: l,
            ..
        }) => assert!((l - limit_rad).abs() < 1e-12),
        other => panic!("the snapshot names {other:?}"),
    }
    assert_eq!(s.last_stop, None, "no stop latched");
    // Still pushing down: nothing moves.
    let held = s.commanded_joints_rad.unwrap();
    run_traced(rig, 100);
    assert!(
        !rig.snapshot().supervisor.drift_warning,
        "a hand pushing at standstill is not drift"
    );
    let a2 = rig.snapshot().commanded_joints_rad.unwrap()[1];
    assert!(a2 <= limit_rad + 1e-9 && (a2 - held[1]).abs() < 1e-4);
    // Pushing up (away from the limit) moves the part.
    push_at_tool(rig, Vector3::new(0.0, 0.0, 24.0));
    run_traced(rig, 500);
    let s = rig.snapshot();
    let up = s.base_from_tool.unwrap().translation.z - z0 - dz;
    assert!(
        up > 0.03,
        "moved {up} m up; mode {:?}, last stop {:?}, limit {:?}, supervisor {:?}, twist {:?}, force {:?}",
        s.mode,
        s.last_stop,
        s.motion_limit,
        s.supervisor,
        s.commanded_twist_in_base,
        s.filtered_wrench_in_tool
    );
    assert!(s.commanded_joints_rad.unwrap()[1] < limit_rad - 0.01);
    assert!(matches!(s.mode, CellMode::HandGuiding { .. }));
    // Let go at speed: the 140 kg decelerate along the S-curve without an Fmax trip.
    // It stops within the acceleration and jerk limits the load allows.
    let (v0, l) = (
        s.commanded_twist_in_base.linear.norm(),
        s.motion_limits.linear,
    );
    let bound_s = v0 / l.accel_max + l.accel_max / l.jerk_max + t.deadband_fade_s + 0.05;
    rig.sim.let_go();
    let mut peak_force: f64 = 0.0;
    let cycles = rig.run_enabled(HOLDER, (bound_s / 0.004) as usize + 50, |s| {
        peak_force = peak_force.max(s.external_wrench_in_tool.unwrap().force.norm());
        s.commanded_twist_in_base.is_zero()
    });
    assert!(
        cycles as f64 * 0.004 <= bound_s,
        "stopped after {cycles} cycles, bound {bound_s} s"
    );
    eprintln!("let go: peak external force {peak_force:.1} N while decelerating");
    let s = rig.snapshot();
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?}",
        s.mode
    );
    assert!(s.commanded_twist_in_base.is_zero());
    // The operator's stop is recorded too; before it, the last recorded end is the
    // verification's.
    assert_eq!(
        s.last_exit.map(|e| (e.from, e.cause)),
        Some((SequenceMode::Verifying, ExitCause::Completed))
    );
    rig.send(CellCommand::StopGuiding).unwrap();
    let exit = rig.snapshot().last_exit.expect("recorded");
    assert_eq!(exit.from, SequenceMode::HandGuiding);
    assert_eq!(
        exit.cause,
        ExitCause::Commanded {
            command: "stop_guiding"
        }
    );
}

/// Runs `n` cycles; if a protective stop latches, prints the cycles before it and returns.
fn run_traced(rig: &mut SimRig, n: usize) {
    let mut trace: Vec<String> = Vec::new();
    rig.run_enabled(HOLDER, n, |s| {
        trace.push(format!(
            "external {:?} twist {:?} A2 {:?} limit {:?} mode {:?}",
            s.external_wrench_in_tool.map(|w| w.force),
            s.commanded_twist_in_base.linear,
            s.commanded_joints_rad.map(|q| q[1]),
            s.motion_limit,
            s.mode
        ));
        let stopped = matches!(s.mode, CellMode::ProtectiveStop { .. });
        if stopped {
            for line in trace.iter().rev().take(16).rev() {
                eprintln!("before the stop: {line}");
            }
        }
        stopped
    });
}

/// The mean external force over `n` cycles (enabling kept alive).
fn mean_external(rig: &mut SimRig, n: usize) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    rig.run_enabled(HOLDER, n, |s| {
        sum += s.external_wrench_in_tool.unwrap().force;
        false
    });
    sum / n as f64
}

fn drift_warns_before_fmin_and_the_re_tare_is_bumpless_at_standstill(rig: &mut SimRig) {
    let fmin = Thresholds::default().force_min_n;
    rig.run_enabled(HOLDER, 400, |_| false);
    assert!(!rig.snapshot().supervisor.drift_warning);
    let before = mean_external(rig, 50).norm();
    // The offset creeps by 2 N/s along the sensor's x axis.
    let creep = Wrench::new(Vector3::new(2.0, 0.0, 0.0), Vector3::zeros());
    rig.sim.set_offset_creep(creep).unwrap();
    // The residual at rest when the warning comes: the mean of the last 50 cycles (0.2 s; the
    // single reading is noisy).
    let mut recent = std::collections::VecDeque::with_capacity(50);
    let mut residual_at_warning = f64::NAN;
    let cycles = rig.run_enabled(HOLDER, 2000, |s| {
        if recent.len() == 50 {
            recent.pop_front();
        }
        recent.push_back(s.external_wrench_in_tool.unwrap().force);
        let mean: Vector3<f64> = recent.iter().sum::<Vector3<f64>>() / recent.len() as f64;
        residual_at_warning = mean.norm();
        s.supervisor.drift_warning
    });
    rig.sim.set_offset_creep(Wrench::ZERO).unwrap();
    eprintln!(
        "drift warning after {cycles} cycles at a residual of {residual_at_warning:.2} N (was {before:.2} N)"
    );
    assert!(cycles < 2000, "no drift warning");
    assert!(
        residual_at_warning < fmin,
        "warned at {residual_at_warning} N"
    );
    // Moving (guided), then stopped: the re-tare waits for verified standstill.
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    assert_eq!(
        rig.send(CellCommand::Retare).unwrap_err().code,
        RefusalCode::WrongMode
    );
    push_at_tool(rig, Vector3::new(0.0, 22.0, 0.0));
    rig.run_enabled(HOLDER, 250, |_| false);
    assert!(!rig.snapshot().commanded_twist_in_base.is_zero());
    rig.sim.let_go();
    rig.send(CellCommand::StopGuiding).unwrap();
    assert_eq!(
        rig.send(CellCommand::Retare).unwrap_err().code,
        RefusalCode::NotAtStandstill
    );
    rig.run_enabled(HOLDER, 600, |_| false);
    let s = rig.snapshot();
    assert!(s.supervisor.standstill && s.supervisor.drift_warning);
    // Bumpless: the commanded pose is the same before and after the re-tare cycle.
    let pose_before = s.commanded_joints_rad.unwrap();
    rig.send(CellCommand::Retare).unwrap();
    rig.run(5);
    let s = rig.snapshot();
    assert_eq!(s.commanded_joints_rad.unwrap(), pose_before);
    assert!(s.commanded_twist_in_base.is_zero());
    let after = mean_external(rig, 200);
    eprintln!(
        "after the re-tare: mean external force {:.3} N",
        after.norm()
    );
    assert!(after.norm() < 1.0, "residual {after:?} after the re-tare");
    assert!(!rig.snapshot().supervisor.drift_warning);
}
