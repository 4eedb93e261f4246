//! Fuzzes the emulator-side `<Sen>` decoder (same tolerant XML walk as `<Rob>`): never panics.
#![no_main]

use featherlift_cell::drivers::rsi::codec::{SenLayout, decode_sen};
use featherlift_cell::drivers::rsi::{CorrectionSpace, RsiTags};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let tags = RsiTags::default();
    for space in [CorrectionSpace::Joint, CorrectionSpace::Cartesian] {
        let layout = SenLayout { tags: &tags, space, decimals: 6 };
        if let Ok(sen) = decode_sen(data, &layout) {
            assert!(sen.correction.is_none_or(|c| c.iter().all(|v| v.is_finite())));
        }
    }
});
