//! Fuzzes the emulator-side `<Sen>` decoder (same tolerant XML walk as `<Rob>`): never panics.
//!
//! The check itself, shared by the cargo-fuzz target and the corpus replay test
//! (`cargo test -p featherlift-tests --test fuzz_corpora`).

use featherlift_cell::drivers::rsi::codec::{SenLayout, decode_sen};
use featherlift_cell::drivers::rsi::{CorrectionSpace, RsiTags};

/// Runs one input; panics on a property violation.
#[allow(clippy::unwrap_used, clippy::expect_used)]
pub fn check(data: &[u8]) {
    let tags = RsiTags::default();
    for space in [CorrectionSpace::Joint, CorrectionSpace::Cartesian] {
        let layout = SenLayout {
            tags: &tags,
            space,
            decimals: 6,
        };
        if let Ok(sen) = decode_sen(data, &layout) {
            assert!(
                sen.correction
                    .is_none_or(|c| c.iter().all(|v| v.is_finite()))
            );
        }
    }
}
