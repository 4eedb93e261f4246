//! The OpenAPI document as a contract: it parses as OpenAPI 3.1 and documents every route of the
//! table with its statuses, typed path parameters and the lease header; every answer the server
//! on the simulated cell gives (every GET, the WebSocket's frames, and POSTs with their
//! documented examples) validates against the schema the document gives for its status; a
//! path id that is not an integer answers the JSON error shape.

#[path = "../openapi/contract.rs"]
mod contract;

use contract::{Callers, Contract, standalone};
use featherlift::api::openapi::{RouteDoc, document};
use featherlift::routes;
use serde_json::{Value, json};
use std::collections::HashSet;

fn operation<'a>(doc: &'a Value, method: &str, path: &str) -> &'a Value {
    &doc["paths"][path][method]
}

/// Checks one route's operation in `doc` against its [`RouteDoc`].
fn check_operation(doc: &Value, route: &RouteDoc) {
    let name = format!("{} {}", route.method, route.path);
    let op = operation(doc, route.method, route.path);
    assert!(op.is_object(), "{name} missing");
    assert_eq!(op["operationId"], route.operation_id, "{name}");
    assert_eq!(op["tags"], json!([route.tag]), "{name}");
    assert!(!route.tag.is_empty() && !route.summary.is_empty(), "{name}");
    let responses = op["responses"].as_object().unwrap();
    let mut documented: Vec<&String> = responses.keys().collect();
    let mut declared: Vec<String> = route.statuses().iter().map(u16::to_string).collect();
    documented.sort();
    declared.sort();
    assert_eq!(documented, declared.iter().collect::<Vec<_>>(), "{name}");
    for status in &route.errors {
        let content = &responses[&status.to_string()]["content"]["application/json"];
        assert_eq!(
            content["schema"]["$ref"], "#/components/schemas/ErrorBody",
            "{name} {status}"
        );
    }
    let params = op["parameters"].as_array().cloned().unwrap_or_default();
    let declares = |place: &str, name: &str| {
        params
            .iter()
            .any(|p| p["in"] == place && p["name"] == name && p["required"] == true)
    };
    for segment in route.path.split('/') {
        if let Some(param) = segment.strip_prefix('{').and_then(|s| s.strip_suffix('}')) {
            assert!(
                declares("path", param),
                "{name}: path parameter {param} undeclared"
            );
        }
    }
    assert_eq!(
        declares("header", "x-featherlift-lease"),
        route.lease,
        "{name}: lease header"
    );
    if let Some(request) = &route.request {
        let schema = &op["requestBody"]["content"]["application/json"]["schema"];
        let errors = Contract::errors(doc, schema, &request.example);
        assert!(
            errors.is_empty(),
            "{name}: its example does not fit its schema: {errors:?}"
        );
    }
}

#[test]
fn the_document_is_openapi_3_1_with_every_route_its_statuses_and_types() {
    let doc = document(&routes::docs());
    assert_eq!(doc["openapi"], "3.1.0");
    serde_json::from_value::<utoipa::openapi::OpenApi>(doc.clone())
        .expect("an OpenAPI 3.1 document");
    let mut operation_ids = HashSet::new();
    for route in routes::docs() {
        check_operation(&doc, &route);
        assert!(
            operation_ids.insert(route.operation_id),
            "{} repeated",
            route.operation_id
        );
    }
    let paths = doc["paths"].as_object().unwrap();
    let operations: usize = paths.values().map(|p| p.as_object().unwrap().len()).sum();
    assert_eq!(
        operations,
        routes::docs().len(),
        "an operation not in the route table"
    );
    for (method, path) in [("get", "/api/assembly/{id}"), ("put", "/api/loads/{id}")] {
        let params = operation(&doc, method, path)["parameters"]
            .as_array()
            .unwrap()
            .clone();
        let id = params.iter().find(|p| p["name"] == "id").unwrap();
        assert_eq!(id["schema"]["type"], "integer", "{path}");
    }
    let answer = |method: &str, path: &str, status: &str| {
        operation(&doc, method, path)["responses"][status].clone()
    };
    let audit = answer("get", "/api/audit", "200");
    assert_eq!(
        audit["content"]["application/json"]["schema"]["type"],
        "array"
    );
    assert!(answer("post", "/api/loads", "201").is_object());
    assert!(answer("post", "/api/users", "201").is_object());
    assert!(answer("delete", "/api/lease", "204").is_object());
    assert!(answer("post", "/api/session", "429").is_object());
    assert!(answer("get", "/api/telemetry", "200").is_null());
    assert_eq!(
        answer("get", "/api/telemetry", "101")["x-websocket-messages"]["server"]["$ref"],
        "#/components/schemas/TelemetryFrame"
    );
}

