//! Fixture and payload calibration end to end on the simulated cell (HG-8): the planner's poses
//! are visited automatically under the enabling, settled, averaged and fitted off-thread; the
//! fits recover the simulated loads, and the verification at rest passes the gate.

use crate::control_support::{HOLDER, SimRig, calibrated_rig, declared, run_calibration};
use featherlift_cell::control::{CalibrationStage, CellCommand, CellMode, RefusalCode};
use featherlift_cell::sim::LoadSlot;

#[test]
fn fixture_and_payload_fits_recover_the_simulated_loads() {
    let rig = calibrated_rig("cabin_panel_100kg.toml", 0.8, 11);
    let s = rig.snapshot();
    let fixture = s.fixture_calibration.expect("fixture accepted");
    let payload = s.payload_calibration.expect("payload accepted");
    let truth_fixture = rig.config.fixture.as_ref().unwrap();
    let truth_payload = rig.config.payload.as_ref().unwrap();
    assert!(
        (fixture.mass_kg - truth_fixture.load.mass_kg).abs() < 0.2,
        "fixture {} kg",
        fixture.mass_kg
    );
    assert!(
        (payload.mass_kg - truth_payload.load.mass_kg).abs() < 0.3,
        "payload {} kg",
        payload.mass_kg
    );
    // Centres of mass in the tool frame (= sensor frame here): the load's own plus its mounting.
    let com_truth = |m: &featherlift_cell::sim::MountedLoad| {
        m.sensor_from_load * nalgebra::Point3::from(m.load.com_in_load_m)
    };
    assert!(
        (fixture.com_in_tool_m - com_truth(truth_fixture).coords).norm() < 0.005,
        "{:?}",
        fixture.com_in_tool_m
    );
    assert!(
        (payload.com_in_tool_m - com_truth(truth_payload).coords).norm() < 0.003,
        "{:?}",
        payload.com_in_tool_m
    );
    assert!(fixture.valid && payload.valid && fixture.r >= 0.95);
    let residual = s.residual_at_rest_in_tool.expect("verified at rest");
    assert!(
        residual.force.norm() < 10.0 && residual.torque.norm() < 2.0,
        "{residual:?}"
    );
    assert!(s.supervisor.calibration_valid);
    assert_eq!(s.mode, CellMode::Idle);
}

#[test]
fn guiding_is_refused_until_the_mounted_loads_are_calibrated_and_verified() {
    let mut rig = SimRig::new(Some("onboard_unit_46kg.toml"), 0.05, false, 3);
    rig.sim.unmount(LoadSlot::Payload);
    rig.run(5);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .unwrap();
    let guide = CellCommand::StartGuiding {
        sub_mode: featherlift_cell::control::GuidingSubMode::Free,
        speed_scale: 1.0,
    };
    assert_eq!(
        rig.send(guide.clone()).unwrap_err().code,
        RefusalCode::CalibrationInvalid
    );
    run_calibration(&mut rig, CalibrationStage::Fixture, 3);
    rig.send(CellCommand::AcceptCalibration).unwrap();
    // Accepted but not verified at rest.
    assert_eq!(
        rig.send(guide.clone()).unwrap_err().code,
        RefusalCode::ResidualTooHigh
    );
    rig.send(CellCommand::StartVerification).unwrap();
    rig.run_enabled(HOLDER, 2_000, |s| s.residual_at_rest_in_tool.is_some());
    rig.send(guide.clone())
        .expect("guiding with the fixture calibrated and verified");
    rig.send(CellCommand::StopGuiding).unwrap();
    // Other loads declared: the calibration no longer belongs to them.
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 9),
        payload: None,
    })
    .unwrap();
    assert_eq!(
        rig.send(guide).unwrap_err().code,
        RefusalCode::CalibrationInvalid
    );
}
