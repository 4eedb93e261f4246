//! Fuzzes the driver's `<Rob>` decoder: it must never panic, and whatever it accepts must
//! carry only finite numbers and survive an encode → decode round trip.
//!
//! The check itself, shared by the cargo-fuzz target and the corpus replay test
//! (`cargo test -p featherlift-tests --test fuzz_corpora`).

use featherlift_cell::drivers::rsi::codec::{RobStyle, decode_rob, encode_rob};

/// Runs one input; panics on a property violation.
#[allow(clippy::unwrap_used, clippy::expect_used)]
pub fn check(data: &[u8]) {
    let Ok(frame) = decode_rob(data) else { return };
    for axes in [frame.measured_axes_deg, frame.setpoint_axes_deg]
        .into_iter()
        .flatten()
    {
        assert!(axes.iter().all(|v| v.is_finite()));
    }
    for pose in [frame.measured_pose, frame.setpoint_pose]
        .into_iter()
        .flatten()
    {
        assert!(pose.is_finite());
    }
    let style = RobStyle {
        decimals: 17,
        upper_case_type: false,
        pretty: false,
    };
    let mut buf = vec![0u8; 8192];
    if let Ok(n) = encode_rob(&frame, &style, &mut buf) {
        let back = decode_rob(&buf[..n]).expect("an encoded <Rob> decodes");
        assert_eq!(back.ipoc, frame.ipoc);
        assert_eq!(back.delay, frame.delay);
    }
}
