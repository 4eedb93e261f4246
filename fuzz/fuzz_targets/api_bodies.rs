//! cargo-fuzz target: see `checks/api_bodies.rs` for what it checks.
#![no_main]

#[path = "../checks/api_bodies.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::check(data));
