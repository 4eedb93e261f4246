//! The real wire drivers: KUKA RSI ([`rsi`]) and ATI Net F/T RDT ([`netft`]).
//!
//! Each protocol has its own folder, layered the same way:
//! `types` (plain data, config, counters) → `codec` (bytes ⇄ types, no I/O, no allocation) →
//! `transport` (the socket) → `session` (the [`crate::driver`] trait implementation, which
//! measures the link and keeps counters). The cell thread only sees the traits; the server builds
//! the drivers from its TOML config, which embeds [`rsi::RsiConfig`] and [`netft::NetFtConfig`].
//! Each session publishes its counters through [`published`] (a triple buffer written on the cell
//! thread, read by the server's `/metrics` whenever it scrapes).

pub mod clock;
pub mod histogram;
pub mod netft;
pub mod published;
pub mod rsi;

pub use clock::{MonotonicClock, VirtualClock};
pub use histogram::{LatencyHistogram, LatencySummary};
