//! Hand guiding on the simulated cell: the part moves the way it is pushed, at the S-curve's
//! speed, and stops when let go; a push above Fmax stops the arm at once and latches until an
//! explicit re-arm (HG-3, HG-6, HG-7, FT-4).

use crate::control_support::{
    HOLDER, SimRig, calibrated_rig, declare_inertia, tool_origin_in_payload,
};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode, RefusalCode, StopCause};
use featherlift_cell::driver::RobotCommand;
use featherlift_cell::sim::HandAction;
use featherlift_core::Thresholds;
use featherlift_core::follow::{FollowLaw, MotionLimits};
use nalgebra::Vector3;
use std::time::Duration;

fn push(rig: &crate::control_support::SimRig, force_in_base_n: Vector3<f64>, seconds: f64) {
    let action = HandAction::Wrench {
        point_in_load_m: tool_origin_in_payload(rig),
        force_in_base_n,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(action, Some(Duration::from_secs_f64(seconds)))
        .unwrap();
}

/// One calibrated cell for both scenarios (a calibration is the slow part of the suite).
#[test]
fn guiding_on_the_simulated_cell() {
    let mut rig = calibrated_rig("onboard_unit_46kg.toml", 0.6, 5);
    declare_inertia(&mut rig);
    the_part_follows_the_push_at_the_s_curve_speed_and_stops_when_let_go(&mut rig);
    a_push_above_fmax_stops_at_once_and_latches_until_re_armed(&mut rig);
}

fn the_part_follows_the_push_at_the_s_curve_speed_and_stops_when_let_go(rig: &mut SimRig) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::TranslationOnly,
        speed_scale: 1.0,
    })
    .unwrap();
    let start = rig.snapshot().base_from_tool.unwrap().translation.vector;
    let hand_n = 20.0;
    push(rig, Vector3::new(0.0, hand_n, 0.0), 10.0);
    let mut k = 0;
    rig.run_enabled(HOLDER, 1500, |s| {
        k += 1;
        if k % 25 == 0 {
            eprintln!(
                "T F {:.2} v {:.4}",
                s.external_wrench_in_tool.unwrap().force.norm(),
                s.commanded_twist_in_base.linear.norm()
            );
        }
        false
    });
    // Steady state: speed and direction over the last 0.4 s of the push.
    let p0 = rig.snapshot().base_from_tool.unwrap().translation.vector;
    rig.run_enabled(HOLDER, 100, |s| {
        eprintln!(
            "F {:.2} filt {:.2} v {:.4} a? ",
            s.external_wrench_in_tool.unwrap().force.norm(),
            s.filtered_wrench_in_tool.unwrap().force.norm(),
            s.commanded_twist_in_base.linear.norm()
        );
        false
    });
    let s = rig.snapshot();
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?} {:?}",
        s.mode,
        s.last_stop
    );
    let p1 = s.base_from_tool.unwrap().translation.vector;
    let velocity = (p1 - p0) / 0.4;
    let expected = FollowLaw::new(&Thresholds::default())
        .force_curve()
        .value(hand_n);
    eprintln!(
        "filtered {:?} external {:?} truth hand {:?} twist {:?}",
        s.filtered_wrench_in_tool,
        s.external_wrench_in_tool,
        rig.sim.truth().hand_on_part_in_base,
        s.commanded_twist_in_base
    );
    assert!(
        velocity.normalize().dot(&Vector3::y()) > 0.99,
        "moved along {velocity:?}"
    );
    assert!(
        (velocity.norm() - expected).abs() < 0.1 * expected,
        "speed {} m/s, S-curve {expected} m/s",
        velocity.norm()
    );
    assert!((p1 - start).y > 0.1);
    // Let go: the commanded twist decays within the acceleration and jerk limits the carried
    // load allows (at most the configured ones), then holds.
    let limits = s.motion_limits.linear;
    let configured = MotionLimits::from(&Thresholds::default()).linear;
    assert!(limits.accel_max <= configured.accel_max && limits.jerk_max <= configured.jerk_max);
    rig.sim.let_go();
    let t = Thresholds::default();
    let stop_bound_s =
        expected / limits.accel_max + limits.accel_max / limits.jerk_max + t.deadband_fade_s + 0.05;
    let cycles = rig.run_enabled(HOLDER, 1000, |s| s.commanded_twist_in_base.is_zero());
    assert!(
        (cycles as f64) * 0.004 <= stop_bound_s,
        "stopped after {cycles} cycles, bound {stop_bound_s} s"
    );
    let rest = rig.snapshot().commanded_joints_rad.unwrap();
    rig.run_enabled(HOLDER, 200, |_| false);
    assert_eq!(
        rig.snapshot().commanded_joints_rad.unwrap(),
        rest,
        "no drift after letting go"
    );
    assert!(matches!(rig.snapshot().mode, CellMode::HandGuiding { .. }));
}

fn a_push_above_fmax_stops_at_once_and_latches_until_re_armed(rig: &mut SimRig) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::Free,
        speed_scale: 1.0,
    })
    .unwrap();
    push(rig, Vector3::new(15.0, 0.0, 0.0), 10.0);
    rig.run_enabled(HOLDER, 250, |_| false);
    assert!(
        !rig.snapshot().commanded_twist_in_base.is_zero(),
        "moving before the spike"
    );
    push(rig, Vector3::new(45.0, 0.0, 0.0), 0.5);
    let cycles = rig.run_enabled(HOLDER, 50, |s| {
        matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    assert!(cycles <= 2, "stopped after {cycles} cycles");
    let s = rig.snapshot();
    assert!(
        matches!(
            s.mode,
            CellMode::ProtectiveStop {
                cause: StopCause::ForceLimit { .. }
            }
        ),
        "{:?}",
        s.mode
    );
    assert!(s.commanded_twist_in_base.is_zero());
    let held = s.commanded_joints_rad.unwrap();
    // The push ends; the stop stays latched, nothing moves, motion commands are refused.
    rig.run_enabled(HOLDER, 300, |_| false);
    let s = rig.snapshot();
    assert!(matches!(s.mode, CellMode::ProtectiveStop { .. }));
    assert_eq!(s.commanded_joints_rad.unwrap(), held);
    assert!(matches!(rig.cell_last_command(), Some(RobotCommand::JointTarget(q)) if q == held));
    let guide = CellCommand::StartGuiding {
        sub_mode: GuidingSubMode::Free,
        speed_scale: 1.0,
    };
    assert_eq!(
        rig.send(guide.clone()).unwrap_err().code,
        RefusalCode::StopLatched
    );
    assert_eq!(
        rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
            .unwrap_err()
            .code,
        RefusalCode::StopLatched
    );
    // Reset is re-arm only: Idle, no enabling, nothing resumes by itself.
    rig.send(CellCommand::ResetStop).unwrap();
    rig.run(100);
    let s = rig.snapshot();
    assert_eq!(s.mode, CellMode::Idle);
    assert!(!s.supervisor.enabling && s.commanded_twist_in_base.is_zero());
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(guide).unwrap();
}
