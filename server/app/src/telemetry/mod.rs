//! Telemetry: the sampler that turns the cell's snapshot into one JSON frame for everybody,
//! and the WebSocket fan-out.

pub mod blackbox;
pub mod causes;
pub mod frame;
pub mod sampler;
pub mod ws;
