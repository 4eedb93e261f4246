//! Fuzzes the decoding of every REST request body the server accepts (the protocol crate's
//! types, exactly as the handlers decode them with serde_json). The first byte picks the body
//! type, the rest is the JSON text. It must never panic; whatever decodes must re-encode to JSON
//! that decodes to the same value (no silent loss between client and server), and the server's
//! finiteness rule must hold for what a handler would pass on.
#![no_main]

use featherlift_protocol::assembly::{AssemblyFinish, AssemblyStart, AssemblyStep};
use featherlift_protocol::auth::LoginRequest;
use featherlift_protocol::calibration::CalibrationStart;
use featherlift_protocol::loads::{LoadSpec, MountedLoads};
use featherlift_protocol::motion::{GuidingStart, StopRequest, UnloadStart, VirtualHand};
use featherlift_protocol::settings::Settings;
use libfuzzer_sys::fuzz_target;
use serde::Serialize;
use serde::de::DeserializeOwned;

fn check<T: Serialize + DeserializeOwned>(json: &[u8]) {
    let Ok(value) = serde_json::from_slice::<T>(json) else {
        return;
    };
    let text = serde_json::to_string(&value).expect("a decoded body re-encodes");
    let back: T = serde_json::from_str(&text).expect("a re-encoded body decodes");
    let again = serde_json::to_string(&back).expect("encodes");
    assert_eq!(text, again, "encode ∘ decode is stable");
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, json)) = data.split_first() else {
        return;
    };
    match selector % 14 {
        0 => check::<LoginRequest>(json),
        1 => check::<Settings>(json),
        2 => check::<LoadSpec>(json),
        3 => check::<MountedLoads>(json),
        4 => check::<CalibrationStart>(json),
        5 => check::<GuidingStart>(json),
        6 => check::<UnloadStart>(json),
        7 => check::<StopRequest>(json),
        8 => check::<VirtualHand>(json),
        9 => check::<AssemblyStart>(json),
        10 => check::<AssemblyStep>(json),
        11 => check::<AssemblyFinish>(json),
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
});
