//! A held robot cycle (an RSI reply after the controller's deadline: HOLDON keeps the last
//! target) while a heavy load moves: what the simulated arm does, against its servo model, and
//! what the cell must make of it.
//!
//! - the simulation: a command delayed with `SimControl::delay_next_commands` is dropped and
//!   counted in the next state's late-reply count; the axes keep the last target, so their speed
//!   decays with the servo's first-order lag (`e^(-T/tau)` after one cycle);
//! - the cell: the 100 kg panel pressed gently onto the pins (as in `control_sim_unload`), one
//!   reply late while it moves down at 3 mm/s; the jolt of the 118 kg load (`m v / tau`) is not a
//!   push and must not latch Fmax (with no feed-forward of the held cycle it reads as 37 N).
//!   The cell reads from the next state's late-reply count that the robot held, steps on from
//!   the held target, and feeds the executed reference forward through the servo model
//!   (`control::holdon`: from the commanded twist, never fitted to the measured wrench); it reads
//!   no more than before it (printed: `-- --nocapture`). A collision during that cycle shows in
//!   full (`control_sim_transient_push`).

use crate::control_support::{HOLDER, SimRig, calibrate, declare_inertia, tool_origin_in_payload};
use featherlift_cell::control::CellMode;
use featherlift_cell::driver::{RobotCommand, RobotLink};
use featherlift_cell::sim::{HandAction, SimCell, SimConfig};
use nalgebra::Vector3;
use std::time::Duration;

#[test]
fn a_late_command_is_dropped_counted_and_the_axes_coast_down_with_the_servo_lag() {
    let config = SimConfig::new(crate::control_support::kr300(), None, None, 0.6);
    let (cycle_s, lag_s) = (config.cycle.as_secs_f64(), config.servo.ramp_lag_s());
    let mut parts = SimCell::new(config, 5).unwrap();
    // rad/s on A1, reached at 0.01 rad/s²: slow enough that the held cycle's deceleration (v/τ,
    // 0.8 rad/s²) stays within the axis's acceleration limit (1.6), which would otherwise cap it
    // (at 0.2 rad/s the axis slows by only 3 % in the held cycle).
    let speed = 0.01;
    let mut state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
    let mut target = state.joints_rad;
    for k in 0..500 {
        target[0] += speed * (f64::from(k) / 250.0).min(1.0) * cycle_s;
        parts
            .link
            .send_command(&RobotCommand::JointTarget(target))
            .unwrap();
        state = parts.link.wait_state(Duration::from_millis(10)).unwrap();
    }
    let before = parts.control.truth();
    assert!((before.joint_velocities_rad_per_s[0] - speed).abs() < 1e-6);
    parts.control.delay_next_commands(1);
    let late_before = state.late_reply_count.unwrap();
    target[0] += speed * cycle_s;
    parts
        .link
        .send_command(&RobotCommand::JointTarget(target))
        .unwrap();
    let held = parts.link.wait_state(Duration::from_millis(10)).unwrap();
    assert_eq!(held.late_reply_count, Some(late_before + 1));
    let truth = parts.control.truth();
    assert_eq!(truth.target_joints_rad, before.target_joints_rad);
    // The reference stood still for a cycle: the speed decays as e^(-T/tau) (0.7165 for 4 ms
    // and 12 ms; the 7 kHz steps discretise it by well under 1 %).
    let ratio = truth.joint_velocities_rad_per_s[0] / speed;
    let expected = (-cycle_s / lag_s).exp();
    assert!(
        (ratio - expected).abs() < 0.01,
        "speed ratio {ratio}, servo model {expected}"
    );
}

#[test]
fn a_late_reply_while_pressing_the_panel_onto_the_pins_is_no_push() {
    let mut sim = SimRig::new(Some("cabin_panel_100kg.toml"), 0.03, false, 21).config;
    for pin in &mut sim.structure.as_mut().unwrap().pins {
        pin.radius_m -= 1.5e-3;
    }
    let rig = SimRig::from_sim(sim, 21, crate::control_support::fast_settings);
    // Calibrated with the structure out of the way (the poses would hit it 3 cm below).
    rig.sim.set_structure_present(false).unwrap();
    let mut rig = calibrate(rig);
    rig.sim.set_structure_present(true).unwrap();
    declare_inertia(&mut rig);
    crate::control_support::start_insertion_down(&mut rig);
    let gentle = HandAction::Wrench {
        point_in_load_m: tool_origin_in_payload(&rig),
        force_in_base_n: -Vector3::z() * 12.5,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(gentle, Some(Duration::from_secs(60)))
        .unwrap();
    let sim = rig.sim.clone();
    let mut delayed_at = None;
    // The external force the cell reads over the 40 cycles before and after the late reply.
    let (mut before_n, mut after_n, mut since) = (0.0_f64, 0.0_f64, 0);
    let cycles = rig.run_enabled(HOLDER, 10_000, |s| {
        let force_n = s.external_wrench_in_tool.map_or(0.0, |w| w.force.norm());
        if delayed_at.is_none() && s.commanded_twist_in_base.linear.z < -3e-3 {
            delayed_at = Some(s.commanded_twist_in_base.linear.z);
            sim.delay_next_commands(1);
        }
        match delayed_at {
            None => before_n = before_n.max(force_n),
            Some(_) if since < 40 => {
                since += 1;
                after_n = after_n.max(force_n);
            }
            Some(_) => {}
        }
        sim.truth().pins_engaged || matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    let s = rig.snapshot();
    assert!(delayed_at.is_some(), "never moved down at 3 mm/s");
    eprintln!(
        "a reply late at {:.2} mm/s: peak external force {before_n:.1} N before, {after_n:.1} N \
         in the 40 cycles after (hand 12.5 N); {} cycles with a held cycle's feed-forward, {} \
         target rebases",
        -delayed_at.unwrap() * 1e3,
        s.counters.held_cycle_feedforward_cycles,
        s.counters.late_reply_rebases
    );
    assert!(
        s.counters.held_cycle_feedforward_cycles > 0,
        "the held cycle was never fed forward"
    );
    assert!(
        after_n < before_n + 3.0,
        "the jolt shows: {after_n:.1} N after, {before_n:.1} N before"
    );
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }) && sim.truth().pins_engaged,
        "after {cycles} cycles (a reply late at {delayed_at:?} m/s): {:?}, contact {:?}",
        s.mode,
        sim.truth().contact_on_part_in_base
    );
}
