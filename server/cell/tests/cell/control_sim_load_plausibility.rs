//! Load plausibility on the simulated cell: a wrong declaration is refused with `load_mismatch`
//! before anything moves (with and without a calibrated sensor zero), and a collision during a
//! calibration stage latches `CalibrationCollision` within 3 cycles.

use crate::control_support::{HOLDER, SimRig, declared, planned_poses, run_calibration};
use featherlift_cell::control::{CalibrationStage, CellCommand, CellMode, RefusalCode, StopCause};
use featherlift_cell::sim::{HandAction, LoadSlot};
use nalgebra::Vector3;

/// Starts a stage on the planner's poses; the answer and the joints before and 50 cycles after.
fn try_stage(
    rig: &mut SimRig,
    stage: CalibrationStage,
) -> Result<(), featherlift_cell::control::Refusal> {
    let poses = planned_poses(rig, 4);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    rig.send(CellCommand::StartCalibration { stage, poses })
        .map(|_| ())
}

fn assert_still_for_50_cycles(rig: &mut SimRig) {
    let before = rig.sim.truth().joints_rad;
    rig.run_enabled(HOLDER, 50, |_| false);
    let after = rig.sim.truth().joints_rad;
    let moved = (0..6)
        .map(|i| (after[i] - before[i]).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-9, "the arm moved {moved} rad");
    assert_eq!(rig.snapshot().mode, CellMode::Idle);
}

fn mismatch_masses(message: &str) -> (f64, f64) {
    // "the sensor weighs M kg at rest but the declared loads weigh D kg ..."
    let number_before = |tail: &str| -> f64 {
        let head = &message[..message.find(tail).expect(tail)];
        head.rsplit(' ').next().unwrap().parse().unwrap()
    };
    (
        number_before(" kg at rest"),
        number_before(" kg (tolerance"),
    )
}

#[test]
fn a_clamped_panel_declared_as_no_part_is_refused_before_anything_moves() {
    // The panel is on the fixture; the operator declares the fixture alone and starts the
    // fixture stage on a sensor no calibration has zeroed yet.
    let mut rig = SimRig::new(Some("cabin_panel_100kg.toml"), 0.8, false, 21);
    rig.run(5);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .expect("loads");
    rig.run(5);
    let refusal = try_stage(&mut rig, CalibrationStage::Fixture).unwrap_err();
    assert_eq!(
        refusal.code,
        RefusalCode::LoadMismatch,
        "{}",
        refusal.message
    );
    let (measured_kg, declared_kg) = mismatch_masses(&refusal.message);
    assert!((declared_kg - 18.0).abs() < 0.05, "{}", refusal.message);
    assert!((measured_kg - 118.0).abs() < 4.0, "{}", refusal.message);
    assert_still_for_50_cycles(&mut rig);
}

#[test]
fn a_declared_panel_that_is_not_on_the_fixture_is_refused_against_the_calibrated_zero() {
    let mut rig = SimRig::new(Some("cabin_panel_100kg.toml"), 0.8, false, 22);
    rig.sim.unmount(LoadSlot::Payload);
    rig.run(5);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .expect("loads");
    run_calibration(&mut rig, CalibrationStage::Fixture, 4);
    rig.send(CellCommand::AcceptCalibration).expect("accept");
    // The panel is declared but was never clamped on.
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: declared(&rig.config.payload, 2),
    })
    .expect("loads");
    rig.run(5);
    let refusal = try_stage(&mut rig, CalibrationStage::Payload).unwrap_err();
    assert_eq!(
        refusal.code,
        RefusalCode::LoadMismatch,
        "{}",
        refusal.message
    );
    let (measured_kg, declared_kg) = mismatch_masses(&refusal.message);
    assert!((declared_kg - 118.0).abs() < 0.05, "{}", refusal.message);
    // Against the fitted zero the fixture weighs what it is, well inside 0.5 kg.
    assert!((measured_kg - 18.0).abs() < 0.5, "{}", refusal.message);
    assert_still_for_50_cycles(&mut rig);
    // Declared right, the same stage starts.
    rig.sim
        .mount(LoadSlot::Payload, rig.config.payload.clone().unwrap());
    rig.run(5);
    rig.send(CellCommand::StartCalibration {
        stage: CalibrationStage::Payload,
        poses: planned_poses(&rig, 4),
    })
    .expect("a right declaration starts the stage");
}

#[test]
fn a_collision_during_a_calibration_stage_latches_within_3_cycles() {
    let mut rig = SimRig::with_rate(None, 0.8, false, 23, 2000.0);
    rig = SimRig::from_sim(rig.config.clone(), 23, |c| {
        crate::control_support::fast_settings(c);
        c.supervision.calibration_collision_monitor = true;
    });
    rig.run(5);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .expect("loads");
    try_stage(&mut rig, CalibrationStage::Fixture).expect("stage starts");
    // Under way to the first pose, the fixture runs into something: 120 N sideways.
    let moving = rig.run_enabled(HOLDER, 400, |s| {
        s.commanded_twist_in_base.linear.norm() > 0.01
            || s.commanded_twist_in_base.angular.norm() > 0.02
    });
    assert!(moving < 400, "the stage never got under way");
    assert!(matches!(rig.snapshot().mode, CellMode::Calibrating { .. }));
    let contact = HandAction::Wrench {
        point_in_load_m: Vector3::new(0.3, 0.0, 0.06),
        force_in_base_n: Vector3::new(120.0, 0.0, 0.0),
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim.set_hand(contact, None).unwrap();
    let mut since_contact = None;
    for cycle in 0..50 {
        rig.run_enabled(HOLDER, 1, |_| false);
        if since_contact.is_none() && rig.sim.truth().hand_on_part_in_base.force.norm() > 0.0 {
            since_contact = Some(cycle);
        }
        if let CellMode::ProtectiveStop { cause } = rig.snapshot().mode {
            let first = since_contact.expect("latched before the contact");
            assert!(
                cycle - first < 3,
                "latched {} cycles after the contact",
                cycle - first + 1
            );
            let StopCause::CalibrationCollision {
                deviation_n,
                limit_n,
            } = cause
            else {
                panic!("latched {cause:?}");
            };
            assert!(
                deviation_n > limit_n && limit_n < 120.0,
                "{deviation_n} / {limit_n}"
            );
            return;
        }
    }
    panic!("no stop within 50 cycles of a 120 N contact");
}

#[test]
fn a_declared_mass_that_is_not_finite_or_positive_is_refused_and_changes_nothing() {
    let mut rig = SimRig::new(None, 0.8, false, 24);
    rig.run(5);
    for mass_kg in [f64::NAN, 0.0, -1.0, 1001.0] {
        let refusal = rig
            .send(CellCommand::SetLoads {
                fixture: Some(featherlift_cell::control::DeclaredLoad { id: 1, mass_kg }),
                payload: None,
            })
            .unwrap_err();
        assert_eq!(refusal.code, RefusalCode::InvalidArgument);
        assert!(
            refusal.message.contains("fixture mass"),
            "{}",
            refusal.message
        );
    }
    assert_eq!(rig.snapshot().mounted_loads.fixture, None);
}
