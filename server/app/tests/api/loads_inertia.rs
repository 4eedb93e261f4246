//! The loads library's rotational inertia, end to end over HTTP on 127.0.0.1: the server seeds
//! the simulated cell's fixture and cabin panel with the inertia of their load files (in the tool
//! frame where the simulation mounts them), mounting sends the cell `SetLoadInertia` with
//! fixture + payload combined about their common centre of mass (checked against a hand-computed
//! parallel-axis sum of the load files' numbers), nothing is declared when no entry has inertia,
//! and an entry with impossible inertia or envelope is refused with 400 and changes nothing.

use crate::common::operator::Api;
use nalgebra::{Matrix3, Vector3};
use serde_json::{Value, json};

/// A rigid body for the hand computation: mass kg, centre of mass m (tool frame), inertia about
/// it (diagonal, kg·m²).
struct Body {
    mass_kg: f64,
    com_m: Vector3<f64>,
    inertia_kg_m2: Matrix3<f64>,
}

/// The fixture of config/loads/fixture_frame.toml, mounted on the sensor face.
fn fixture() -> Body {
    Body {
        mass_kg: 18.0,
        com_m: Vector3::new(0.005, -0.003, 0.060),
        inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.562, 0.562, 1.08)),
    }
}

/// Parallel-axis sum about the common centre of mass, written out independently of the server.
fn combined(bodies: &[Body]) -> Matrix3<f64> {
    let mass: f64 = bodies.iter().map(|b| b.mass_kg).sum();
    let com = bodies
        .iter()
        .map(|b| b.com_m * b.mass_kg)
        .sum::<Vector3<f64>>()
        / mass;
    let mut total = Matrix3::zeros();
    for b in bodies {
        let d = b.com_m - com;
        let steiner = Matrix3::new(
            d.y * d.y + d.z * d.z,
            -d.x * d.y,
            -d.x * d.z,
            -d.x * d.y,
            d.x * d.x + d.z * d.z,
            -d.y * d.z,
            -d.x * d.z,
            -d.y * d.z,
            d.x * d.x + d.y * d.y,
        );
        total += b.inertia_kg_m2 + steiner * b.mass_kg;
    }
    total
}

/// The newest audit row of `event`, if any (engineer's view of `GET /api/audit`).
async fn newest(eng: &Api, event: &str) -> Option<Value> {
    let rows = eng.get("/api/audit").await;
    rows.as_array()
        .unwrap()
        .iter()
        .filter(|r| r["event"] == event)
        .max_by_key(|r| r["seq"].as_i64().unwrap())
        .cloned()
}

/// The inertia a `loads_inertia` (or `loads_mount`) row declares.
fn declared(row: &Value) -> Option<Matrix3<f64>> {
    let detail: Value = serde_json::from_str(row["detail"].as_str().unwrap()).unwrap();
    let rows = detail["inertia_at_com_in_sensor_kg_m2"].as_array()?;
    let at = |r: usize, c: usize| rows[r][c].as_f64().unwrap();
    Some(Matrix3::from_fn(at))
}

async fn mount(op: &Api, eng: &Api, fixture: Option<u64>, payload: Option<u64>) -> Value {
    let body = json!({ "fixture": fixture, "payload": payload });
    let (status, reply) = op
        .send(reqwest::Method::PUT, "/api/loads/mounted", Some(body))
        .await;
    assert_eq!(status, 200, "mount {fixture:?} {payload:?}: {reply}");
    let mounted = eng.get("/api/loads").await["mounted"].clone();
    assert_eq!(mounted, json!({ "fixture": fixture, "payload": payload }));
    reply
}

fn id_of(list: &Value, kind: &str) -> u64 {
    let all = list["loads"].as_array().unwrap();
    let load = all.iter().find(|l| l["kind"] == kind).unwrap();
    load["id"].as_u64().unwrap()
}

