//! # featherlift-web
//!
//! The operator HMI, compiled to WebAssembly.
