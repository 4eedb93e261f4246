//! Router-level tests: every route of the table × every role gives the documented 401/403 or
//! passes the role check; the OpenAPI document lists every route; refusals use the error
//! format; bad bodies change nothing; 100 concurrent lease requests grant exactly one.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use featherlift::routes;
use featherlift::state::AppState;
use serde_json::{Value, json};
use tower::ServiceExt;

async fn call(
    state: &AppState,
    method: &str,
    path: &str,
    token: Option<&str>,
    lease: Option<&str>,
    body: Option<Value>,
) -> (StatusCode, Value) {
    let reply = crate::common::router_call(state, method, path, token, lease, body).await;
    (reply.status, reply.body)
}

async fn token(state: &AppState, user: &str, password: &str) -> String {
    let (status, body) = call(
        state,
        "POST",
        "/api/session",
        None,
        None,
        Some(json!({"username": user, "password": password})),
    )
    .await;
    assert_eq!(status, 200, "{user}: {body}");
    body["token"].as_str().unwrap().to_owned()
}

fn allowed(roles: &str) -> Option<Vec<&'static str>> {
    Some(match roles {
        "anyone" => return None,
        "any signed-in user" => vec!["operator", "supervisor", "engineer"],
        "engineer" => vec!["engineer"],
        "engineer, supervisor" => vec!["engineer", "supervisor"],
        "the operator who opened it, supervisor, engineer" => {
            vec!["operator", "supervisor", "engineer"]
        }
        r if r.starts_with("operator") || r.starts_with("the operator") => vec!["operator"],
        other => panic!("undocumented role text {other:?}"),
    })
}

fn body_for(doc: &featherlift::api::openapi::RouteDoc) -> Option<Value> {
    doc.request.as_ref().map(|request| request.example.clone())
}

