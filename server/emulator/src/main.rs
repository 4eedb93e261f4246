//! `featherlift-emulator`: plays the KUKA controller (RSI) and the ATI Net F/T box on loopback.
//! `featherlift-emulator --help` lists every flag (addresses, plant, real-time priority and the
//! fault knobs of both devices); the command line is in [`cli`].

mod cli;

use anyhow::{Context, Result};
use clap::Parser;
use cli::Plant;
use featherlift_cell::control::thread::RealtimeSetup;
use featherlift_core::Wrench;
use featherlift_emulator::kuka::RobotPlant;
use featherlift_emulator::kuka::{KukaEmulator, ServoPlant};
use featherlift_emulator::netft::{ConstantWrench, NetFtEmulator, WrenchSource};
use featherlift_emulator::realtime::{RealtimeOnce, RealtimePlant, RealtimeSource};
use std::time::Duration;

const HOME_DEG: [f64; 6] = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];

type Backends = (
    Box<dyn RobotPlant>,
    Box<dyn WrenchSource>,
    Option<featherlift_cell::sim::SimControl>,
);

/// The simulated cell if a robot description is given and present, else the plain backends.
fn backends(plant: &Plant) -> Result<Backends> {
    let plain = || -> Backends {
        (
            Box::new(ServoPlant::new(HOME_DEG, 0.008)),
            Box::new(ConstantWrench(Wrench::ZERO)),
            None,
        )
    };
    let Some(path) = plant.robot_model.as_deref() else {
        return Ok(plain());
    };
    if !std::path::Path::new(path).exists() {
        println!("no robot description at {path}: ideal servo and unloaded sensor instead");
        return Ok(plain());
    }
    use featherlift_cell::sim::{SimConfig, load_load_spec, load_robot_model};
    let robot = load_robot_model(path).with_context(|| format!("robot description {path}"))?;
    let load = |p: &Option<String>| -> Result<_> {
        p.as_deref()
            .map(|p| load_load_spec(p).with_context(|| format!("load {p}")))
            .transpose()
    };
    let config = SimConfig::new(robot, load(&plant.fixture)?, load(&plant.payload)?, 0.05);
    let (robot, wrench, control) = featherlift_emulator::sim::sim_backends(config, 1)?;
    println!(
        "simulated cell: {path}, fixture {:?}, payload {:?}",
        plant.fixture, plant.payload
    );
    Ok((Box::new(robot), Box::new(wrench), Some(control)))
}

/// Prints what a device thread's real-time set-up achieved.
fn print_realtime(device: &'static str, setup: &RealtimeSetup) {
    match setup.fifo_priority {
        Some(p) => println!("{device}: device thread on SCHED_FIFO {p}"),
        None => println!(
            "{device}: device thread on normal scheduling ({})",
            setup.warnings.join("; ")
        ),
    }
}

fn main() -> Result<()> {
    let (kuka, netft, plant) = cli::Cli::parse().devices()?;
    let (robot_plant, wrench_source, _control) = backends(&plant)?;
    let priority = plant.realtime_priority;
    let robot_plant = Box::new(RealtimePlant::new(
        robot_plant,
        RealtimeOnce::new(priority, "kuka", print_realtime),
    ));
    let wrench_source = Box::new(RealtimeSource::new(
        wrench_source,
        RealtimeOnce::new(priority, "netft", print_realtime),
    ));
    let sensor = match netft {
        Some(config) => {
            let box_ = NetFtEmulator::spawn(config, wrench_source)
                .context("starting the Net F/T emulator")?;
            println!(
                "netft: RDT on udp {}, READCALINFO on tcp {:?}, netftapi2.xml on http {:?}",
                box_.rdt_addr(),
                box_.tcp_addr(),
                box_.http_addr()
            );
            Some(box_)
        }
        None => None,
    };
    let Some(config) = kuka else {
        println!(
            "kuka: off (give --rsi-target or a [kuka] table); serving the sensor until killed"
        );
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    };
    let target = config.target;
    let robot = KukaEmulator::spawn(config, robot_plant).context("starting the KUKA emulator")?;
    println!(
        "kuka: sending <Rob> from udp {} to {target}",
        robot.local_addr()
    );
    loop {
        if let Some(outcome) = robot.wait(Duration::from_secs(5)) {
            let stats = robot.stats();
            println!(
                "kuka: session ended: {outcome:?}; {} cycles, {} late",
                stats.cycles, stats.late
            );
            drop(sensor);
            return Ok(());
        }
        let s = robot.stats();
        println!(
            "kuka: {} cycles, {} on time, {} late",
            s.cycles, s.replies_on_time, s.late
        );
    }
}
