//! Host, Origin and security headers over the wire: a foreign Origin (or Referer) cannot change
//! anything even with a valid cookie, a foreign Host is refused (DNS rebinding) for requests and
//! the telemetry upgrade, the server's own origin and header-less clients pass, and every
//! response carries the CSP, nosniff, frame and referrer headers.

use serde_json::Value;

async fn stop_with(
    client: &reqwest::Client,
    url: &str,
    token: &str,
    headers: &[(&str, &str)],
) -> (u16, Value) {
    let mut req = client
        .post(format!("{url}/api/stop"))
        .header("cookie", format!("featherlift_session={token}"))
        .header("content-type", "application/x-www-form-urlencoded")
        .body("reason=forged");
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let response = req.send().await.unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn foreign_origins_and_hosts_are_refused_and_headers_are_set() {
    let (server, dir) = crate::common::start("headers", &[]).await;
    let url = server.url();
    let client = reqwest::Client::new();
    let token = crate::common::login(&client, &url, "operator", "operator-demo").await;
    let own = url.clone();

    for headers in [
        vec![("origin", "http://evil.example")],
        vec![("origin", "null")],
        vec![("referer", "http://evil.example/form.html")],
        vec![("origin", "http://evil.example"), ("referer", own.as_str())],
    ] {
        let (status, body) = stop_with(&client, &url, &token, &headers).await;
        assert_eq!(status, 403, "{headers:?}: {body}");
        assert_eq!(body["error"]["code"], "origin_not_allowed", "{headers:?}");
    }
    let stops = server
        .state
        .cell
        .handle
        .snapshot()
        .counters
        .protective_stops;
    assert_eq!(stops, 0, "no forged request stopped the cell");
    for headers in [
        vec![("origin", own.as_str())],
        vec![],
        vec![("referer", &*format!("{own}/"))],
    ] {
        let (status, body) = stop_with(&client, &url, &token, &headers).await;
        assert_eq!(status, 200, "{headers:?}: {body}");
    }

    let rebound = client
        .get(format!("{url}/api/health"))
        .header("host", "evil.example")
        .send()
        .await
        .unwrap();
    assert_eq!(rebound.status().as_u16(), 421);
    let body: Value = rebound.json().await.unwrap();
    assert_eq!(body["error"]["code"], "host_not_allowed");
    let mut ws =
        crate::common::operator::ws_request(&url, Some(&token), Some("http://evil.example"));
    ws.headers_mut()
        .insert("host", "evil.example".parse().unwrap());
    match tokio_tungstenite::connect_async(ws).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), 421),
        other => panic!("a rebound upgrade must be refused: {:?}", other.map(|_| ())),
    }
    let localhost = url.replace("127.0.0.1", "localhost");
    let ok = client
        .get(format!("{localhost}/api/health"))
        .send()
        .await
        .unwrap();
    assert_eq!(ok.status().as_u16(), 200, "localhost is a default name");

    for path in ["/", "/api/health", "/api/nothing-here"] {
        let r = client.get(format!("{url}{path}")).send().await.unwrap();
        let h = r.headers();
        let csp = h["content-security-policy"].to_str().unwrap();
        assert!(
            csp.contains("script-src 'self' 'wasm-unsafe-eval';")
                && csp.contains("frame-ancestors 'none'"),
            "{path}: {csp}"
        );
        let script_src = csp
            .split(';')
            .find(|d| d.trim().starts_with("script-src"))
            .unwrap();
        assert!(
            !script_src.contains("unsafe-inline") && !script_src.contains("'unsafe-eval'"),
            "{script_src}"
        );
        assert_eq!(h["x-content-type-options"], "nosniff", "{path}");
        assert_eq!(h["referrer-policy"], "no-referrer", "{path}");
        assert_eq!(h["x-frame-options"], "DENY", "{path}");
    }
    let index = std::fs::read_to_string(crate::common::root().join("static/index.html")).unwrap();
    assert!(
        !index.contains("<script>") && !index.contains("<script type=\"module\">"),
        "the HMI has no inline script (the CSP would block it)"
    );
    server.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
}
