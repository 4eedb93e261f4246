//! The settings' hard bounds (`config/safety-bounds.toml`): each shipped bound refuses the first
//! value beyond it with 400 `outside_safety_bounds` naming the field, the value and the bound,
//! and nothing changes (the settings in force and their history); a value on the bound is
//! proposed and, confirmed, applies; no change is applied while an operator holds the control lease; settings outside the
//! bounds, or a bad bounds file, stop the start naming them.

use crate::common::operator::Api;
use serde_json::Value;

/// Each shipped bound and the first value beyond it.
const BEYOND: [(&str, f64, f64); 8] = [
    ("force_max_n", 60.0, 61.0),
    ("torque_max_nm", 12.0, 12.5),
    ("force_min_n", 2.0, 1.9),
    ("linear_speed_max_mm_per_s", 250.0, 250.5),
    ("linear_accel_max_mm_per_s2", 1000.0, 1001.0),
    ("fit_min_correlation", 0.9, 0.89),
    ("angular_speed_max_deg_per_s", 45.0, 46.0),
    ("filter_cutoff_hz", 50.0, 51.0),
];

async fn put(api: &Api, settings: &Value) -> (u16, Value) {
    api.send(
        reqwest::Method::PUT,
        "/api/settings",
        Some(settings.clone()),
    )
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn settings_beyond_the_safety_bounds_are_refused_and_change_nothing() {
    let (server, _dir) = crate::common::start("safety-bounds", &[]).await;
    let url = server.url();
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let before = eng.get("/api/settings").await;
    let history = eng.get("/api/settings/history").await;
    for (field, bound, beyond) in BEYOND {
        let mut s = before.clone();
        s[field] = serde_json::json!(beyond);
        if field == "force_min_n" {
            // Keep the dead band's hysteresis below Fmin (the physical rule) to reach the bound.
            s["deadband_hysteresis_n"] = serde_json::json!(0.5);
        }
        let (status, body) = put(&eng, &s).await;
        assert_eq!(status, 400, "{field} = {beyond} accepted: {body}");
        assert_eq!(body["error"]["code"], "outside_safety_bounds", "{body}");
        let message = body["error"]["message"].as_str().unwrap_or_default();
        for part in [
            field.to_owned(),
            beyond.to_string(),
            bound.to_string(),
            "safety-bounds.toml".to_owned(),
        ] {
            assert!(message.contains(&part), "{field}: no {part} in {message}");
        }
    }
    assert_eq!(
        eng.get("/api/settings").await,
        before,
        "a refused change changed the settings"
    );
    assert_eq!(
        eng.get("/api/settings/history").await,
        history,
        "a refused change was recorded"
    );

    // On the bound: accepted.
    let mut s = before.clone();
    s["force_max_n"] = serde_json::json!(60.0);
    let (status, proposal) = put(&eng, &s).await;
    assert_eq!(status, 202, "Fmax on its bound refused: {proposal}");
    let (status, body) = eng
        .post(
            "/api/settings/confirm",
            Some(serde_json::json!({"proposal_id": proposal["id"], "checksum": proposal["checksum"]})),
        )
        .await;
    assert_eq!(status, 200, "confirmed at the station: {body}");

    // Never while an operator holds the lease.
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    op.acquire_lease().await;
    let mut s = before.clone();
    s["force_max_n"] = serde_json::json!(40.0);
    let (status, body) = put(&eng, &s).await;
    assert_eq!(status, 409, "changed under a held lease: {body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains("operator holds the control lease"),
        "{body}"
    );
    assert_eq!(eng.get("/api/settings").await["force_max_n"], 60.0);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn settings_outside_the_bounds_or_a_bad_bounds_file_stop_the_start() {
    let dir = crate::common::temp_dir("safety-bounds-start");
    let start = |extra: Vec<(String, String)>| {
        let pairs: Vec<(&str, &str)> = extra
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect();
        featherlift::start(crate::common::config(&dir, &pairs))
    };
    // The configuration's Fmax beyond the shipped bound.
    let e = start(vec![(
        "FEATHERLIFT_THRESHOLDS_FORCE_MAX_N".into(),
        "80.0".into(),
    )])
    .await
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(
        e.contains("force_max_n = 80") && e.contains("above its safety bound 60"),
        "started with Fmax 80 N: {e:?}"
    );
    for (text, names) in [
        (
            "[bounds]\nforce_max_n = { max = \"sixty\" }\n",
            "bounds.force_max_n",
        ),
        (
            "[bounds]\nforce_maximum = { max = 60.0 }\n",
            "bounds.force_maximum",
        ),
        (
            "[bounds]\nforce_max_n = { min = 50.0, max = 40.0 }\n",
            "min no larger than max",
        ),
        ("force_max_n = 60.0\n", "no [bounds] table"),
    ] {
        let file = dir.join("bounds.toml");
        std::fs::write(&file, text).unwrap();
        let e = start(vec![(
            "FEATHERLIFT_SAFETY_BOUNDS".into(),
            file.display().to_string(),
        )])
        .await
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(e.contains(names), "{text:?} accepted or unnamed: {e:?}");
    }
}
