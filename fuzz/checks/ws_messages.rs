//! Fuzzes the telemetry WebSocket's messages in both directions: what a client may send (a
//! `ClientMessage`, `{"rate_hz": n}`, accepted only for a finite rate in 1..=MAX_RATE_HZ and at
//! most MAX_CLIENT_MESSAGE_BYTES long, as the server's handler rules) and what a client (the HMI)
//! decodes from the server (a `TelemetryFrame`). Never a panic; decoded values re-encode stably.
//!
//! The check itself, shared by the cargo-fuzz target and the corpus replay test
//! (`cargo test -p featherlift-tests --test fuzz_corpora`).

use featherlift_protocol::telemetry::{
    ClientMessage, MAX_CLIENT_MESSAGE_BYTES, MAX_RATE_HZ, TelemetryFrame,
};

/// Runs one input; panics on a property violation.
#[allow(clippy::unwrap_used, clippy::expect_used)]
pub fn check(data: &[u8]) {
    let Some((&selector, text)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(text) else {
        return;
    };
    if selector % 2 == 0 {
        if text.len() > MAX_CLIENT_MESSAGE_BYTES {
            return;
        }
        if let Ok(m) = serde_json::from_str::<ClientMessage>(text) {
            assert!(m.rate_hz.is_finite(), "JSON has no NaN or infinity");
            let accepted = (1.0..=MAX_RATE_HZ).contains(&m.rate_hz);
            if accepted {
                let period = std::time::Duration::from_secs_f64(1.0 / m.rate_hz);
                assert!(period >= std::time::Duration::from_secs_f64(1.0 / MAX_RATE_HZ));
            }
            let again: ClientMessage =
                serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
            assert_eq!(
                again.rate_hz.to_bits(),
                m.rate_hz.to_bits(),
                "the rate survives a round trip"
            );
        }
    } else if let Ok(frame) = serde_json::from_str::<TelemetryFrame>(text) {
        let encoded = serde_json::to_string(&frame).expect("re-encodes");
        let back: TelemetryFrame = serde_json::from_str(&encoded).expect("decodes");
        assert_eq!(serde_json::to_string(&back).expect("encodes"), encoded);
    }
}