fn assert_close(got: &Matrix3<f64>, want: &Matrix3<f64>, what: &str) {
    assert!(
        (got - want).abs().max() < 2e-4,
        "{what}: declared {got:.4}, hand-computed {want:.4}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mounting_declares_the_combined_inertia_and_bad_inertia_is_refused() {
    // The structure 600 mm below the panel: the on-board unit's 450 mm box declared below
    // reaches 420 mm further than the panel, into the structure at the default 150 mm (the
    // collision check refuses that declaration).
    let (running, _dir) =
        crate::common::start("loads-inertia", &[("FEATHERLIFT_SIM_STANDOFF_MM", "600")]).await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    op.acquire_lease().await;

    // Seeded from the load files, in the tool frame: the panel sits on the fixture's 120 mm face.
    let list = eng.get("/api/loads").await;
    let (fixture_id, panel_id) = (id_of(&list, "fixture"), id_of(&list, "payload"));
    let all = list["loads"].as_array().unwrap();
    let panel = all.iter().find(|l| l["id"] == panel_id).unwrap();
    assert_eq!(panel["com_in_tool_mm"], json!([0.0, 0.0, 135.0]), "{panel}");
    assert_eq!(
        panel["inertia_about_com_kg_m2"],
        json!([18.758, 18.758, 37.5, 0.0, 0.0, 0.0])
    );
    assert_eq!(panel["envelope_mm"], json!([1500.0, 1500.0, 30.0]));

    // Fixture + panel: accepted, and the cell is told the parallel-axis sum.
    let accepted = mount(&op, &eng, Some(fixture_id), Some(panel_id)).await;
    let row = newest(&eng, "loads_inertia")
        .await
        .expect("inertia declared");
    assert_eq!(row["result"], "ok", "{row}");
    assert_eq!(row["seq"], accepted["audit_seq"], "{accepted}");
    let panel_body = Body {
        mass_kg: 100.0,
        com_m: Vector3::new(0.0, 0.0, 0.135),
        inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(18.758, 18.758, 37.5)),
    };
    let want = combined(&[fixture(), panel_body]);
    assert_close(&declared(&row).unwrap(), &want, "fixture + panel");
    eprintln!("fixture + panel, kg·m²: {:.4}", declared(&row).unwrap());
    let mount_row = newest(&eng, "loads_mount").await.unwrap();
    assert_close(&declared(&mount_row).unwrap(), &want, "mount audit detail");

    // The on-board unit as the simulation would mount it (its 450 mm box on the 120 mm face).
    let unit = json!({"name": "unit", "kind": "payload", "mass_kg": 46.0,
        "com_in_tool_mm": [0.0, 0.0, 345.0], "envelope_mm": [450.0, 300.0, 450.0],
        "inertia_about_com_kg_m2": [1.1213, 1.5525, 1.1213, 0.0, 0.0, 0.0]});
    let (status, created) = eng.post("/api/loads", Some(unit)).await;
    assert_eq!(status, 201, "{created}");
    mount(&op, &eng, Some(fixture_id), created["id"].as_u64()).await;
    let unit_body = Body {
        mass_kg: 46.0,
        com_m: Vector3::new(0.0, 0.0, 0.345),
        inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(1.1213, 1.5525, 1.1213)),
    };
    let row = newest(&eng, "loads_inertia").await.unwrap();
    let want = combined(&[fixture(), unit_body]);
    assert_close(&declared(&row).unwrap(), &want, "fixture + unit");
    eprintln!("fixture + unit, kg·m²: {:.4}", declared(&row).unwrap());

    // An old body (no inertia, no envelope) still parses; alone it declares nothing.
    let old = json!({"name": "old fixture", "kind": "fixture", "mass_kg": 10.0,
        "com_in_tool_mm": [0.0, 0.0, 50.0], "description": ""});
    let (status, created) = eng.post("/api/loads", Some(old)).await;
    assert_eq!(status, 201, "{created}");
    let before = newest(&eng, "loads_inertia").await.unwrap()["seq"].clone();
    mount(&op, &eng, created["id"].as_u64(), None).await;
    assert_eq!(newest(&eng, "loads_inertia").await.unwrap()["seq"], before);
    let mount_row = newest(&eng, "loads_mount").await.unwrap();
    assert_eq!(mount_row["result"], "ok");
    assert!(declared(&mount_row).is_none(), "{mount_row}");

    refuses_bad_inertia(&eng, panel_id).await;
    running.shutdown().await;
}

/// Impossible inertia or envelope: 400 with the reason, on create and on update, and the library
/// is unchanged.
async fn refuses_bad_inertia(eng: &Api, panel_id: u64) {
    let before = eng.get("/api/loads").await;
    let with = |inertia: Value, envelope: Value| {
        json!({"name": "bad", "kind": "payload", "mass_kg": 50.0,
            "com_in_tool_mm": [0.0, 0.0, 100.0],
            "inertia_about_com_kg_m2": inertia, "envelope_mm": envelope})
    };
    let cases = [
        (
            with(json!([1.0, 1.0, 3.0, 0.0, 0.0, 0.0]), Value::Null),
            "triangle",
        ),
        (
            with(json!([-1.0, 1.0, 1.0, 0.0, 0.0, 0.0]), Value::Null),
            "0 <= I",
        ),
        // Principal moments 0.1, 1.9, 1 (off-diagonal 0.9): 0.1 + 1 < 1.9.
        (
            with(json!([1.0, 1.0, 1.0, 0.9, 0.0, 0.0]), Value::Null),
            "triangle",
        ),
        (
            with(Value::Null, json!([500.0, 0.0, 30.0])),
            "0 < e <= 5000",
        ),
        (
            with(Value::Null, json!([6000.0, 300.0, 30.0])),
            "0 < e <= 5000",
        ),
    ];
    for (body, reason) in cases {
        let (status, reply) = eng.post("/api/loads", Some(body.clone())).await;
        assert_eq!(status, 400, "create {body}: {reply}");
        assert!(reply.to_string().contains(reason), "{reason}: {reply}");
        let path = format!("/api/loads/{panel_id}");
        let (status, reply) = eng.send(reqwest::Method::PUT, &path, Some(body)).await;
        assert_eq!(status, 400, "update: {reply}");
    }
    assert_eq!(eng.get("/api/loads").await, before, "nothing changed");
}