fn concrete(path: &str) -> String {
    path.replace("{id}", "1").replace("{username}", "nobody")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_route_and_role_matches_the_documented_permissions() {
    let (running, _dir) = crate::common::start("roles", &[]).await;
    let state = running.state.clone();
    let document = featherlift::api::openapi::document(&routes::docs());
    let mut tokens = std::collections::HashMap::new();
    for role in ["operator", "supervisor", "engineer"] {
        tokens.insert(role, token(&state, role, &format!("{role}-demo")).await);
    }
    let (_, grant) = call(
        &state,
        "POST",
        "/api/lease",
        Some(&tokens["operator"]),
        None,
        None,
    )
    .await;
    let lease = grant["lease_id"].as_str().unwrap().to_owned();
    let (_, _) = call(
        &state,
        "POST",
        "/api/assembly/start",
        Some(&tokens["operator"]),
        None,
        Some(json!({"structure_serial": "S", "part_number": "P", "part_serial": "1"})),
    )
    .await;
    let mut checked = 0;
    for doc in routes::docs() {
        assert!(
            document["paths"][doc.path][doc.method].is_object(),
            "{} {} missing from OpenAPI",
            doc.method,
            doc.path
        );
        let method = doc.method.to_uppercase();
        let path = concrete(doc.path);
        let body = body_for(&doc);
        let (anon, _) = call(&state, &method, &path, None, None, body.clone()).await;
        assert_ne!(anon, StatusCode::NOT_FOUND, "{method} {path} is not routed");
        assert_ne!(
            anon,
            StatusCode::METHOD_NOT_ALLOWED,
            "{method} {path} is not routed"
        );
        let Some(roles) = allowed(doc.roles) else {
            assert_ne!(anon, StatusCode::UNAUTHORIZED, "{method} {path} is public");
            continue;
        };
        assert_eq!(
            anon,
            StatusCode::UNAUTHORIZED,
            "{method} {path} without a session"
        );
        for role in ["operator", "supervisor", "engineer"] {
            let token = if doc.path == "/api/session" && doc.method == "delete" {
                self::token(&state, role, &format!("{role}-demo")).await
            } else {
                tokens[role].clone()
            };
            let (status, answer) = call(
                &state,
                &method,
                &path,
                Some(&token),
                Some(&lease),
                body.clone(),
            )
            .await;
            if roles.contains(&role) {
                // A permitted role may still be refused 403 for what it sent (the example's
                // current password is nobody's), never with the role refusal's code.
                assert!(
                    status != StatusCode::UNAUTHORIZED && answer["error"]["code"] != "forbidden",
                    "{role} {method} {path}: {status} {answer}"
                );
            } else {
                assert_eq!(
                    status,
                    StatusCode::FORBIDDEN,
                    "{role} {method} {path}: {answer}"
                );
                assert_eq!(answer["error"]["code"], "forbidden", "{answer}");
                assert!(answer["error"]["message"].as_str().unwrap().contains(role));
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_supervisor_never_holds_the_lease_and_stop_always_works() {
    let (running, _dir) = crate::common::start("supervisor", &[]).await;
    let state = running.state.clone();
    let supervisor = token(&state, "supervisor", "supervisor-demo").await;
    let (status, body) = call(&state, "POST", "/api/lease", Some(&supervisor), None, None).await;
    assert_eq!(status, 403, "{body}");
    assert!(state.lease.current().is_none());
    let (status, body) = call(
        &state,
        "POST",
        "/api/stop",
        Some(&supervisor),
        None,
        Some(json!({"reason": "test"})),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(body["mode"]["kind"], "protective_stop");
    // Everyone watching sees who asked for the stop.
    let (status, frame) = call(&state, "GET", "/api/state", Some(&supervisor), None, None).await;
    assert_eq!(status, 200);
    assert_eq!(frame["mode"]["cause"]["code"], "requested", "{frame}");
    assert_eq!(
        frame["mode"]["cause"]["by"], "supervisor (supervisor)",
        "{frame}"
    );
    assert_eq!(
        frame["last_stop"]["by"], "supervisor (supervisor)",
        "{frame}"
    );
    let (status, _) = call(&state, "POST", "/api/stop", Some(&supervisor), None, None).await;
    assert_eq!(status, 200, "a stop without a body works too");
    let (status, body) = call(&state, "GET", "/api/audit", Some(&supervisor), None, None).await;
    assert_eq!(status, 200);
    assert!(
        body.as_array()
            .unwrap()
            .iter()
            .any(|r| r["event"] == "protective_stop" && r["username"] == "supervisor")
    );
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_bodies_are_refused_and_change_nothing() {
    let (running, _dir) = crate::common::start("bodies", &[]).await;
    let state = running.state.clone();
    let engineer = token(&state, "engineer", "engineer-demo").await;
    let (_, before) = call(&state, "GET", "/api/settings", Some(&engineer), None, None).await;
    let mut bad_range = before.clone();
    bad_range["force_min_n"] = json!(40.0);
    let mut fast = before.clone();
    fast["linear_speed_max_mm_per_s"] = json!(400.0);
    let mut extra = before.clone();
    extra["limits"] = json!(1);
    let cases: Vec<(String, StatusCode, &str)> = vec![
        (
            "{not json".into(),
            StatusCode::BAD_REQUEST,
            "malformed_body",
        ),
        (
            r#"{"force_min_n": 1e999}"#.into(),
            StatusCode::BAD_REQUEST,
            "malformed_body",
        ),
        (
            r#"{"force_min_n": NaN}"#.into(),
            StatusCode::BAD_REQUEST,
            "malformed_body",
        ),
        (extra.to_string(), StatusCode::BAD_REQUEST, "malformed_body"),
        (
            bad_range.to_string(),
            StatusCode::BAD_REQUEST,
            "invalid_value",
        ),
        (
            fast.to_string(),
            StatusCode::BAD_REQUEST,
            "outside_safety_bounds",
        ),
        (
            format!("{{\"pad\": \"{}\"}}", "x".repeat(100_000)),
            StatusCode::PAYLOAD_TOO_LARGE,
            "body_too_large",
        ),
    ];
    for (body, want, code) in cases {
        let req = Request::builder()
            .method("PUT")
            .uri("/api/settings")
            .header("authorization", format!("Bearer {engineer}"))
            .header("content-type", "application/json")
            .body(Body::from(body.clone()))
            .unwrap();
        let response = featherlift::router(state.clone())
            .oneshot(req)
            .await
            .unwrap();
        assert_eq!(response.status(), want, "{}", &body[..body.len().min(80)]);
        let bytes = axum::body::to_bytes(response.into_body(), 1 << 20)
            .await
            .unwrap();
        let answer: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(answer["error"]["code"], code, "{answer}");
    }
    let (_, after) = call(&state, "GET", "/api/settings", Some(&engineer), None, None).await;
    assert_eq!(before, after, "refused bodies changed the settings");
    let (_, history) = call(
        &state,
        "GET",
        "/api/settings/history",
        Some(&engineer),
        None,
        None,
    )
    .await;
    assert_eq!(history["changes"].as_array().unwrap().len(), 0);
    let mut good = before.clone();
    good["force_min_n"] = json!(12.0);
    let (status, proposal) = call(
        &state,
        "PUT",
        "/api/settings",
        Some(&engineer),
        None,
        Some(good),
    )
    .await;
    assert_eq!(status, 202, "{proposal}");
    let confirm = json!({"proposal_id": proposal["id"], "checksum": proposal["checksum"]});
    let (status, _) = call(
        &state,
        "POST",
        "/api/settings/confirm",
        Some(&engineer),
        None,
        Some(confirm),
    )
    .await;
    assert_eq!(
        status, 200,
        "confirmed in process (the cell computer itself)"
    );
    let (_, history) = call(
        &state,
        "GET",
        "/api/settings/history",
        Some(&engineer),
        None,
        None,
    )
    .await;
    assert_eq!(history["changes"][0]["old"]["force_min_n"], 10.0);
    assert_eq!(history["changes"][0]["new"]["force_min_n"], 12.0);
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn login_is_rate_limited_and_sessions_can_be_revoked() {
    let (running, _dir) = crate::common::start("login", &[]).await;
    let state = running.state.clone();
    let mut statuses = Vec::new();
    for _ in 0..7 {
        let (status, _) = call(
            &state,
            "POST",
            "/api/session",
            None,
            None,
            Some(json!({"username": "operator", "password": "wrong"})),
        )
        .await;
        statuses.push(status.as_u16());
    }
    assert_eq!(&statuses[..5], &[401; 5]);
    assert_eq!(&statuses[5..], &[429, 429]);
    let (status, body) = call(
        &state,
        "POST",
        "/api/session",
        None,
        None,
        Some(json!({"username": "operator", "password": "operator-demo"})),
    )
    .await;
    assert_eq!(
        status, 429,
        "locked out even with the right password: {body}"
    );
    let engineer = token(&state, "engineer", "engineer-demo").await;
    let supervisor = token(&state, "supervisor", "supervisor-demo").await;
    let (status, _) = call(
        &state,
        "DELETE",
        "/api/users/supervisor",
        Some(&engineer),
        None,
        None,
    )
    .await;
    assert_eq!(status, 204);
    let (status, _) = call(&state, "GET", "/api/state", Some(&supervisor), None, None).await;
    assert_eq!(status, 401, "a disabled user's session is revoked");
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hundred_concurrent_lease_requests_grant_exactly_one() {
    let (running, _dir) = crate::common::start("lease", &[]).await;
    let state = running.state.clone();
    let engineer = token(&state, "engineer", "engineer-demo").await;
    let mut tokens = Vec::new();
    for i in 0..10 {
        let name = format!("op{i}");
        let (status, _) = call(
            &state,
            "POST",
            "/api/users",
            Some(&engineer),
            None,
            Some(json!({"username": name, "password": "operator-password", "role": "operator"})),
        )
        .await;
        assert_eq!(status, 201);
        tokens.push(token(&state, &name, "operator-password").await);
    }
    let mut tasks = Vec::new();
    for i in 0..100 {
        let (state, token) = (state.clone(), tokens[i % 10].clone());
        tasks.push(tokio::spawn(async move {
            call(&state, "POST", "/api/lease", Some(&token), None, None).await
        }));
    }
    let mut holders = std::collections::HashSet::new();
    let mut refused = 0;
    for task in tasks {
        let (status, body) = task.await.unwrap();
        match status.as_u16() {
            200 => {
                holders.insert(body["status"]["holder"].as_str().unwrap().to_owned());
            }
            409 => {
                assert_eq!(body["error"]["code"], "lease_held_by_other");
                refused += 1;
            }
            other => panic!("{other}: {body}"),
        }
    }
    assert_eq!(holders.len(), 1, "exactly one holder: {holders:?}");
    assert!(refused >= 90, "{refused}");
    running.shutdown().await;
}
