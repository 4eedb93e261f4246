//! A refusal carries its facts as data besides the English message: the stable code, the field,
//! the precise reason and the typed params (value, limit or range, unit), so a client writes its
//! own sentence; and it changes nothing.

use crate::common::operator::Api;
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refusals_carry_code_field_reason_and_params() {
    let (server, _dir) = crate::common::start("refusal-data", &[]).await;
    let url = server.url();
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let before = eng.get("/api/settings").await;

    // A setting beyond its safety bound: the field, the value and the bound.
    let mut s = before.clone();
    s["force_max_n"] = json!(61.0);
    let (status, body) = eng
        .send(reqwest::Method::PUT, "/api/settings", Some(s))
        .await;
    assert_eq!(status, 400, "{body}");
    let e = &body["error"];
    assert_eq!(e["code"], "outside_safety_bounds", "{body}");
    assert_eq!(e["field"], "force_max_n", "{body}");
    assert_eq!(e["params"]["value"], 61.0, "{body}");
    assert_eq!(e["params"]["limit"], 60.0, "{body}");
    assert_eq!(e["params"]["side"], "upper", "{body}");
    assert_eq!(eng.get("/api/settings").await, before, "nothing changed");

    // The cell's own refusal: a reset with nothing latched names its reason.
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    op.acquire_lease().await;
    let (status, body) = op.post("/api/reset", Some(json!({}))).await;
    assert_eq!(status, 409, "{body}");
    assert_eq!(body["error"]["code"], "wrong_mode", "{body}");
    assert_eq!(body["error"]["reason"], "nothing_latched", "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty())
    );

    // A calibration stage with too few poses: the field, the count and the range.
    let (status, body) = op
        .post(
            "/api/calibration/start",
            Some(json!({ "stage": "fixture", "pose_count": 2 })),
        )
        .await;
    assert_eq!(status, 400, "{body}");
    let e = &body["error"];
    assert_eq!(e["code"], "invalid_value", "{body}");
    assert_eq!(e["field"], "pose_count", "{body}");
    assert_eq!(e["params"]["count"], 2, "{body}");
    assert_eq!(e["params"]["min"], 3.0, "{body}");
    assert!(
        e["params"]["max"].as_f64().is_some_and(|m| m > 3.0),
        "{body}"
    );
}
