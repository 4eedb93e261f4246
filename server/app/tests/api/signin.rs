//! Sign-in over the wire, against the `featherlift` binary: parallel wrong passwords are
//! counted one by one (locked after `auth.login_max_failures`), parallel logins keep the
//! process's memory bounded (hashes capped, excess refused with `too_many_logins`), a lockout
//! never blocks STOP, a supervisor's telemetry socket keeps the session alive, a session that
//! went idle may still STOP, demo accounts stay off on a reused store, and the first engineer's
//! generated password and the database are owner-only files.

use crate::common::spawned::{Spawned, audit_rows, command};
use futures_util::StreamExt;
use serde_json::{Value, json};
use std::time::Duration;

async fn try_login(
    client: &reqwest::Client,
    url: &str,
    user: &str,
    password: &str,
) -> (u16, Value) {
    let response = client
        .post(format!("{url}/api/session"))
        .json(&json!({ "username": user, "password": password }))
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

/// `n` logins at once; their (status, error code) pairs.
async fn parallel_logins(
    url: &str,
    n: usize,
    user: impl Fn(usize) -> String,
) -> Vec<(u16, String)> {
    let client = reqwest::Client::new();
    let tasks: Vec<_> = (0..n)
        .map(|i| {
            let (client, url, user) = (client.clone(), url.to_owned(), user(i));
            tokio::spawn(async move {
                let (status, body) = try_login(&client, &url, &user, "wrong-password-1").await;
                (
                    status,
                    body["error"]["code"].as_str().unwrap_or("").to_owned(),
                )
            })
        })
        .collect();
    let mut out = Vec::new();
    for t in tasks {
        out.push(t.await.unwrap());
    }
    out
}

fn count(results: &[(u16, String)], status: u16, code: &str) -> usize {
    results
        .iter()
        .filter(|(s, c)| *s == status && c == code)
        .count()
}

async fn stop(client: &reqwest::Client, url: &str, token: &str) -> u16 {
    client
        .post(format!("{url}/api/stop"))
        .bearer_auth(token)
        .json(&json!({ "reason": "test" }))
        .send()
        .await
        .unwrap()
        .status()
        .as_u16()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sixteen_parallel_wrong_passwords_count_as_sixteen_and_stop_still_works() {
    let dir = crate::common::temp_dir("signin-16");
    let mut cmd = command(&dir);
    cmd.env("FEATHERLIFT_AUTH_LOGIN_CONCURRENT_HASHES", "16");
    let server = Spawned::start(cmd);
    let client = reqwest::Client::new();
    let admin = crate::common::login(&client, &server.url, "admin", "binary-test-password").await;
    let results = parallel_logins(&server.url, 16, |_| "admin".into()).await;
    assert_eq!(count(&results, 401, "bad_credentials"), 5, "{results:?}");
    assert_eq!(count(&results, 429, "too_many_attempts"), 11, "{results:?}");
    let (status, body) = try_login(&client, &server.url, "admin", "binary-test-password").await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (429, Some("too_many_attempts")),
        "locked: {body}"
    );
    assert_eq!(
        stop(&client, &server.url, &admin).await,
        200,
        "a lockout never blocks STOP"
    );
    server.terminate();
    let refused = audit_rows(&dir.join("bin.db"))
        .into_iter()
        .filter(|r| r.1 == "login" && r.2 == "refused:bad_credentials")
        .count();
    assert_eq!(refused, 5);
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn parallel_logins_of_unknown_users_keep_memory_bounded() {
    let dir = crate::common::temp_dir("signin-rss");
    let mut cmd = command(&dir);
    cmd.env("FEATHERLIFT_AUTH_LOGIN_MAX_FAILURES", "100");
    let server = Spawned::start(cmd);
    let client = reqwest::Client::new();
    crate::common::login(&client, &server.url, "admin", "binary-test-password").await;
    let rss_before_kib = server.status_kib("VmRSS");
    let mut busy = 0;
    let mut checked = 0;
    for round in 0..4 {
        let results = parallel_logins(&server.url, 32, |i| {
            format!("nobody-{round}-{i}-{}", "x".repeat(i * 100))
        })
        .await;
        busy += count(&results, 429, "too_many_logins");
        checked += count(&results, 401, "bad_credentials");
        assert_eq!(
            count(&results, 429, "too_many_logins") + count(&results, 401, "bad_credentials"),
            32,
            "{results:?}"
        );
    }
    let rss_after_kib = server.status_kib("VmRSS");
    let peak_kib = server.status_kib("VmHWM");
    println!(
        "RSS before {} MiB, after {} MiB, peak {} MiB; {checked} checked, {busy} refused as busy",
        rss_before_kib / 1024,
        rss_after_kib / 1024,
        peak_kib / 1024
    );
    assert!(checked >= 4 && busy > 0, "{checked} checked, {busy} busy");
    // Two hashers' buffers of about 19 MiB each (one already in use before), plus slack;
    // hashing every login at once would take about 600 MiB.
    assert!(
        peak_kib < rss_before_kib + 64 * 1024,
        "peak RSS {peak_kib} KiB from {rss_before_kib} KiB"
    );
    server.terminate();
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_watching_supervisor_stays_signed_in_and_an_idle_session_may_still_stop() {
    let dir = crate::common::temp_dir("signin-idle");
    let mut cmd = command(&dir);
    cmd.env("FEATHERLIFT_AUTH_SESSION_IDLE_TIMEOUT_S", "10");
    let server = Spawned::start(cmd);
    let client = reqwest::Client::new();
    let supervisor =
        crate::common::login(&client, &server.url, "supervisor", "supervisor-demo").await;
    let operator = crate::common::login(&client, &server.url, "operator", "operator-demo").await;
    let (mut ws, _) = tokio_tungstenite::connect_async(crate::common::operator::ws_request(
        &server.url,
        Some(&supervisor),
        None,
    ))
    .await
    .unwrap();
    let watching = tokio::spawn(async move {
        let mut frames = 0u32;
        while let Some(Ok(_)) = ws.next().await {
            frames += 1;
        }
        frames
    });
    tokio::time::sleep(Duration::from_millis(11_500)).await;
    let session = |token: String| {
        let (client, url) = (client.clone(), server.url.clone());
        async move {
            client
                .get(format!("{url}/api/session"))
                .bearer_auth(token)
                .send()
                .await
                .unwrap()
                .status()
                .as_u16()
        }
    };
    assert_eq!(
        session(supervisor.clone()).await,
        200,
        "the socket kept the supervisor"
    );
    assert_eq!(
        session(operator.clone()).await,
        401,
        "the operator went idle"
    );
    assert_eq!(
        stop(&client, &server.url, &operator).await,
        200,
        "idle may still STOP"
    );
    assert_eq!(
        session(operator.clone()).await,
        401,
        "STOP does not revive it"
    );
    assert!(
        !watching.is_finished(),
        "the supervisor's socket is still open"
    );
    server.terminate();
    let frames = watching.await.unwrap();
    assert!(frames > 100, "{frames} frames");
    let rows = audit_rows(&dir.join("bin.db"));
    let stop_row = rows
        .iter()
        .find(|r| r.1 == "protective_stop")
        .expect("the stop is audited");
    assert_eq!(stop_row.0, "operator", "{stop_row:?}");
    assert!(
        stop_row.3.contains("\"session_idle_expired\":true"),
        "{stop_row:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn demo_accounts_stay_off_on_a_reused_store_and_secrets_are_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let dir = crate::common::temp_dir("signin-demo");
    let mut first = command(&dir);
    first.env_remove("FEATHERLIFT_ADMIN_PASSWORD");
    let server = Spawned::start(first);
    let client = reqwest::Client::new();
    crate::common::login(&client, &server.url, "operator", "operator-demo").await;
    let secret = dir.join("bin.db.admin-password");
    assert!(
        server.said(&secret.display().to_string()),
        "start-up names the file"
    );
    server.terminate();
    let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&secret), 0o600);
    assert_eq!(mode(&dir.join("bin.db")), 0o600);
    let password = std::fs::read_to_string(&secret).unwrap().trim().to_owned();

    let mut again = command(&dir);
    again.env("FEATHERLIFT_AUTH_DEMO_ACCOUNTS", "false");
    let server = Spawned::start(again);
    assert!(!server.said(&password), "the password is never logged");
    let (status, body) = try_login(&client, &server.url, "operator", "operator-demo").await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (401, Some("bad_credentials")),
        "{body}"
    );
    let demo: Value = client
        .get(format!("{}/api/demo-accounts", server.url))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(demo["accounts"], json!([]));
    crate::common::login(&client, &server.url, "admin", &password).await;
    server.terminate();
    assert!(
        audit_rows(&dir.join("bin.db"))
            .iter()
            .any(|r| r.0 == "operator" && r.2 == "refused:demo_accounts_off")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
