//! KUKA RobotSensorInterface (RSI) over Ethernet: the PC side, a UDP server that answers the
//! controller's `<Rob>` datagram of every interpolation cycle (4 or 12 ms) with a `<Sen>` reply.
//!
//! Data flow: [`transport::RsiTransport`] receives bytes → [`codec::decode_rob`] gives a
//! [`types::RobFrame`] in KUKA units → [`session::RsiDriver`] checks sender and IPOC, converts to SI
//! and hands a [`crate::driver::RobotState`] to the cell; the cell's
//! [`crate::driver::RobotCommand`] goes back through [`codec::encode_sen`] to the datagram's source
//! address, IPOC echoed verbatim.

pub mod codec;
mod controller_side;
mod correction;
pub mod session;
pub mod transport;
pub mod types;
mod xml;

pub use correction::{CorrectionError, SharedKinematics};
pub use session::{RsiDriver, RsiError};
pub use types::{
    AxisMapping, CorrectionMode, CorrectionSpace, RobFrame, RsiConfig, RsiCounters, RsiStats,
    RsiTags, SenReply, ZeroReference,
};
