//! cargo-fuzz target: see `checks/rob_parser.rs` for what it checks.
#![no_main]

#[path = "../checks/rob_parser.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::check(data));
