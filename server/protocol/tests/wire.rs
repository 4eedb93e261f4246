//! The wire format as the HMI relies on it: tags, snake_case names, unknown fields refused.

use featherlift_protocol::calibration::Stage;
use featherlift_protocol::motion::{GuidingStart, GuidingSubMode};
use featherlift_protocol::telemetry::{Cause, ClientMessage, Mode};
use featherlift_protocol::{ErrorBody, ErrorCode};

#[test]
fn modes_are_tagged_with_kind() {
    let json = serde_json::to_value(Mode::Calibrating {
        stage: Stage::Fixture,
        pose_index: 2,
        pose_count: 8,
        phase: featherlift_protocol::calibration::Phase::Settling,
    })
    .unwrap();
    assert_eq!(json["kind"], "calibrating");
    assert_eq!(json["stage"], "fixture");
    assert_eq!(json["phase"], "settling");
    let stop = Mode::ProtectiveStop {
        cause: Cause::new("requested", "x", Default::default()),
    };
    assert_eq!(
        serde_json::to_value(&stop).unwrap()["cause"]["code"],
        "requested"
    );
    assert!(stop.clone() != Mode::Idle && !stop.is_active());
}

#[test]
fn request_bodies_refuse_unknown_fields() {
    assert!(serde_json::from_str::<ClientMessage>(r#"{"rate_hz": 30, "x": 1}"#).is_err());
    assert!(
        serde_json::from_str::<GuidingStart>(r#"{"sub_mode": {"kind": "free"}, "limits": 1}"#)
            .is_err()
    );
    let ok: GuidingStart =
        serde_json::from_str(r#"{"sub_mode": {"kind": "insertion", "axis_in_tool": [0, 0, 1]}}"#)
            .unwrap();
    assert_eq!(
        ok.sub_mode,
        GuidingSubMode::Insertion {
            axis_in_tool: [0.0, 0.0, 1.0]
        }
    );
}

#[test]
fn error_codes_are_unique_snake_case() {
    let mut seen = std::collections::HashSet::new();
    for code in ErrorCode::ALL {
        let text = code.as_str();
        assert!(
            text.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
            "{text}"
        );
        assert!(seen.insert(text), "duplicate {text}");
    }
    let body = serde_json::to_string(&ErrorBody::new("forbidden", "no")).unwrap();
    assert_eq!(body, r#"{"error":{"code":"forbidden","message":"no"}}"#);
}
