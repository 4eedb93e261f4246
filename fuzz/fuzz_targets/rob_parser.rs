//! Fuzzes the driver's `<Rob>` decoder: it must never panic, and whatever it accepts must
//! carry only finite numbers and survive an encode → decode round trip.
#![no_main]

use featherlift_cell::drivers::rsi::codec::{RobStyle, decode_rob, encode_rob};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(frame) = decode_rob(data) else { return };
    for axes in [frame.measured_axes_deg, frame.setpoint_axes_deg].into_iter().flatten() {
        assert!(axes.iter().all(|v| v.is_finite()));
    }
    for pose in [frame.measured_pose, frame.setpoint_pose].into_iter().flatten() {
        assert!(pose.is_finite());
    }
    let style = RobStyle { decimals: 17, upper_case_type: false, pretty: false };
    let mut buf = vec![0u8; 8192];
    if let Ok(n) = encode_rob(&frame, &style, &mut buf) {
        let back = decode_rob(&buf[..n]).expect("an encoded <Rob> decodes");
        assert_eq!(back.ipoc, frame.ipoc);
        assert_eq!(back.delay, frame.delay);
    }
});
