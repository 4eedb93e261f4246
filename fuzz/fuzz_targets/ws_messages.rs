//! cargo-fuzz target: see `checks/ws_messages.rs` for what it checks.
#![no_main]

#[path = "../checks/ws_messages.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::check(data));
