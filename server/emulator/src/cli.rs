//! The `featherlift-emulator` command line (clap): device addresses, the plant behind them, and
//! every fault knob of both devices. A TOML file (`--config`) may hold `[kuka]` (a
//! `KukaEmulatorConfig`, `target` required) and `[netft]` (a `NetFtEmulatorConfig`) tables; each
//! flag given overrides its field there.

use anyhow::{Context, Result, bail};
use clap::Parser;
use featherlift_emulator::kuka::KukaEmulatorConfig;
use featherlift_emulator::netft::NetFtEmulatorConfig;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Plays the KUKA controller (RSI) and the ATI Net F/T box on loopback, protocol-accurate.
///
/// Behind both devices runs the simulated cell (`featherlift_cell::sim`) of the robot
/// description, with the fixture and payload given; `--plain` (or a missing description) uses an
/// ideal servo at the KUKA home {A1 0, A2 -90, A3 90, A4 0, A5 90, A6 0} and a sensor with no
/// load instead. Runs until the RSI session breaks off or Ctrl-C.
#[derive(Debug, Parser)]
#[command(name = "featherlift-emulator", version)]
pub struct Cli {
    /// TOML with optional [kuka] (target required) and [netft] tables; flags override it.
    #[arg(long, value_name = "PATH")]
    pub config: Option<PathBuf>,
    /// Where <Rob> goes: the RSI driver's listen address (starts the KUKA emulator).
    #[arg(long, value_name = "HOST:PORT")]
    pub rsi_target: Option<SocketAddr>,
    /// Robot cycle, ms: 4 (#IPO_FAST) or 12 (#IPO).
    #[arg(long, value_name = "MS")]
    pub cycle_ms: Option<u64>,
    /// Net F/T RDT UDP address (49152 on the real box; port 0 picks one).
    #[arg(long, value_name = "HOST:PORT")]
    pub netft_rdt: Option<SocketAddr>,
    /// Net F/T READCALINFO TCP address (49151 on the real box).
    #[arg(long, value_name = "HOST:PORT")]
    pub netft_tcp: Option<SocketAddr>,
    /// Net F/T HTTP address serving /netftapi2.xml (80 on the real box).
    #[arg(long, value_name = "HOST:PORT")]
    pub netft_http: Option<SocketAddr>,
    /// No KUKA emulator.
    #[arg(long)]
    pub no_kuka: bool,
    /// No Net F/T emulator.
    #[arg(long)]
    pub no_netft: bool,
    /// Robot description behind the devices.
    #[arg(
        long,
        value_name = "PATH",
        default_value = "config/robots/kr300_r2500_ultra.toml"
    )]
    pub robot_model: String,
    /// Fixture on the sensor.
    #[arg(
        long,
        value_name = "PATH",
        default_value = "config/loads/fixture_frame.toml"
    )]
    pub fixture: String,
    /// Payload on the fixture (none by default).
    #[arg(long, value_name = "PATH")]
    pub payload: Option<String>,
    /// Ideal servo and unloaded sensor instead of the simulated cell.
    #[arg(long)]
    pub plain: bool,
    /// SCHED_FIFO priority of both device threads, 1..=99 (needs CAP_SYS_NICE; where refused
    /// they say so and stay on normal scheduling), as the real devices are real-time hardware.
    #[arg(
        long,
        value_name = "1..99",
        value_parser = parse_priority,
        allow_hyphen_values = true
    )]
    pub realtime_priority: Option<u8>,
    #[command(flatten)]
    pub rsi_faults: RsiFaultFlags,
    #[command(flatten)]
    pub netft_faults: NetFtFaultFlags,
}

/// Fault knobs of the emulated controller's `<Rob>` stream.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "KUKA RSI faults")]
pub struct RsiFaultFlags {
    /// Percent of <Rob> datagrams not sent.
    #[arg(long, value_name = "PERCENT")]
    pub rsi_loss_percent: Option<f64>,
    /// Percent of <Rob> datagrams sent twice.
    #[arg(long, value_name = "PERCENT")]
    pub rsi_duplicate_percent: Option<f64>,
    /// Percent of <Rob> datagrams swapped with the next one.
    #[arg(long, value_name = "PERCENT")]
    pub rsi_reorder_percent: Option<f64>,
    /// Percent of cycles whose datagram carries a stale IPOC (the previous one minus a step).
    #[arg(long, value_name = "PERCENT")]
    pub rsi_stale_ipoc_percent: Option<f64>,
    /// Fixed delay of every <Rob> after the cycle start, µs.
    #[arg(long, value_name = "US")]
    pub rsi_delay_us: Option<u64>,
    /// Uniform jitter added to the delay, ± µs.
    #[arg(long, value_name = "US")]
    pub rsi_jitter_us: Option<u64>,
    /// Seed of the RSI fault pattern.
    #[arg(long, value_name = "SEED")]
    pub rsi_fault_seed: Option<u64>,
}

/// Fault knobs of the emulated sensor.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Net F/T faults")]
pub struct NetFtFaultFlags {
    /// Percent of RDT records lost (the rdt_sequence still advances).
    #[arg(long, value_name = "PERCENT")]
    pub netft_loss_percent: Option<f64>,
    /// Percent of RDT records sent twice.
    #[arg(long, value_name = "PERCENT")]
    pub netft_duplicate_percent: Option<f64>,
    /// Percent of RDT records swapped with the next one.
    #[arg(long, value_name = "PERCENT")]
    pub netft_reorder_percent: Option<f64>,
    /// Sensor stall: after this many records of a stream the sensor stops sending...
    #[arg(long, value_name = "RECORDS")]
    pub netft_stall_after_records: Option<u64>,
    /// ...for this long, ms (then resumes with the next rdt_sequence).
    #[arg(long, value_name = "MS")]
    pub netft_stall_ms: Option<u64>,
    /// Report saturation (status bits 31 and 17) on every record.
    #[arg(long)]
    pub netft_saturate: bool,
    /// Seed of the Net F/T fault pattern.
    #[arg(long, value_name = "SEED")]
    pub netft_fault_seed: Option<u64>,
}

