//! HTTPS over the wire: with `[http] tls_cert_path` / `tls_key_path` the server completes a real
//! TLS handshake (a client that trusts only the cell's certificate), the session cookie is
//! `Secure`, every response carries HSTS, the telemetry WebSocket and STOP work over it, the
//! plain-HTTP origin of the same host may no longer change anything, and a plain-HTTP request
//! to the port gets no answer. Bad files and a half-set pair are refused at start, naming the key
//! or file; a real cell listening beyond loopback without TLS is refused.

use std::path::Path;

/// A self-signed certificate for `localhost` and 127.0.0.1, written as PEM into `dir`; returns
/// the certificate's PEM text.
fn write_certificate(dir: &Path) -> String {
    let certified =
        rcgen::generate_simple_self_signed(vec!["localhost".into(), "127.0.0.1".into()]).unwrap();
    let cert = certified.cert.pem();
    std::fs::write(dir.join("cert.pem"), &cert).unwrap();
    std::fs::write(dir.join("key.pem"), certified.signing_key.serialize_pem()).unwrap();
    cert
}

fn tls_vars(dir: &Path) -> [(String, String); 2] {
    [
        (
            "FEATHERLIFT_HTTP_TLS_CERT_PATH".into(),
            dir.join("cert.pem").display().to_string(),
        ),
        (
            "FEATHERLIFT_HTTP_TLS_KEY_PATH".into(),
            dir.join("key.pem").display().to_string(),
        ),
    ]
}

fn pairs(vars: &[(String, String)]) -> Vec<(&str, &str)> {
    vars.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect()
}

