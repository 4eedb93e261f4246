//! Fuzzes the decoding of every REST request body the server accepts (the protocol crate's
//! types, exactly as the handlers decode them with serde_json). The first byte picks the body
//! type, the rest is the JSON text. It must never panic; whatever decodes must re-encode to JSON
//! that decodes to the same value (no silent loss between client and server), and the server's
//! finiteness rule must hold for what a handler would pass on.
//!
//! The check itself, shared by the cargo-fuzz target and the corpus replay test
//! (`cargo test -p featherlift-tests --test fuzz_corpora`).

use featherlift_protocol::assembly::{AssemblyFinish, AssemblyStart, AssemblyStep};
use featherlift_protocol::auth::LoginRequest;
use featherlift_protocol::calibration::CalibrationStart;
use featherlift_protocol::loads::{LoadSpec, MountedLoads};
use featherlift_protocol::motion::{GuidingStart, StopRequest, UnloadStart, VirtualHand};
use featherlift_protocol::settings::Settings;
use serde::Serialize;
use serde::de::DeserializeOwned;

#[allow(clippy::expect_used)]
fn round_trip<T: Serialize + DeserializeOwned>(json: &[u8]) {
    let Ok(value) = serde_json::from_slice::<T>(json) else {
        return;
    };
    let text = serde_json::to_string(&value).expect("a decoded body re-encodes");
    let back: T = serde_json::from_str(&text).expect("a re-encoded body decodes");
    let again = serde_json::to_string(&back).expect("encodes");
    assert_eq!(text, again, "encode ∘ decode is stable");
}

/// Runs one input; panics on a property violation.
#[allow(clippy::unwrap_used, clippy::expect_used)]
pub fn check(data: &[u8]) {
    let Some((&selector, json)) = data.split_first() else {
        return;
    };
    match selector % 14 {
        0 => round_trip::<LoginRequest>(json),
        1 => round_trip::<Settings>(json),
        2 => round_trip::<LoadSpec>(json),
        3 => round_trip::<MountedLoads>(json),
        4 => round_trip::<CalibrationStart>(json),
        5 => round_trip::<GuidingStart>(json),
        6 => round_trip::<UnloadStart>(json),
        7 => round_trip::<StopRequest>(json),
        8 => round_trip::<VirtualHand>(json),
        9 => round_trip::<AssemblyStart>(json),
        10 => round_trip::<AssemblyStep>(json),
        11 => round_trip::<AssemblyFinish>(json),
        12 => {
            if let Ok(s) = serde_json::from_slice::<Settings>(json) {
                // NaN and infinities cannot be written in JSON: every decoded number is finite.
                assert!(featherlift_protocol::all_finite(&s.numbers()));
            }
        }
        _ => {
            if let Ok(h) = serde_json::from_slice::<VirtualHand>(json) {
                let all: Vec<f64> = h
                    .force_in_base_n
                    .iter()
                    .chain(&h.torque_in_base_nm)
                    .chain(&h.point_in_load_mm)
                    .copied()
                    .collect();
                assert!(featherlift_protocol::all_finite(&all));
            }
        }
    }
}
