//! The OpenAPI document as a contract: it parses as OpenAPI 3.1 and documents every route of the
//! table with its statuses, typed path parameters and the lease header; every answer the server
//! on the simulated cell gives (every GET, the WebSocket's frames, and POSTs with their
//! documented examples) validates against the schema the document gives for its status; a
//! path id that is not an integer answers the JSON error shape.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers: a failure should fail the test"
)]

mod common;

#[path = "openapi/contract.rs"]
mod contract;

use contract::{Contract, standalone};
use featherlift::api::openapi::document;
use featherlift::routes;
use serde_json::{Value, json};
use std::collections::HashSet;

fn operation<'a>(doc: &'a Value, method: &str, path: &str) -> &'a Value {
    &doc["paths"][path][method]
}

#[test]
fn the_document_is_openapi_3_1_with_every_route_its_statuses_and_types() {
    let doc = document(&routes::docs());
    assert_eq!(doc["openapi"], "3.1.0");
    serde_json::from_value::<utoipa::openapi::OpenApi>(doc.clone())
        .expect("an OpenAPI 3.1 document");
    let mut operation_ids = HashSet::new();
    for route in routes::docs() {
        let name = format!("{} {}", route.method, route.path);
        let op = operation(&doc, route.method, route.path);
        assert!(op.is_object(), "{name} missing");
        assert!(
            operation_ids.insert(route.operation_id),
            "{name}: operationId repeated"
        );
        assert_eq!(op["operationId"], route.operation_id, "{name}");
        assert_eq!(op["tags"], json!([route.tag]), "{name}");
        assert!(!route.tag.is_empty() && !route.summary.is_empty(), "{name}");
        let mut documented: Vec<String> = op["responses"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        let mut declared: Vec<String> = route.statuses().iter().map(u16::to_string).collect();
        documented.sort();
        declared.sort();
        assert_eq!(documented, declared, "{name}");
        for status in &route.errors {
            let schema =
                &op["responses"][status.to_string()]["content"]["application/json"]["schema"];
            assert_eq!(
                schema["$ref"], "#/components/schemas/ErrorBody",
                "{name} {status}"
            );
        }
        let params = op["parameters"].as_array().cloned().unwrap_or_default();
        let in_path: Vec<&str> = route
            .path
            .split('/')
            .filter_map(|s| s.strip_prefix('{').and_then(|s| s.strip_suffix('}')))
            .collect();
        for segment in &in_path {
            assert!(
                params
                    .iter()
                    .any(|p| p["in"] == "path" && p["name"] == *segment && p["required"] == true),
                "{name}: path parameter {segment} undeclared"
            );
        }
        let lease = params.iter().any(|p| {
            p["in"] == "header" && p["name"] == "x-featherlift-lease" && p["required"] == true
        });
        assert_eq!(lease, route.lease, "{name}: lease header");
        if let Some(request) = &route.request {
            let schema = &op["requestBody"]["content"]["application/json"]["schema"];
            let errors = Contract::errors(&doc, schema, &request.example);
            assert!(
                errors.is_empty(),
                "{name}: its example does not fit its schema: {errors:?}"
            );
        }
    }
    let operations: usize = doc["paths"]
        .as_object()
        .unwrap()
        .values()
        .map(|p| p.as_object().unwrap().len())
        .sum();
    assert_eq!(
        operations,
        routes::docs().len(),
        "an operation that is not in the route table"
    );
    for (path, param) in [("/api/assembly/{id}", "id"), ("/api/loads/{id}", "id")] {
        let method = if path.starts_with("/api/loads") {
            "put"
        } else {
            "get"
        };
        let params = operation(&doc, method, path)["parameters"]
            .as_array()
            .unwrap()
            .clone();
        let p = params.iter().find(|p| p["name"] == param).unwrap();
        assert_eq!(p["schema"]["type"], "integer", "{path}");
    }
    let audit = &operation(&doc, "get", "/api/audit")["responses"]["200"]["content"]["application/json"]
        ["schema"];
    assert_eq!(audit["type"], "array");
    assert!(operation(&doc, "post", "/api/loads")["responses"]["201"].is_object());
    assert!(operation(&doc, "post", "/api/users")["responses"]["201"].is_object());
    assert!(operation(&doc, "delete", "/api/lease")["responses"]["204"].is_object());
    assert!(operation(&doc, "post", "/api/session")["responses"]["429"].is_object());
    let ws = &operation(&doc, "get", "/api/telemetry")["responses"];
    assert!(ws["200"].is_null());
    assert_eq!(
        ws["101"]["x-websocket-messages"]["server"]["$ref"],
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_answer_of_the_simulated_cell_matches_its_documented_schema() {
    let (running, _dir) = common::start("openapi-contract", &[]).await;
    let mut c = Contract::start(&running.url()).await;
    let operator = c.login("operator").await;
    let supervisor = c.login("supervisor").await;
    let engineer = c.login("engineer").await;

    let (status, load) = c
        .example("post", "/api/loads", "/api/loads", Some(&engineer), None)
        .await;
    assert_eq!(status, 201, "{load}");
    let load_path = format!("/api/loads/{}", load["id"]);
    c.example("put", "/api/loads/{id}", &load_path, Some(&engineer), None)
        .await;
    c.example(
        "put",
        "/api/settings",
        "/api/settings",
        Some(&engineer),
        None,
    )
    .await;
    let (status, _) = c
        .example("post", "/api/users", "/api/users", Some(&engineer), None)
        .await;
    assert_eq!(status, 201);
    let (status, grant) = c
        .call(
            "post",
            "/api/lease",
            "/api/lease",
            Some(&operator),
            None,
            None,
        )
        .await;
    assert_eq!(status, 200, "{grant}");
    let lease = grant["lease_id"].as_str().unwrap().to_owned();
    c.example(
        "post",
        "/api/lease/heartbeat",
        "/api/lease/heartbeat",
        Some(&operator),
        Some(&lease),
    )
    .await;
    let (status, ack) = c
        .example(
            "post",
            "/api/assembly/start",
            "/api/assembly/start",
            Some(&operator),
            None,
        )
        .await;
    assert_eq!(status, 200, "{ack}");
    let record = format!("/api/assembly/{}", ack["id"]);
    let steps = format!("{record}/steps");
    c.example(
        "post",
        "/api/assembly/{id}/steps",
        &steps,
        Some(&operator),
        None,
    )
    .await;
    let (status, stopped) = c
        .example("post", "/api/stop", "/api/stop", Some(&supervisor), None)
        .await;
    assert_eq!(status, 200, "{stopped}");

    let tokens = [operator.as_str(), supervisor.as_str(), engineer.as_str()];
    let gets: Vec<_> = routes::docs()
        .into_iter()
        .filter(|r| r.method == "get")
        .collect();
    for route in &gets {
        let path = route.path.replace("{id}", &ack["id"].to_string());
        let token = contract::token_for(route.roles, tokens);
        c.call("get", route.path, &path, token, None, None).await;
    }
    c.telemetry(&operator).await;
    // Every other route once, with its documented example, as a role that may call it: whatever
    // the cell answers (done, or refused in the state the earlier calls left) must be a
    // documented status with its documented body.
    let at_the_end = ["/api/session", "/api/lease"];
    for route in routes::docs() {
        if route.method == "get" || at_the_end.contains(&route.path) {
            continue;
        }
        let id = if route.path.starts_with("/api/loads") {
            &load["id"]
        } else {
            &ack["id"]
        };
        let path = route
            .path
            .replace("{id}", &id.to_string())
            .replace("{username}", "ann");
        let body = route.request.as_ref().map(|r| r.example.clone());
        let token = contract::token_for(route.roles, tokens);
        c.call(route.method, route.path, &path, token, Some(&lease), body)
            .await;
    }
    c.call(
        "get",
        "/api/assembly/{id}",
        "/api/assembly/abc",
        Some(&operator),
        None,
        None,
    )
    .await;
    let (status, _) = c
        .call(
            "delete",
            "/api/lease",
            "/api/lease",
            Some(&operator),
            Some(&lease),
            None,
        )
        .await;
    assert_eq!(status, 204);
    let (status, _) = c
        .call(
            "delete",
            "/api/session",
            "/api/session",
            Some(&engineer),
            None,
            None,
        )
        .await;
    assert_eq!(status, 204);

    let called = c.called();
    for route in &gets {
        assert!(
            called.contains(&("get".to_owned(), route.path.to_owned())),
            "{} not called",
            route.path
        );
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
    let (running, _dir) = common::start("openapi-path", &[]).await;
    let state = running.state.clone();
    let login = |user: &'static str| {
        let state = state.clone();
        async move {
            let body = json!({"username": user, "password": format!("{user}-demo")});
            let reply =
                common::router_call(&state, "POST", "/api/session", None, None, Some(body)).await;
            reply.body["token"].as_str().unwrap().to_owned()
        }
    };
    let operator = login("operator").await;
    let engineer = login("engineer").await;
    let reply = common::router_call(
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
        let reply = common::router_call(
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
    let reply = common::router_call(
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
