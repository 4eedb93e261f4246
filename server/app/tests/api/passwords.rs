//! Passwords over real HTTP on 127.0.0.1: a signed-in user changes their own password (a wrong
//! current password is refused 403 `bad_credentials`, a short or name-like new one 400 naming
//! the field and the rule, and neither changes anything; after the change only the new password
//! signs in and the user's other sessions are signed out), and an engineer resets a user's
//! password (only an engineer; it signs out the user's sessions, releases their lease and
//! enables a disabled account again). Both are audited without the passwords.

use crate::common::operator::Api;
use serde_json::{Value, json};

/// A sign-in's status (no assertion).
async fn login_status(url: &str, user: &str, password: &str) -> u16 {
    reqwest::Client::new()
        .post(format!("{url}/api/session"))
        .json(&json!({ "username": user, "password": password }))
        .send()
        .await
        .unwrap()
        .status()
        .as_u16()
}

async fn change(api: &Api, current: &str, new: &str) -> (u16, Value) {
    api.send(
        reqwest::Method::PUT,
        "/api/session/password",
        Some(json!({ "current_password": current, "new_password": new })),
    )
    .await
}

async fn reset(api: &Api, user: &str, new: &str) -> (u16, Value) {
    api.post(
        &format!("/api/users/{user}/password"),
        Some(json!({ "new_password": new })),
    )
    .await
}

/// The status of `GET /api/session` with `api`'s token (401 once it is signed out).
async fn session_status(api: &Api) -> u16 {
    api.send(reqwest::Method::GET, "/api/session", None).await.0
}

/// The audit rows of `event`.
async fn audit_rows(eng: &Api, event: &str) -> Vec<Value> {
    let rows = eng.get("/api/audit").await;
    rows.as_array()
        .unwrap()
        .iter()
        .filter(|r| r["event"] == event)
        .cloned()
        .collect()
}

fn assert_refused(status: u16, body: &Value, want: u16, code: &str, words: &[&str]) {
    assert_eq!(status, want, "{body}");
    assert_eq!(body["error"]["code"], code, "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    for w in words {
        assert!(message.contains(w), "{w:?} not in {message:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_user_changes_their_password_and_only_the_new_one_signs_in() {
    let (running, _dir) = crate::common::start("password-change", &[]).await;
    let url = running.url();
    let op = Api::login(&url, "operator", "operator-demo").await;
    let elsewhere = Api::login(&url, "operator", "operator-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    let new = "a new long passphrase";

    let (status, body) = change(&op, "not-my-password", new).await;
    assert_refused(status, &body, 403, "bad_credentials", &["current_password"]);
    let (status, body) = change(&op, "operator-demo", "short-one").await;
    assert_refused(
        status,
        &body,
        400,
        "invalid_value",
        &["new_password", "at least 10 characters", "it has 9"],
    );
    let (status, body) = eng
        .post(
            "/api/users",
            Some(json!({"username": "technician", "password": "Technician", "role": "operator"})),
        )
        .await;
    assert_refused(
        status,
        &body,
        400,
        "invalid_value",
        &["password", "must not be the user name"],
    );
    assert_eq!(
        login_status(&url, "operator", "operator-demo").await,
        200,
        "refused changes change nothing"
    );
    assert_eq!(session_status(&elsewhere).await, 200);

    let (status, body) = change(&op, "operator-demo", new).await;
    assert_eq!(status, 204, "{body}");
    assert_eq!(login_status(&url, "operator", "operator-demo").await, 401);
    assert_eq!(login_status(&url, "operator", new).await, 200);
    assert_eq!(
        session_status(&op).await,
        200,
        "the session that changed it"
    );
    assert_eq!(
        session_status(&elsewhere).await,
        401,
        "the user's other session is signed out"
    );

    let rows = audit_rows(&eng, "password_change").await;
    let results: Vec<&str> = rows.iter().map(|r| r["result"].as_str().unwrap()).collect();
    assert_eq!(results, ["ok", "refused:bad_credentials"], "{rows:?}");
    assert!(rows.iter().all(|r| r["username"] == "operator"), "{rows:?}");
    let trail = eng.get("/api/audit").await.to_string();
    for secret in [new, "not-my-password", "short-one"] {
        assert!(!trail.contains(secret), "the audit holds {secret:?}");
    }
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_engineer_resets_a_password_ending_sessions_and_re_enabling_the_user() {
    let (running, _dir) = crate::common::start("password-reset", &[]).await;
    let url = running.url();
    let mut op = Api::login(&url, "operator", "operator-demo").await;
    let sup = Api::login(&url, "supervisor", "supervisor-demo").await;
    let eng = Api::login(&url, "engineer", "engineer-demo").await;
    op.acquire_lease().await;
    let first = "first new passphrase";

    for (api, role) in [(&op, "operator"), (&sup, "supervisor")] {
        let (status, body) = reset(api, "operator", first).await;
        assert_refused(status, &body, 403, "forbidden", &[role, "reset passwords"]);
    }
    let (status, body) = reset(&eng, "operator", "short").await;
    assert_refused(
        status,
        &body,
        400,
        "invalid_value",
        &["new_password", "at least 10 characters"],
    );
    let (status, body) = reset(&eng, "nobody", first).await;
    assert_refused(status, &body, 404, "not_found", &["user nobody"]);
    assert_eq!(session_status(&op).await, 200, "refusals change nothing");
    assert_eq!(op.get("/api/lease").await["holder"], "operator");

    let (status, body) = reset(&eng, "operator", first).await;
    assert_eq!(status, 204, "{body}");
    assert_eq!(session_status(&op).await, 401, "the old session is revoked");
    assert!(
        eng.get("/api/lease").await["holder"].is_null(),
        "its lease ended"
    );
    assert_eq!(login_status(&url, "operator", "operator-demo").await, 401);
    assert_eq!(login_status(&url, "operator", first).await, 200);
    assert_eq!(
        session_status(&eng).await,
        200,
        "the engineer stays signed in"
    );

    let (status, body) = eng
        .send(reqwest::Method::DELETE, "/api/users/operator", None)
        .await;
    assert_eq!(status, 204, "{body}");
    assert_eq!(login_status(&url, "operator", first).await, 401, "disabled");
    let second = "second new passphrase";
    let (status, body) = reset(&eng, "operator", second).await;
    assert_eq!(status, 204, "{body}");
    assert_eq!(
        login_status(&url, "operator", second).await,
        200,
        "enabled again"
    );

    let rows = audit_rows(&eng, "user_password_reset").await;
    let details: Vec<Value> = rows
        .iter()
        .map(|r| serde_json::from_str(r["detail"].as_str().unwrap()).unwrap())
        .collect();
    assert_eq!(
        details,
        [
            json!({"username": "operator", "re_enabled": true}),
            json!({"username": "operator", "re_enabled": false}),
        ],
        "newest first: {rows:?}"
    );
    assert!(rows.iter().all(|r| r["username"] == "engineer"), "{rows:?}");
    let trail = eng.get("/api/audit").await.to_string();
    assert!(!trail.contains(first) && !trail.contains(second));
    running.shutdown().await;
}
