//! # featherlift (the server)
pub mod config;