#[test]
fn every_component_schema_is_a_json_schema_with_content_and_every_ref_resolves() {
    let doc = document(&routes::docs());
    let schemas = doc["components"]["schemas"].as_object().unwrap();
    assert!(schemas.len() > 40, "{} schemas", schemas.len());
    for (name, schema) in schemas {
        assert!(
            jsonschema::meta::is_valid(schema),
            "{name} is not a JSON Schema"
        );
        let has_content = ["properties", "oneOf", "anyOf", "allOf", "enum", "items"]
            .iter()
            .any(|k| schema.get(*k).is_some());
        assert!(has_content, "{name} says nothing: {schema}");
        let reference = json!({ "$ref": format!("#/components/schemas/{name}") });
        jsonschema::validator_for(&standalone(&doc, &reference))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let text = doc.to_string();
    for piece in text.split("\"$ref\":\"").skip(1) {
        let target = piece.split('"').next().unwrap();
        let name = target.strip_prefix("#/components/schemas/").expect(target);
        assert!(schemas.contains_key(name), "dangling $ref {target}");
    }
}

/// The documented POST and PUT examples that leave records behind; answers the load's and the
/// assembly record's ids.
async fn post_examples(c: &mut Contract, who: &mut Callers) -> (Value, Value) {
    let (status, load) = c
        .example("post /api/loads", "/api/loads", who.engineer())
        .await;
    assert_eq!(status, 201, "{load}");
    let path = format!("/api/loads/{}", load["id"]);
    c.example("put /api/loads/{id}", &path, who.engineer())
        .await;
    c.example("put /api/settings", "/api/settings", who.engineer())
        .await;
    let (status, _) = c
        .example("post /api/users", "/api/users", who.engineer())
        .await;
    assert_eq!(status, 201);
    let (status, grant) = c
        .call("post /api/lease", "/api/lease", who.operator(), None)
        .await;
    assert_eq!(status, 200, "{grant}");
    who.lease = grant["lease_id"].as_str().unwrap().to_owned();
    c.example(
        "post /api/lease/heartbeat",
        "/api/lease/heartbeat",
        who.holder(),
    )
    .await;
    let (status, ack) = c
        .example(
            "post /api/assembly/start",
            "/api/assembly/start",
            who.operator(),
        )
        .await;
    assert_eq!(status, 200, "{ack}");
    let steps = format!("/api/assembly/{}/steps", ack["id"]);
    c.example("post /api/assembly/{id}/steps", &steps, who.operator())
        .await;
    let (status, stopped) = c
        .example("post /api/stop", "/api/stop", who.supervisor())
        .await;
    assert_eq!(status, 200, "{stopped}");
    (load["id"].clone(), ack["id"].clone())
}

/// Every route but sign-out and the lease once, with its documented example, as a role that may
/// call it: whatever the cell answers (done, or refused in the state the earlier calls left)
/// must be a documented status with its documented body.
async fn every_route(c: &mut Contract, who: &Callers, load_id: &Value, record_id: &Value) {
    for route in routes::docs() {
        if ["/api/session", "/api/lease"].contains(&route.path) {
            continue;
        }
        let id = if route.path.starts_with("/api/loads") {
            load_id
        } else {
            record_id
        };
        let path = route
            .path
            .replace("{id}", &id.to_string())
            .replace("{username}", "ann");
        let body = route.request.as_ref().map(|r| r.example.clone());
        let operation = format!("{} {}", route.method, route.path);
        c.call(&operation, &path, who.for_roles(route.roles), body)
            .await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_answer_of_the_simulated_cell_matches_its_documented_schema() {
    let (running, _dir) = crate::common::start("openapi-contract", &[]).await;
    let mut c = Contract::start(&running.url()).await;
    let mut who = Callers {
        operator: c.login("operator").await,
        supervisor: c.login("supervisor").await,
        engineer: c.login("engineer").await,
        lease: String::new(),
    };
    let (load_id, record_id) = post_examples(&mut c, &mut who).await;
    let gets: Vec<RouteDoc> = routes::docs()
        .into_iter()
        .filter(|r| r.method == "get")
        .collect();
    for route in &gets {
        let path = route.path.replace("{id}", &record_id.to_string());
        c.call(
            &format!("get {}", route.path),
            &path,
            who.for_roles(route.roles),
            None,
        )
        .await;
    }
    c.telemetry(&who.operator).await;
    c.call(
        "get /api/assembly/{id}",
        "/api/assembly/abc",
        who.operator(),
        None,
    )
    .await;
    every_route(&mut c, &who, &load_id, &record_id).await;
    let (status, _) = c
        .call("delete /api/lease", "/api/lease", who.holder(), None)
        .await;
    assert_eq!(status, 204);
    let (status, _) = c
        .call("delete /api/session", "/api/session", who.engineer(), None)
        .await;
    assert_eq!(status, 204);
    for route in &gets {
        let called = c
            .called()
            .contains(&("get".to_owned(), route.path.to_owned()));
        assert!(called, "{} not called", route.path);
    }
    println!("{} answers checked, by status: {:?}", c.checked, c.statuses);
    assert!(
        c.failures.is_empty(),
        "{} failures:\n{}",
        c.failures.len(),
        c.failures.join("\n")
    );
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_path_id_that_is_not_an_integer_answers_the_json_error_shape() {
    let (running, _dir) = crate::common::start("openapi-path", &[]).await;
    let state = running.state.clone();
    let login = |user: &'static str| {
        let state = state.clone();
        async move {
            let body = json!({"username": user, "password": format!("{user}-demo")});
            let reply =
                crate::common::router_call(&state, "POST", "/api/session", None, None, Some(body))
                    .await;
            reply.body["token"].as_str().unwrap().to_owned()
        }
    };
    let operator = login("operator").await;
    let engineer = login("engineer").await;
    let reply = crate::common::router_call(
        &state,
        "GET",
        "/api/assembly/abc",
        Some(&operator),
        None,
        None,
    )
    .await;
    assert_eq!(reply.status, 400);
    assert_eq!(reply.content_type.as_deref(), Some("application/json"));
    assert_eq!(
        reply.body["error"]["code"], "invalid_path",
        "{}",
        reply.body
    );
    let message = reply.body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("id") && message.contains("\"abc\"") && message.contains("integer"),
        "{message}"
    );
    let spec =
        json!({"name": "x", "kind": "fixture", "mass_kg": 1.0, "com_in_tool_mm": [0.0, 0.0, 0.0]});
    for path in ["/api/loads/-1", "/api/loads/1.5", "/api/loads/4294967296"] {
        let reply = crate::common::router_call(
            &state,
            "PUT",
            path,
            Some(&engineer),
            None,
            Some(spec.clone()),
        )
        .await;
        assert_eq!(reply.status, 400, "{path}");
        assert_eq!(
            reply.body["error"]["code"], "invalid_path",
            "{path}: {}",
            reply.body
        );
    }
    let reply = crate::common::router_call(
        &state,
        "GET",
        "/api/assembly/99999",
        Some(&operator),
        None,
        None,
    )
    .await;
    assert_eq!(
        reply.status, 404,
        "an integer id that names nothing is not found"
    );
    running.shutdown().await;
}
