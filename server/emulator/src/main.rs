//! `featherlift-emulator`: plays the KUKA controller (RSI) and the ATI Net F/T box on loopback.
//!
//! ```text
//! featherlift-emulator [--config emulator.toml] [--rsi-target 127.0.0.1:59152] [--cycle-ms 4]
//!                      [--netft-rdt 127.0.0.1:49152] [--netft-tcp 127.0.0.1:49151]
//!                      [--netft-http 127.0.0.1:8080] [--no-kuka] [--no-netft]
//!                      [--robot-model config/robots/kr300_r2500_ultra.toml]
//!                      [--fixture config/loads/fixture_frame.toml] [--payload PATH] [--plain]
//!                      [--realtime-priority 1..99]
//! ```
//! The TOML file has optional `[kuka]` (a `KukaEmulatorConfig`, `target` required) and `[netft]`
//! (a `NetFtEmulatorConfig`) tables; flags override it. Behind both devices runs the simulated
//! cell (`featherlift_cell::sim`) of the robot description, with the fixture and payload given;
//! `--plain` (or a missing description) uses an ideal servo at the KUKA home
//! `{A1 0, A2 -90, A3 90, A4 0, A5 90, A6 0}` and a sensor with no load instead.
//! `--realtime-priority` puts both device threads on SCHED_FIFO (needs CAP_SYS_NICE; where it is
//! refused they say so and stay on normal scheduling), as the real devices are real-time hardware.
//! Runs until the RSI session breaks off or Ctrl-C.

use anyhow::{Context, Result, bail};
use featherlift_cell::control::thread::RealtimeSetup;
use featherlift_core::Wrench;
use featherlift_emulator::kuka::RobotPlant;
use featherlift_emulator::kuka::{KukaEmulator, KukaEmulatorConfig, ServoPlant};
use featherlift_emulator::netft::{
    ConstantWrench, NetFtEmulator, NetFtEmulatorConfig, WrenchSource,
};
use featherlift_emulator::realtime::{RealtimeOnce, RealtimePlant, RealtimeSource};
use serde::Deserialize;
use std::net::SocketAddr;
use std::time::Duration;

/// Where the physics come from.
#[derive(Debug)]
struct Plant {
    robot_model: Option<String>,
    fixture: Option<String>,
    payload: Option<String>,
    /// SCHED_FIFO for both device threads, as real devices are real-time hardware.
    realtime_priority: Option<u8>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    kuka: Option<KukaEmulatorConfig>,
    netft: Option<NetFtEmulatorConfig>,
}

const HOME_DEG: [f64; 6] = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];

fn addr(value: Option<String>, flag: &str) -> Result<SocketAddr> {
    let value = value.with_context(|| format!("{flag} needs an address"))?;
    value
        .parse()
        .with_context(|| format!("{flag} {value:?} is not host:port"))
}

type Args = (
    Option<KukaEmulatorConfig>,
    Option<NetFtEmulatorConfig>,
    Plant,
);

fn parse_args() -> Result<Args> {
    let mut file = FileConfig::default();
    let mut kuka_target = None;
    let mut cycle_ms = None;
    let mut netft = NetFtEmulatorConfig::default();
    let (mut no_kuka, mut no_netft, mut netft_flags) = (false, false, false);
    let mut plant = Plant {
        robot_model: Some("config/robots/kr300_r2500_ultra.toml".to_owned()),
        fixture: Some("config/loads/fixture_frame.toml".to_owned()),
        payload: None,
        realtime_priority: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--config" => {
                let path = args.next().context("--config needs a path")?;
                let text =
                    std::fs::read_to_string(&path).with_context(|| format!("reading {path}"))?;
                file = toml::from_str(&text).with_context(|| format!("parsing {path}"))?;
            }
            "--rsi-target" => kuka_target = Some(addr(args.next(), "--rsi-target")?),
            "--cycle-ms" => {
                cycle_ms = Some(
                    args.next()
                        .context("--cycle-ms needs 4 or 12")?
                        .parse::<u64>()?,
                )
            }
            "--netft-rdt" => {
                (netft.rdt_bind, netft_flags) = (addr(args.next(), "--netft-rdt")?, true)
            }
            "--netft-tcp" => {
                (netft.tcp_bind, netft_flags) = (Some(addr(args.next(), "--netft-tcp")?), true)
            }
            "--netft-http" => {
                (netft.http_bind, netft_flags) = (Some(addr(args.next(), "--netft-http")?), true)
            }
            "--robot-model" => {
                plant.robot_model = Some(args.next().context("--robot-model needs a path")?)
            }
            "--fixture" => plant.fixture = Some(args.next().context("--fixture needs a path")?),
            "--payload" => plant.payload = Some(args.next().context("--payload needs a path")?),
            "--plain" => plant.robot_model = None,
            "--realtime-priority" => {
                let value: u8 = args
                    .next()
                    .context("--realtime-priority needs 1..=99")?
                    .parse()
                    .context("--realtime-priority needs 1..=99")?;
                if !(1..=99).contains(&value) {
                    bail!("--realtime-priority is {value}, SCHED_FIFO takes 1..=99");
                }
                plant.realtime_priority = Some(value);
            }
            "--no-kuka" => no_kuka = true,
            "--no-netft" => no_netft = true,
            "-h" | "--help" => {
                println!("{}", include_str!("usage.txt"));
                std::process::exit(0);
            }
            other => bail!("unknown argument {other:?} (try --help)"),
        }
    }
    let mut kuka = file
        .kuka
        .or_else(|| kuka_target.map(KukaEmulatorConfig::new));
    if let (Some(k), Some(t)) = (kuka.as_mut(), kuka_target) {
        k.target = t;
    }
    if let (Some(k), Some(c)) = (kuka.as_mut(), cycle_ms) {
        k.cycle_ms = c;
    }
    if let Some(k) = &kuka
        && k.cycle_ms != 4
        && k.cycle_ms != 12
    {
        bail!(
            "cycle_ms is {}, the controller runs 4 (#IPO_FAST) or 12 (#IPO)",
            k.cycle_ms
        );
    }
    let netft = match file.netft {
        Some(n) if !netft_flags => Some(n),
        _ => Some(netft),
    };
    Ok((
        kuka.filter(|_| !no_kuka),
        netft.filter(|_| !no_netft),
        plant,
    ))
}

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
    let (kuka, netft, plant) = parse_args()?;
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
