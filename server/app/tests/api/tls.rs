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
    let e = featherlift::server::tls::server_config(&files, false)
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
    let e = featherlift::server::tls::server_config(&files, false)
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

/// A client certificate made for a station; returns (identity PEM: certificate and key,
/// "sha256:…" fingerprint of its DER as `openssl x509 -fingerprint -sha256` prints it).
fn station_certificate(name: &str) -> (String, String) {
    use sha2::Digest;
    let certified = rcgen::generate_simple_self_signed(vec![name.into()]).unwrap();
    let digest = sha2::Sha256::digest(certified.cert.der().as_ref());
    let hex: Vec<String> = digest.iter().map(|b| format!("{b:02X}")).collect();
    let identity = format!(
        "{}{}",
        certified.cert.pem(),
        certified.signing_key.serialize_pem()
    );
    (identity, format!("sha256:{}", hex.join(":")))
}

fn client_with(cert_pem: &str, identity: Option<&str>) -> reqwest::Client {
    let root = reqwest::Certificate::from_pem(cert_pem.as_bytes()).unwrap();
    let mut builder = reqwest::Client::builder()
        .tls_built_in_root_certs(false)
        .add_root_certificate(root);
    if let Some(pem) = identity {
        builder = builder.identity(reqwest::Identity::from_pem(pem.as_bytes()).unwrap());
    }
    builder.build().unwrap()
}

async fn take_lease(client: &reqwest::Client, url: &str, token: &str) -> (u16, serde_json::Value) {
    let response = client
        .post(format!("{url}/api/lease"))
        .bearer_auth(token)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or_default())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_bound_to_a_client_certificate_takes_the_lease_only_with_it() {
    let dir = crate::common::temp_dir("tls-station");
    let cert = write_certificate(&dir);
    let (station_identity, fingerprint) = station_certificate("cart-3");
    let (other_identity, _) = station_certificate("cart-3");
    let mut vars = tls_vars(&dir).to_vec();
    vars.push((
        "FEATHERLIFT_STATIONS_ALLOWED".into(),
        format!("[\"127.0.0.1 {fingerprint}\"]"),
    ));
    let server = featherlift::start(crate::common::config(&dir, &pairs(&vars)))
        .await
        .unwrap();
    let url = server.url();

    // Same address, no certificate: signs in and may STOP, but takes no lease.
    let bare = client_with(&cert, None);
    let token = crate::common::login(&bare, &url, "operator", "operator-demo").await;
    let (status, body) = take_lease(&bare, &url, &token).await;
    assert_eq!(status, 403, "lease taken without the certificate: {body}");
    assert_eq!(body["error"]["code"], "station_not_allowed", "{body}");
    let message = body["error"]["message"].as_str().unwrap_or_default();
    assert!(message.contains("without a certificate"), "{message}");
    let stop = bare
        .post(format!("{url}/api/stop"))
        .bearer_auth(&token)
        .json(&serde_json::json!({"reason": "certificate test"}))
        .send()
        .await
        .unwrap();
    assert_eq!(
        stop.status().as_u16(),
        200,
        "STOP refused without a certificate"
    );

    // Another certificate (same name, another key): refused, naming its fingerprint's start.
    let other = client_with(&cert, Some(&other_identity));
    let token = crate::common::login(&other, &url, "operator", "operator-demo").await;
    let (status, body) = take_lease(&other, &url, &token).await;
    assert_eq!(status, 403, "lease taken with another certificate: {body}");
    let message = body["error"]["message"].as_str().unwrap_or_default();
    assert!(message.contains("with certificate sha256:"), "{message}");
    assert!(
        server.state.lease.current().is_none(),
        "a refused lease was granted"
    );

    // The station's own certificate: the lease is granted.
    let station = client_with(&cert, Some(&station_identity));
    let token = crate::common::login(&station, &url, "operator", "operator-demo").await;
    let (status, body) = take_lease(&station, &url, &token).await;
    assert_eq!(status, 200, "the station's certificate refused: {body}");
    assert!(server.state.lease.current().is_some());
    server.shutdown().await;
}

#[test]
fn a_certificate_bound_station_needs_https_and_a_well_formed_fingerprint() {
    let root = crate::common::root();
    let path = root.join("config/default.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let error = |allowed: &str| {
        let vars = vec![(
            "FEATHERLIFT_STATIONS_ALLOWED".to_owned(),
            allowed.to_owned(),
        )];
        featherlift::config::Config::from_toml_with_env(&text, &path, vars)
            .unwrap_err()
            .to_string()
    };
    let e = error(&format!("[\"127.0.0.1 sha256:{}\"]", "ab".repeat(32)));
    assert!(
        e.contains("only HTTPS") && e.contains("http.tls_cert_path"),
        "{e}"
    );
    for bad in [
        "127.0.0.1 sha1:ab",
        "127.0.0.1 sha256:abcd",
        "127.0.0.1 sha256:ab cd",
    ] {
        let e = error(&format!("[\"{bad}\"]"));
        assert!(
            e.contains("stations.allowed[0]") && e.contains("64 hex digits"),
            "{bad}: {e}"
        );
    }
}
