//! # featherlift-emulator
//!
//! Protocol-accurate emulators of the two devices of the assembly cell, on loopback, so the
//! product (and its tests) run against them exactly as against the real cell:
//! - [`kuka::KukaEmulator`]: the KUKA controller's side of RSI — sends `<Rob>` every 4 or 12 ms
//!   from an ephemeral port, applies the `<Sen>` corrections with HOLDON semantics, clamps and
//!   monitors like AXISCORR/AXISCORRMON (POSCORR/POSCORRMON), counts late replies and breaks off
//!   with RSITimeout, honours `Stop`.
//! - [`netft::NetFtEmulator`]: the ATI Net F/T box — RDT over UDP up to 7000 Hz (buffered mode
//!   too), READCALINFO over TCP, `/netftapi2.xml` over HTTP, status bits, bias.
//!
//! Both take the physics from a small interface ([`kuka::RobotPlant`], [`netft::WrenchSource`])
//! and [`sim::sim_backends`] puts the simulated cell of `featherlift_cell::sim` behind both; both
//! have fault knobs ([`faults`]).

pub mod faults;
pub mod kuka;
pub mod lockstep;
pub mod netft;
pub mod realtime;
pub mod sim;
mod wait;
