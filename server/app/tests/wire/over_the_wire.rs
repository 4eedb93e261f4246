//! The server's simulated cell behind the protocol emulators (`[sim] over_the_wire = true`):
//! the cell thread talks KUKA RSI and ATI Net F/T over loopback UDP to the emulators, the
//! simulation behind them still answers the technician's acts (`SimControl`), and the state the
//! server shows comes from the real drivers.

use crate::common::operator::{Api, mode, wait_for};
use featherlift_cell::sim::LoadSlot;
use std::time::{Duration, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cell_runs_over_the_wire_and_the_simulation_answers_the_technician() {
    let (running, _dir) = crate::common::start(
        "over-the-wire",
        // The product's thresholds: nothing here is loosened.
        &[("FEATHERLIFT_SIM_OVER_THE_WIRE", "true")],
    )
    .await;
    assert!(running.state.cell.emulators.is_some(), "no emulators");
    let op = Api::login(&running.url(), "operator", "operator-demo").await;
    let first = wait_for(&op, "the cell idle", Duration::from_secs(5), |s| {
        mode(s) == "idle"
    })
    .await;
    let later = wait_for(&op, "robot states", Duration::from_secs(5), |s| {
        s["robot_sequence"].as_u64() > first["robot_sequence"].as_u64()
    })
    .await;
    // Net F/T counts over RDT: the raw reading carries the fixture's and payload's weight.
    let raw_n = &later["raw_wrench_in_sensor"]["force_n"];
    let norm = (0..3)
        .map(|i| raw_n[i].as_f64().unwrap().powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(norm > 100.0, "raw force {raw_n}");
    // The technician takes the payload off: the simulation behind the emulators shows it.
    let sim = running
        .state
        .cell
        .sim
        .clone()
        .expect("a simulation control");
    assert!(sim.truth().payload_on_arm);
    sim.unmount(LoadSlot::Payload);
    let start = Instant::now();
    while sim.truth().payload_on_arm {
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "the payload was not taken off: the simulation does not step ({:?})",
            op.state().await["robot_sequence"]
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    running.shutdown().await;
}

/// A server on the simulated cell behind the emulators (plus `extra` overrides), an operator
/// signed in holding the lease, and the enabling pressed and held.
async fn armed_over_the_wire(
    name: &str,
    extra: &[(&str, &str)],
) -> (
    featherlift::Running,
    crate::common::TestDir,
    Api,
    crate::common::operator::Heartbeat,
) {
    let mut overrides = extra.to_vec();
    overrides.push(("FEATHERLIFT_SIM_OVER_THE_WIRE", "true"));
    let (running, dir) = crate::common::start(name, &overrides).await;
    let mut op = Api::login(&running.url(), "operator", "operator-demo").await;
    op.acquire_lease().await;
    let heartbeat = crate::common::operator::Heartbeat::start(&op);
    // As a client does: the enabling held and the devices' data fresh (the first robot state
    // and F/T samples over the wire) before the first command.
    wait_for(
        &op,
        "the enabling and fresh data",
        Duration::from_secs(5),
        |s| {
            let flags = &s["supervisor"];
            flags["enabling"] == true
                && flags["robot_fresh"] == true
                && flags["sensor_fresh"] == true
        },
    )
    .await;
    (running, dir, op, heartbeat)
}

/// A contact during a calibration stage over the wire: the fixture stage under way (the real
/// drivers and the emulators, the product's thresholds and the collision monitor as shipped),
/// the fixture runs into 120 N sideways, and the cell latches `calibration_collision`. Counted
/// from the cell's cycle just before the contact was requested, the latch comes within 5 cycles:
/// 3 beyond the limit, at most 1 for the simulation to apply the request at its next step and
/// at most 1 for the sample to cross the wire. The count holds only if the test thread asked
/// for the contact within one cycle of reading that cycle: when the cell's counter moved on by
/// more around the request, the host stalled the test there (independent evidence, not the
/// latch's own count), and the run is repeated, at most twice, saying so.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_collision_during_a_calibration_stage_latches_over_the_wire() {
    for attempt in 1..=3 {
        match collision_during_calibration().await {
            Ok(cycles) => {
                assert!(
                    cycles <= 5,
                    "latched {cycles} cycles after the contact was requested"
                );
                return;
            }
            Err(stalled) => eprintln!(
                "attempt {attempt}: the host stalled the test while it asked for the contact \
                 (the cell's cycle moved on by {stalled} around the request); repeated"
            ),
        }
    }
    panic!("the host stalled the request in 3 attempts");
}

/// One run: the cycles from the request to the latch, or (Err) how far the cell's cycle moved
/// on while the test asked for the contact, when more than one.
async fn collision_during_calibration() -> Result<u64, u64> {
    use crate::common::operator::{GUIDING_CELL, start_fixture_calibration};
    use featherlift_cell::control::{CellMode, StopCause};
    use featherlift_cell::sim::HandAction;
    use nalgebra::Vector3;
    let (running, _dir, op, heartbeat) =
        armed_over_the_wire("wire-calibration-collision", GUIDING_CELL).await;
    start_fixture_calibration(&op).await;
    let handle = running.state.cell.handle.clone();
    let sim = running
        .state
        .cell
        .sim
        .clone()
        .expect("a simulation control");
    let start = Instant::now();
    loop {
        let s = handle.snapshot();
        let twist = &s.commanded_twist_in_base;
        if twist.angular.norm() >= 0.02 || twist.linear.norm() >= 0.01 {
            assert!(
                matches!(s.mode, CellMode::Calibrating { .. }),
                "{:?}",
                s.mode
            );
            break;
        }
        assert!(
            !matches!(s.mode, CellMode::ProtectiveStop { .. })
                && start.elapsed() < Duration::from_secs(20),
            "the stage never got under way: mode {:?}, last exit {:?}, heartbeat answers {:?}",
            s.mode,
            s.last_exit,
            heartbeat
                .answers()
                .iter()
                .filter(|a| a.0 != 200)
                .collect::<Vec<_>>()
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let contact = HandAction::Wrench {
        point_in_load_m: Vector3::new(0.3, 0.0, 0.06),
        force_in_base_n: Vector3::new(120.0, 0.0, 0.0),
        torque_in_base_n_m: Vector3::zeros(),
    };
    let before = handle.snapshot().counters.cycles;
    sim.set_hand(contact, None).unwrap();
    let after = handle.snapshot().counters.cycles;
    let start = Instant::now();
    let exit = loop {
        let s = handle.snapshot();
        if let CellMode::ProtectiveStop { cause } = s.mode {
            let exit = s.last_exit.expect("the stage's exit");
            let StopCause::CalibrationCollision {
                deviation_n,
                limit_n,
            } = cause
            else {
                panic!("latched {cause:?}, not calibration_collision");
            };
            eprintln!(
                "latched {} cycles after the contact was requested: deviation {deviation_n:.1} N, limit {limit_n:.1} N",
                exit.at_cycle - before
            );
            break exit;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no stop within 5 s of a 120 N contact: {:?}",
            s.calibration_progress
        );
        tokio::time::sleep(Duration::from_millis(1)).await;
    };
    heartbeat.stop().await;
    running.shutdown().await;
    if after - before > 1 {
        return Err(after - before);
    }
    Ok(exit.at_cycle - before)
}

/// A wrong declaration over the wire: the 100 kg panel is clamped on, the operator declares the
/// fixture alone and starts the fixture stage; the cell refuses with `load_mismatch` naming
/// both masses, and the arm does not move.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wrong_declaration_is_refused_over_the_wire_before_anything_moves() {
    use crate::common::operator::tool_mm;
    use serde_json::json;
    let (running, _dir, op, heartbeat) = armed_over_the_wire("wire-load-mismatch", &[]).await;
    wait_for(&op, "standstill", Duration::from_secs(5), |s| {
        s["supervisor"]["standstill"] == true
    })
    .await;
    let sim = running
        .state
        .cell
        .sim
        .clone()
        .expect("a simulation control");
    assert!(sim.truth().payload_on_arm, "the panel is not clamped on");
    let loads = op.get("/api/loads").await;
    let fixture = loads["loads"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["kind"] == "fixture")
        .unwrap()["id"]
        .clone();
    let (status, body) = op
        .send(
            reqwest::Method::PUT,
            "/api/loads/mounted",
            Some(json!({"fixture": fixture, "payload": null})),
        )
        .await;
    assert_eq!(status, 200, "declare the fixture alone: {body}");
    let before = tool_mm(&op.state().await);
    let (status, body) = op
        .post(
            "/api/calibration/start",
            Some(json!({"stage": "fixture", "pose_count": 4})),
        )
        .await;
    assert_eq!(body["error"]["code"], "load_mismatch", "{status}: {body}");
    let message = body["error"]["message"].as_str().unwrap_or_default();
    assert!(
        message.contains("kg"),
        "the refusal names no masses: {message}"
    );
    tokio::time::sleep(Duration::from_millis(500)).await;
    let after = op.state().await;
    let moved = (0..3)
        .map(|i| (tool_mm(&after)[i] - before[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(moved < 0.05, "the arm moved {moved} mm after the refusal");
    assert_eq!(mode(&after), "idle", "{after}");
    heartbeat.stop().await;
    running.shutdown().await;
}

/// The calibration wizard's order (take the part off, fixture stage, accept, clamp the part on
/// at the park pose, payload stage) with the cell behind the emulators and the real drivers, in
/// lockstep, at the product's thresholds.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_wizard_order_runs_over_the_wire_from_the_park_pose() {
    crate::common::wizard::wizard_order(
        "collision-wizard-wire",
        &[
            ("FEATHERLIFT_SIM_OVER_THE_WIRE", "true"),
            ("FEATHERLIFT_SIM_LOCKSTEP", "true"),
            ("FEATHERLIFT_CELL_AUTOMATIC_SPEED_SCALE", "1.0"),
        ],
    )
    .await;
}
