//! The operator's steps over the wire: calibrate a stage on the planner's poses under the
//! enabling, accept it, verify at rest, start guiding, push with the virtual hand.
//!
//! The same steps as the in-process `control_support` helpers, but on a [`WireRig`]: the cell
//! thread runs by itself in real time and the test thread waits on snapshots.

use super::WireRig;
use super::control_support::{self, HOLDER, declared};
use featherlift_cell::control::{
    CalibrationPhase, CalibrationStage, CalibrationSummary, CellCommand, CellMode, GuidingSubMode,
};
use featherlift_cell::sim::{HandAction, LoadSlot};
use featherlift_core::JointPositions;
use nalgebra::Vector3;
use std::time::Duration;

/// The planner's `n` poses from where the arm is now, then back to the start.
pub fn planned_poses(rig: &WireRig, n: usize) -> Vec<JointPositions> {
    control_support::poses_from(
        &rig.config,
        rig.snapshot().joints_rad.expect("connected"),
        n,
    )
}

/// Runs one stage on `n` planner poses under the enabling; returns the pending fit.
pub fn calibrate_stage(rig: &WireRig, stage: CalibrationStage, n: usize) -> CalibrationSummary {
    let poses = planned_poses(rig, n);
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    // Right after a load was mounted the arm may not be at rest yet: the cell refuses the start
    // with a reason; the operator tries again a moment later.
    let mut attempts = 0;
    while let Err(refusal) = rig.send(CellCommand::StartCalibration {
        stage,
        poses: poses.clone(),
    }) {
        attempts += 1;
        eprintln!("{stage:?} stage refused ({attempts}): {refusal:?}");
        assert!(attempts < 10, "calibration does not start: {refusal:?}");
        rig.wait_enabled(Duration::from_millis(100), |_| false);
    }
    let started = rig.now();
    // The snapshot of the cycle that took the command is published after the answer.
    rig.wait_until(Duration::from_millis(100), |s| {
        matches!(s.mode, CellMode::Calibrating { .. })
    });
    rig.wait_enabled(Duration::from_secs(60), |s| {
        s.pending_calibration.is_some()
            || matches!(s.mode, CellMode::Idle | CellMode::ProtectiveStop { .. })
    });
    let s = rig.snapshot();
    assert!(
        matches!(
            s.mode,
            CellMode::Calibrating {
                phase: CalibrationPhase::AwaitingDecision,
                ..
            }
        ),
        "after {:?}: {:?}, stop {:?}, failure {:?}, supervisor {:?}, twist {:?}, progress {:?}, longest emulator cycle {:?}, slowest plant step {:?}, now {}",
        (rig.now() - started),
        s.mode,
        s.last_stop,
        s.calibration_failure,
        s.supervisor,
        s.commanded_twist_in_base,
        s.calibration_progress,
        rig.longest_cycle(),
        rig.slowest_step(),
        (rig.now() - rig.started).as_secs_f64()
    );
    eprintln!("{stage:?} stage on {n} poses: {:?}", (rig.now() - started));
    s.pending_calibration.expect("a pending fit")
}

/// Accepts the pending fit.
pub fn accept(rig: &WireRig) {
    rig.send(CellCommand::AcceptCalibration).expect("accept");
}

/// Checks the accepted calibration at rest until the residual is known.
pub fn verify(rig: &WireRig) {
    assert!(try_verify(rig), "verification: {:?}", rig.snapshot().mode);
}

/// As [`verify`]; false when the verification did not pass (or a stop latched meanwhile).
pub fn try_verify(rig: &WireRig) -> bool {
    if rig.send(CellCommand::StartVerification).is_err() {
        return false;
    }
    rig.wait_until(Duration::from_millis(100), |s| {
        s.mode == CellMode::Verifying
    });
    let done = rig.wait_enabled(Duration::from_secs(10), |s| {
        (s.residual_at_rest_in_tool.is_some() && s.mode == CellMode::Idle) || !s.supervisor.no_latch
    });
    done && rig.snapshot().supervisor.calibration_valid
}

/// The fixture alone on the arm (the payload taken off if configured), calibrated on the fewest
/// poses the planner allows (3), accepted and verified: ready for guiding the fixture.
pub fn calibrated_fixture(rig: &WireRig) -> CalibrationSummary {
    rig.sim.unmount(LoadSlot::Payload);
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: None,
    })
    .expect("loads");
    let fit = calibrate_stage(rig, CalibrationStage::Fixture, 3);
    accept(rig);
    verify(rig);
    fit
}

/// Starts guiding under the enabling.
pub fn start_guiding(rig: &WireRig, sub_mode: GuidingSubMode) {
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .expect("enable");
    rig.send(CellCommand::StartGuiding {
        sub_mode,
        speed_scale: 1.0,
    })
    .expect("guiding starts");
}

/// Where the hand acts: the tool origin (sensor origin) on the load the hand holds.
fn hand_point_in_load(rig: &WireRig) -> Vector3<f64> {
    let [fixture, payload] = rig.sim.loads();
    let load = payload.or(fixture).expect("a load on the arm");
    load.sensor_from_load.inverse().translation.vector
}

/// The virtual hand pushes with `force_in_base_n` for `seconds`.
pub fn push(rig: &WireRig, force_in_base_n: Vector3<f64>, seconds: f64) {
    let action = HandAction::Wrench {
        point_in_load_m: hand_point_in_load(rig),
        force_in_base_n,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(action, Some(Duration::from_secs_f64(seconds)))
        .expect("hand");
}

/// Pushes and waits until the commanded speed reached `speed_m_per_s` (the push's S-curve
/// value, less 5 %), plus 200 ms, under the enabling; true when guiding at that speed then.
pub fn push_until_at_speed(
    rig: &WireRig,
    force_in_base_n: Vector3<f64>,
    speed_m_per_s: f64,
) -> bool {
    push(rig, force_in_base_n, 30.0);
    rig.wait_enabled(Duration::from_secs(3), |s| {
        s.commanded_twist_in_base.linear.norm() >= 0.95 * speed_m_per_s || !s.supervisor.no_latch
    });
    rig.wait_enabled(Duration::from_millis(200), |_| false);
    let s = rig.snapshot();
    matches!(s.mode, CellMode::HandGuiding { .. })
        && s.commanded_twist_in_base.linear.norm() >= 0.9 * speed_m_per_s
}

/// Declares the rotational inertia of the loads on the arm (from their specs), so that the
/// inertial wrench of accelerating them is compensated (as the in-process guiding tests do).
pub fn declare_inertia(rig: &WireRig) {
    use featherlift_core::inertial::RigidBodyInertia;
    let mut total = RigidBodyInertia::none();
    for m in rig.sim.loads().into_iter().flatten() {
        let rotation = m.sensor_from_load.rotation.to_rotation_matrix();
        total = total.combined(&RigidBodyInertia {
            mass_kg: m.load.mass_kg,
            com_in_sensor: (m.sensor_from_load * nalgebra::Point3::from(m.load.com_in_load_m))
                .coords,
            inertia_at_com_in_sensor: rotation.matrix()
                * m.load.inertia_about_com_kg_m2
                * rotation.matrix().transpose(),
        });
    }
    rig.send(CellCommand::SetLoadInertia {
        inertia_at_com_in_sensor: total.inertia_at_com_in_sensor,
    })
    .expect("inertia");
}
