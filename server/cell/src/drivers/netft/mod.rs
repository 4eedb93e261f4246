//! ATI Net F/T (and NETrs / Ethernet Axia) Raw Data Transfer over UDP: the PC side.
//!
//! Data flow: [`calibration`] reads counts-per-unit once (TCP READCALINFO or HTTP
//! netftapi2.xml, or config) → [`session::NetFtSensor`] sends the 8-byte start request and then
//! drains 36-byte big-endian records ([`codec`]) from its socket on every `poll`, checks their
//! sequence, scales them to N and N·m, applies the software bias and hands
//! [`crate::driver::WrenchSample`]s to the cell, oldest first.

pub mod calibration;
pub mod codec;
pub mod session;
mod setup;
mod stamp;
pub mod types;

pub use session::{NetFtError, NetFtSensor};
pub use setup::counts_per_unit;
pub use types::{
    BiasMode, CountsPerUnit, CountsSource, NetFtConfig, NetFtCounters, RdtRecord, StatusWord,
};
