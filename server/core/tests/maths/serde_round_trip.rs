//! Under feature `serde`: what the server stores and shows survives a JSON round trip, and a
//! partial settings file fills in the paper's defaults.
#![cfg(feature = "serde")]

use crate::common::{Omega191, options, tilt_set};
use featherlift_core::Thresholds;
use featherlift_core::calibration::{CalibrationResult, fit_joint};

#[test]
fn calibration_result_round_trips_through_json() {
    let mut sensor = Omega191::new(51, 20.0).with_payload(46.0, 0.4);
    let r = fit_joint(&sensor.samples(&tilt_set(12)), &options()).unwrap_or_else(|e| panic!("{e}"));
    let json = serde_json::to_string(&r).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        json.contains("\"mass_kg\"")
            && json.contains("\"verdict\"")
            && json.contains("\"residuals\"")
    );
    let back: CalibrationResult = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
    assert!((back.mass_kg - r.mass_kg).abs() < 1e-12);
    assert_eq!(back.quality.residuals.len(), 12);
    assert_eq!(back.verdict, r.verdict);
}

#[test]
fn settings_fill_defaults_and_refuse_unknown_fields() {
    let t: Thresholds = serde_json::from_str(
        r#"{ "force_min_n": 8.0, "locks": { "linear": [false, false, true] } }"#,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.force_min_n, 8.0);
    assert_eq!(t.force_max_n, 30.0);
    assert_eq!(t.locks.linear, [false, false, true]);
    assert_eq!(t.validate(), Ok(()));
    assert!(serde_json::from_str::<Thresholds>(r#"{ "force_minimum": 8.0 }"#).is_err());
}
