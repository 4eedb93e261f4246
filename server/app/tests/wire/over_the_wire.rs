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
