//! The OpenAPI 3 document of the API (`GET /api/openapi.json`), built from the same route table
//! the router is built from, so every route is documented. Schemas carry an example produced
//! from the real protocol types.

use featherlift_protocol as p;
use serde_json::{Value, json};

/// How a route is documented.
#[derive(Debug, Clone, Copy)]
pub struct RouteDoc {
    /// HTTP method, lower case.
    pub method: &'static str,
    /// Path, with `{param}` segments.
    pub path: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Who may call it.
    pub roles: &'static str,
    /// Request body schema name (in `components.schemas`), if any.
    pub request: Option<&'static str>,
    /// Response body schema name, if JSON.
    pub response: Option<&'static str>,
}

fn examples() -> Vec<(&'static str, Value)> {
    use p::calibration::*;
    use p::motion::*;
    let settings = crate::api::library::wire_settings(&featherlift_core::Thresholds::default());
    let v = |x: Result<Value, serde_json::Error>| x.unwrap_or(Value::Null);
    vec![
        (
            "Error",
            v(serde_json::to_value(p::ErrorBody::new(
                "lease_held_by_other",
                "the control lease is held by ann",
            ))),
        ),
        (
            "LoginRequest",
            json!({"username": "operator", "password": "operator-demo"}),
        ),
        ("Settings", v(serde_json::to_value(settings))),
        (
            "HeartbeatRequest",
            v(serde_json::to_value(p::lease::HeartbeatRequest::PRESS)),
        ),
        (
            "GuidingStart",
            v(serde_json::to_value(GuidingStart {
                sub_mode: GuidingSubMode::Free,
                speed_scale: Some(0.5),
            })),
        ),
        ("UnloadStart", json!({"duration_s": 30.0})),
        ("StopRequest", json!({"reason": "part touched the harness"})),
        (
            "VirtualHand",
            json!({"force_in_base_n": [20.0, 0.0, 0.0], "torque_in_base_nm": [0.0, 0.0, 0.0], "point_in_load_mm": [0.0, 0.0, 0.0], "duration_ms": 1000}),
        ),
        (
            "CalibrationStart",
            v(serde_json::to_value(CalibrationStart {
                stage: Stage::Fixture,
                pose_count: Some(8),
            })),
        ),
        (
            "CalibrationDecision",
            v(serde_json::to_value(CalibrationDecision {
                calibration_id: 7,
            })),
        ),
        (
            "LoadSpec",
            json!({"name": "cabin panel 100 kg", "kind": "payload", "mass_kg": 100.0, "com_in_tool_mm": [0.0, 0.0, 95.0], "description": ""}),
        ),
        ("MountedLoads", json!({"fixture": 1, "payload": 2})),
        (
            "AssemblyStart",
            json!({"structure_serial": "SAT-0042", "part_number": "PNL-1500", "part_serial": "SN-0007"}),
        ),
        ("AssemblyStep", json!({"text": "pins engaged"})),
        (
            "AssemblyFinish",
            json!({"result": "completed", "remarks": ""}),
        ),
        (
            "UserCreate",
            json!({"username": "ann", "password": "a long passphrase", "role": "operator"}),
        ),
        (
            "PasswordChange",
            json!({"current_password": "the current passphrase", "new_password": "a new long passphrase"}),
        ),
        (
            "PasswordReset",
            json!({"new_password": "a new long passphrase"}),
        ),
        (
            "CommandAccepted",
            json!({"mode": {"kind": "idle"}, "audit_seq": 42}),
        ),
        (
            "LeaseGrant",
            json!({"lease_id": "…", "status": {"holder": "operator", "held_by_you": true, "enabling": false, "lease_timeout_ms": 2000}}),
        ),
        (
            "LeaseStatus",
            json!({"holder": null, "held_by_you": false, "enabling": false, "lease_timeout_ms": 2000}),
        ),
        (
            "TelemetryFrame",
            json!({"description": "see featherlift_protocol::telemetry::TelemetryFrame"}),
        ),
    ]
}

fn operation(route: &RouteDoc) -> Value {
    let mut op = json!({
        "summary": route.summary,
        "description": format!("Allowed: {}.", route.roles),
        "responses": {
            "200": { "description": "OK" },
            "4XX": { "description": "Refused; nothing changed.", "content": { "application/json": { "schema": { "$ref": "#/components/schemas/Error" } } } }
        }
    });
    if let Some(name) = route.response {
        op["responses"]["200"]["content"] = json!({ "application/json": { "schema": { "$ref": format!("#/components/schemas/{name}") } } });
    }
    if let Some(name) = route.request {
        op["requestBody"] = json!({ "required": true, "content": { "application/json": { "schema": { "$ref": format!("#/components/schemas/{name}") } } } });
    }
    if route.roles != "anyone" {
        op["security"] = json!([{ "session": [] }, { "bearer": [] }]);
    }
    let params: Vec<Value> = route
        .path
        .split('/')
        .filter_map(|seg| seg.strip_prefix('{').and_then(|s| s.strip_suffix('}')))
        .map(|name| json!({ "name": name, "in": "path", "required": true, "schema": { "type": "string" } }))
        .collect();
    if !params.is_empty() {
        op["parameters"] = Value::Array(params);
    }
    op
}

/// The document for `routes`.
pub fn document(routes: &[RouteDoc]) -> Value {
    let mut paths = serde_json::Map::new();
    for route in routes {
        let entry = paths
            .entry(route.path.to_owned())
            .or_insert_with(|| json!({}));
        entry[route.method] = operation(route);
    }
    let mut schemas = serde_json::Map::new();
    for (name, example) in examples() {
        schemas.insert(name.to_owned(), json!({ "type": "object", "description": format!("featherlift_protocol type {name}"), "example": example }));
    }
    for route in routes {
        for name in route.request.iter().chain(route.response.iter()) {
            schemas.entry((*name).to_owned()).or_insert_with(|| json!({ "type": "object", "description": format!("featherlift_protocol type {name}") }));
        }
    }
    json!({
        "openapi": "3.0.3",
        "info": {
            "title": "Featherlift API",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "Force-guided, robot-assisted assembly of heavy satellite parts. Units: mm, deg, N, N·m, ms. \
                Sign in with POST /api/session; send the session cookie or `Authorization: Bearer <token>`. \
                Motion-affecting commands carry the control lease id in `x-featherlift-lease`. \
                Telemetry: WebSocket GET /api/telemetry (frames: TelemetryFrame JSON; send {\"rate_hz\": 1..=60})."
        },
        "paths": paths,
        "components": {
            "schemas": schemas,
            "securitySchemes": {
                "session": { "type": "apiKey", "in": "cookie", "name": crate::auth::SESSION_COOKIE },
                "bearer": { "type": "http", "scheme": "bearer" }
            }
        }
    })
}
