//! The calibration wizard's order on the default configuration (take the part off, fixture
//! stage, the engineer accepts, declare and clamp the part on, payload stage), as a technician
//! drives it over HTTP, with only the calls the page makes (the part taken off and clamped on
//! are the simulation's buttons for the technician's hands): the fixture stage ends at the park
//! pose, so the panel clamped on there is clear of the structure, and the payload stage starts
//! where the fixture stage ended. The collision model is served for drawing. Run in process
//! (`api` tests) and over the wire (`wire` tests).

use super::operator::{Api, Heartbeat, accept_calibration, mode, wait_for};
use featherlift_core::Kinematics;
use featherlift_core::geometry::{
    CarriedBox, CarriedRole, CarriedShapes, CollisionScene, Margins, ObstacleBox, ShapeName,
};
use nalgebra::{Isometry3, Vector3};
use serde_json::{Value, json};
use std::time::Duration;

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    ) / 1000.0
}

fn pose(centre: &Value, abc: &Value) -> Isometry3<f64> {
    let r = featherlift_core::rotation_from_abc_deg(
        abc[0].as_f64().unwrap(),
        abc[1].as_f64().unwrap(),
        abc[2].as_f64().unwrap(),
    );
    Isometry3::from_parts(v3(centre).into(), r)
}

/// The scene and carried boxes as `GET /api/collision` serves them.
fn model_of(collision: &Value) -> (CollisionScene, CarriedShapes) {
    let obstacles = collision["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| ObstacleBox {
            name: o["name"].as_str().unwrap().into(),
            base_from_box: pose(&o["centre_mm"], &o["abc_deg"]),
            half_extents_m: v3(&o["size_mm"]) * 0.5,
            mounting_face: o["mounting_face"].as_bool().unwrap(),
        })
        .collect();
    let mut carried = CarriedShapes::EMPTY;
    for b in collision["carried"].as_array().unwrap() {
        carried
            .push(CarriedBox {
                name: ShapeName::new(b["name"].as_str().unwrap()),
                role: if b["role"] == "payload" {
                    CarriedRole::Payload
                } else {
                    CarriedRole::Fixture
                },
                tool_from_box: pose(&b["centre_in_tool_mm"], &b["abc_deg"]),
                half_extents_m: v3(&b["size_mm"]) * 0.5,
            })
            .unwrap();
    }
    (
        CollisionScene::new(obstacles, [0.0; 3], 5.0).unwrap(),
        carried,
    )
}

async fn library_ids(op: &Api) -> (u64, u64) {
    let loads = op.get("/api/loads").await;
    let id = |kind: &str| {
        loads["loads"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["kind"] == kind)
            .unwrap()["id"]
            .as_u64()
            .unwrap()
    };
    (id("fixture"), id("payload"))
}

async fn put_mounted(op: &Api, body: Value) {
    let (status, answer) = op
        .send(reqwest::Method::PUT, "/api/loads/mounted", Some(body))
        .await;
    assert_eq!(status, 200, "mount: {answer}");
}

async fn run_stage(op: &Api, eng: &Api, stage: &str) -> Value {
    let (status, body) = op
        .post(
            "/api/calibration/start",
            Some(json!({"stage": stage, "pose_count": 4})),
        )
        .await;
    assert_eq!(status, 200, "{stage} stage: {body}");
    wait_for(op, "the fit", Duration::from_secs(240), |s| {
        s["pending_calibration"].is_object()
    })
    .await;
    accept_calibration(eng).await;
    wait_for(op, "idle", Duration::from_secs(10), |s| mode(s) == "idle").await
}

fn joints_rad(state: &Value) -> [f64; 6] {
    std::array::from_fn(|i| state["joints_deg"][i].as_f64().unwrap().to_radians())
}

/// The wizard's order on a server started with the default configuration plus `extra`.
pub async fn wizard_order(name: &str, extra: &[(&str, &str)]) {
    let (running, _dir) = super::start(name, extra).await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    op.acquire_lease().await;
    let heartbeat = Heartbeat::start(&op);
    wait_for(&op, "the enabling", Duration::from_secs(5), |s| {
        s["supervisor"]["enabling"] == true
    })
    .await;
    let (fixture, payload) = library_ids(&op).await;
    // Hands-on work only at verified standstill (the server refuses it before).
    wait_for(&op, "standstill", Duration::from_secs(10), |s| {
        s["supervisor"]["standstill"] == true
    })
    .await;
    let (status, body) = op.post("/api/sim/payload/remove", None).await;
    assert_eq!(status, 200, "take the part off: {body}");
    put_mounted(&op, json!({"fixture": fixture, "payload": null})).await;
    let after_fixture = run_stage(&op, &eng, "fixture").await;
    let park: Vec<f64> = vec![0.0, -82.5, 68.0, 0.0, 104.5, 0.0];
    let at = joints_rad(&after_fixture);
    for (q, p) in at.iter().zip(&park) {
        assert!(
            (q.to_degrees() - p).abs() < 1.5,
            "not at the park pose: {at:?}"
        );
    }
    put_mounted(&op, json!({"fixture": fixture, "payload": payload})).await;
    let (status, body) = op.post("/api/sim/payload/clamp", None).await;
    assert_eq!(status, 200, "clamp the part on: {body}");
    // The panel, where it was clamped on, is clear of the structure by more than the margin.
    let collision = op.get("/api/collision").await;
    assert_eq!(collision["clearance_margin_mm"], 50.0);
    let (scene, carried) = model_of(&collision);
    assert!(
        carried.iter().any(|b| b.role == CarriedRole::Payload),
        "{collision}"
    );
    let model = featherlift_cell::sim::load_robot_model(
        super::root().join("config/robots/kr300_r2500_ultra.toml"),
    )
    .unwrap();
    let flange_from_sensor = Isometry3::translation(0.0, 0.0, 0.0559);
    let tool = model.base_from_flange(&at) * flange_from_sensor;
    let worst = scene
        .worst(&carried, &tool, None, &Margins::default(), None)
        .unwrap();
    assert!(worst.distance_m > 0.05, "{worst:?}");
    let state = op.state().await;
    assert!(state["last_stop"].is_null(), "{state}");
    // The payload stage plans from where the fixture stage ended.
    let after_payload = run_stage(&op, &eng, "payload").await;
    assert!(after_payload["last_stop"].is_null(), "{after_payload}");
    heartbeat.stop().await;
    running.shutdown().await;
}