fn parse_priority(value: &str) -> Result<u8, String> {
    value
        .parse::<u8>()
        .ok()
        .filter(|p| (1..=99).contains(p))
        .ok_or_else(|| format!("SCHED_FIFO takes 1..=99, not {value:?}"))
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    kuka: Option<KukaEmulatorConfig>,
    netft: Option<NetFtEmulatorConfig>,
}

/// Where the physics come from.
#[derive(Debug)]
pub struct Plant {
    /// The robot description (None: ideal servo, unloaded sensor).
    pub robot_model: Option<String>,
    /// The fixture's load file.
    pub fixture: Option<String>,
    /// The payload's load file.
    pub payload: Option<String>,
    /// SCHED_FIFO for both device threads, as real devices are real-time hardware.
    pub realtime_priority: Option<u8>,
}

/// The devices to run (None: off) and the plant behind them.
pub type Devices = (
    Option<KukaEmulatorConfig>,
    Option<NetFtEmulatorConfig>,
    Plant,
);

fn set<T>(field: &mut T, flag: Option<T>) {
    if let Some(v) = flag {
        *field = v;
    }
}

impl RsiFaultFlags {
    fn apply(&self, k: &mut KukaEmulatorConfig) {
        let f = &mut k.faults;
        set(&mut f.packets.loss_percent, self.rsi_loss_percent);
        set(&mut f.packets.duplicate_percent, self.rsi_duplicate_percent);
        set(&mut f.packets.reorder_percent, self.rsi_reorder_percent);
        set(&mut f.packets.seed, self.rsi_fault_seed);
        set(&mut f.stale_ipoc_percent, self.rsi_stale_ipoc_percent);
        set(&mut f.delay_us, self.rsi_delay_us);
        set(&mut f.jitter_us, self.rsi_jitter_us);
    }
}

impl NetFtFaultFlags {
    fn apply(&self, n: &mut NetFtEmulatorConfig) {
        let f = &mut n.faults;
        set(&mut f.packets.loss_percent, self.netft_loss_percent);
        set(
            &mut f.packets.duplicate_percent,
            self.netft_duplicate_percent,
        );
        set(&mut f.packets.reorder_percent, self.netft_reorder_percent);
        set(&mut f.packets.seed, self.netft_fault_seed);
        if self.netft_stall_after_records.is_some() {
            f.stall_after_records = self.netft_stall_after_records;
        }
        set(&mut f.stall_ms, self.netft_stall_ms);
        f.saturate |= self.netft_saturate;
    }
}

impl Cli {
    /// The devices: the file's tables (if any) with every given flag applied.
    pub fn devices(self) -> Result<Devices> {
        let file: FileConfig = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
            }
            None => FileConfig::default(),
        };
        let mut kuka = file
            .kuka
            .or_else(|| self.rsi_target.map(KukaEmulatorConfig::new));
        if let Some(k) = kuka.as_mut() {
            set(&mut k.target, self.rsi_target);
            set(&mut k.cycle_ms, self.cycle_ms);
            self.rsi_faults.apply(k);
            if k.cycle_ms != 4 && k.cycle_ms != 12 {
                bail!(
                    "cycle_ms is {}, the controller runs 4 (#IPO_FAST) or 12 (#IPO)",
                    k.cycle_ms
                );
            }
        }
        let mut netft = file.netft.unwrap_or_default();
        set(&mut netft.rdt_bind, self.netft_rdt);
        if self.netft_tcp.is_some() {
            netft.tcp_bind = self.netft_tcp;
        }
        if self.netft_http.is_some() {
            netft.http_bind = self.netft_http;
        }
        self.netft_faults.apply(&mut netft);
        let plant = Plant {
            robot_model: (!self.plain).then_some(self.robot_model),
            fixture: Some(self.fixture),
            payload: self.payload,
            realtime_priority: self.realtime_priority,
        };
        Ok((
            kuka.filter(|_| !self.no_kuka),
            Some(netft).filter(|_| !self.no_netft),
            plant,
        ))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_fault_flag_overrides_its_field_and_keeps_the_others_from_the_file() {
        let path = std::env::temp_dir().join(format!("emulator-cli-{}.toml", std::process::id()));
        std::fs::write(
            &path,
            "[kuka]\ntarget = \"127.0.0.1:59152\"\n[kuka.faults]\nloss_percent = 1.0\n\
             delay_us = 300\n[netft.faults]\nstall_ms = 50\n",
        )
        .unwrap();
        let cli = Cli::try_parse_from([
            "featherlift-emulator",
            "--config",
            path.to_str().unwrap(),
            "--rsi-loss-percent",
            "5",
            "--netft-saturate",
        ])
        .unwrap();
        let (kuka, netft, _) = cli.devices().unwrap();
        let _ = std::fs::remove_file(&path);
        let kuka = kuka.unwrap();
        assert_eq!(kuka.faults.packets.loss_percent, 5.0);
        assert_eq!(kuka.faults.delay_us, 300);
        let netft = netft.unwrap();
        assert_eq!(netft.faults.stall_ms, 50);
        assert!(netft.faults.saturate);
    }
}