/// A client that trusts only `cert_pem` (no system roots).
fn client_trusting(cert_pem: &str) -> reqwest::Client {
    let root = reqwest::Certificate::from_pem(cert_pem.as_bytes()).unwrap();
    reqwest::Client::builder()
        .tls_built_in_root_certs(false)
        .add_root_certificate(root)
        .build()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn https_serves_the_api_with_secure_cookies_hsts_and_its_own_origin_only() {
    let dir = crate::common::temp_dir("tls");
    let cert = write_certificate(&dir);
    let vars = tls_vars(&dir);
    let config = crate::common::config(&dir, &pairs(&vars));
    let server = featherlift::start(config).await.unwrap();
    let url = server.url();
    assert!(url.starts_with("https://127.0.0.1:"), "{url}");
    let client = client_trusting(&cert);

    // The handshake and a plain GET.
    let health = client
        .get(format!("{url}/api/health"))
        .send()
        .await
        .unwrap();
    assert_eq!(health.status().as_u16(), 200);
    assert_eq!(
        health
            .headers()
            .get("strict-transport-security")
            .and_then(|v| v.to_str().ok()),
        Some("max-age=31536000"),
        "HSTS on every response"
    );

    // Sign-in: the cookie is Secure (and still HttpOnly, SameSite=Strict).
    let login = client
        .post(format!("{url}/api/session"))
        .json(&serde_json::json!({"username": "operator", "password": "operator-demo"}))
        .send()
        .await
        .unwrap();
    assert_eq!(login.status().as_u16(), 200);
    let cookie = login
        .headers()
        .get("set-cookie")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_owned();
    for part in ["HttpOnly", "SameSite=Strict", "Secure"] {
        assert!(cookie.contains(part), "cookie without {part}: {cookie}");
    }
    let token = login.json::<serde_json::Value>().await.unwrap()["token"]
        .as_str()
        .unwrap()
        .to_owned();

    // The plain-HTTP origin of the same host is not the server's own any more; the HTTPS one is.
    let host = url.trim_start_matches("https://").to_owned();
    let stop = |origin: String| {
        client
            .post(format!("{url}/api/stop"))
            .header("cookie", format!("featherlift_session={token}"))
            .header("origin", origin)
            .json(&serde_json::json!({"reason": "tls test"}))
            .send()
    };
    let refused = stop(format!("http://{host}")).await.unwrap();
    assert_eq!(refused.status().as_u16(), 403, "plain-HTTP origin accepted");
    let accepted = stop(format!("https://{host}")).await.unwrap();
    assert_eq!(accepted.status().as_u16(), 200, "own HTTPS origin refused");

    // Plain HTTP to the HTTPS port gets no HTTP answer.
    let plain = reqwest::Client::new()
        .get(format!("http://{host}/api/health"))
        .timeout(std::time::Duration::from_secs(5))
        .send()
        .await;
    assert!(
        plain.as_ref().map_or(true, |r| r.status().as_u16() == 400),
        "plain HTTP answered: {plain:?}"
    );

    // A client that does not trust the certificate cannot connect.
    let stranger = reqwest::Client::builder()
        .tls_built_in_root_certs(false)
        .build()
        .unwrap();
    assert!(
        stranger
            .get(format!("{url}/api/health"))
            .send()
            .await
            .is_err(),
        "a client without the cell's certificate completed the handshake"
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_telemetry_websocket_runs_over_tls() {
    let dir = crate::common::temp_dir("tls-ws");
    let cert = write_certificate(&dir);
    let vars = tls_vars(&dir);
    let server = featherlift::start(crate::common::config(&dir, &pairs(&vars)))
        .await
        .unwrap();
    let client = client_trusting(&cert);
    let url = server.url();
    let token = crate::common::login(&client, &url, "supervisor", "supervisor-demo").await;
    use rustls::pki_types::pem::PemObject;
    let mut roots = rustls::RootCertStore::empty();
    let der = rustls::pki_types::CertificateDer::from_pem_slice(cert.as_bytes()).unwrap();
    roots.add(der).unwrap();
    #[allow(deprecated)]
    let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
    let tls = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    let tcp = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    let name = rustls::pki_types::ServerName::try_from("localhost").unwrap();
    let stream = tokio_rustls::TlsConnector::from(std::sync::Arc::new(tls))
        .connect(name, tcp)
        .await
        .unwrap();
    let request = crate::common::operator::ws_request(&url, Some(&token), None);
    assert!(request.uri().to_string().starts_with("wss://"));
    let (mut socket, _) = tokio_tungstenite::client_async(request, stream)
        .await
        .unwrap();
    use futures_util::StreamExt;
    let frame = tokio::time::timeout(std::time::Duration::from_secs(5), socket.next())
        .await
        .expect("a telemetry frame within 5 s")
        .expect("the socket open")
        .unwrap();
    let text = frame.into_text().unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(value.get("mode").is_some(), "not a telemetry frame: {text}");
    server.shutdown().await;
}

#[test]
fn tls_files_are_checked_at_start_naming_the_key_or_file() {
    let dir = crate::common::temp_dir("tls-bad");
    // Half a pair: refused by the configuration, naming the missing key.
    let cert_only = [(
        "FEATHERLIFT_HTTP_TLS_CERT_PATH",
        "/etc/featherlift/tls/cert.pem",
    )];
    let root = crate::common::root();
    let text = std::fs::read_to_string(root.join("config/default.toml")).unwrap();
    let vars = cert_only.map(|(k, v)| (k.to_owned(), v.to_owned()));
    let e = featherlift::config::Config::from_toml_with_env(
        &text,
        &root.join("config/default.toml"),
        vars,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("http.tls_key_path"), "{e}");

    // Files that are not PEM: refused at start, naming the file.
    std::fs::write(dir.join("cert.pem"), "not a certificate").unwrap();
    std::fs::write(dir.join("key.pem"), "not a key").unwrap();
    let files = featherlift::config::TlsFiles {
        cert_path: dir.join("cert.pem"),
        key_path: dir.join("key.pem"),
    };
    let e = featherlift::server::tls::server_config(&files)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("http.tls_cert_path") && e.contains("cert.pem"),
        "{e}"
    );
    // A certificate with another certificate's key: refused by rustls.
    write_certificate(&dir);
    let other = rcgen::generate_simple_self_signed(vec!["localhost".into()]).unwrap();
    std::fs::write(dir.join("key.pem"), other.signing_key.serialize_pem()).unwrap();
    let e = featherlift::server::tls::server_config(&files)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("http.tls_key_path"),
        "mismatched key accepted: {e}"
    );
}

#[test]
fn a_real_cell_beyond_loopback_needs_tls() {
    let root = crate::common::root();
    let path = root.join("config/kuka-rsi.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let vars = |listen: &str| {
        vec![
            ("FEATHERLIFT_HTTP_LISTEN".to_owned(), listen.to_owned()),
            ("FEATHERLIFT_ADMIN_PASSWORD".to_owned(), "x".repeat(16)),
        ]
    };
    let e =
        featherlift::config::Config::from_toml_with_env(&text, &path, vars("192.168.20.5:8443"))
            .unwrap_err()
            .to_string();
    assert!(
        e.contains("http.tls_cert_path") && e.contains("192.168.20.5:8443"),
        "{e}"
    );
    assert!(
        featherlift::config::Config::from_toml_with_env(&text, &path, vars("127.0.0.1:8080"))
            .is_ok(),
        "the shipped real-cell config (loopback) is refused"
    );
}
