//! cargo-fuzz target: see `checks/rdt_record.rs` for what it checks.
#![no_main]

#[path = "../checks/rdt_record.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::check(data));
