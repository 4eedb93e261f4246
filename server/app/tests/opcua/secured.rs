//! Beyond loopback: the secured endpoints. Anonymous access is refused; a client certificate is
//! refused until it is moved from `<pki_dir>/rejected/` to `<pki_dir>/trusted/`; then the
//! configured user reads every variable over Basic256Sha256 SignAndEncrypt, and still cannot
//! write; a wrong password is refused.

use opcua::crypto::{CertificateStore, X509Data};
use std::path::Path;

/// A self-signed RSA certificate (`.der`) and key (`.pem`) for `application_uri` on 127.0.0.1.
pub fn certificate(name: &str, application_uri: &str, cert: &Path, key: &Path) {
    let data = X509Data {
        key_size: 2048,
        common_name: name.into(),
        organization: "Featherlift test".into(),
        organizational_unit: String::new(),
        country: String::new(),
        state: String::new(),
        alt_host_names: vec![application_uri.to_owned(), "127.0.0.1".into()].into(),
        certificate_duration_days: 30,
    };
    CertificateStore::create_certificate_and_key(&data, true, cert, key).unwrap();
}

/// The client failed, and the server's answer was `status`.
fn refused(output: &std::process::Output, what: &str, status: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains(status),
        "{what}: refused with {status}: {stderr}"
    );
}

fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

fn files_in(dir: &Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(dir)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default()
}

/// The server's and the client's certificates, the password (and a wrong one) in `dir`, and
/// the configuration of the secured endpoints on every address with its PKI folder `dir/pki`.
fn secured_config(dir: &Path) -> featherlift::config::Config {
    let path = |name: &str| dir.join(name).display().to_string();
    certificate(
        "featherlift",
        featherlift::opcua::APPLICATION_URI,
        &dir.join("server.der"),
        &dir.join("server.pem"),
    );
    certificate(
        "test-client",
        "urn:featherlift:test-client",
        &dir.join("client.der"),
        &dir.join("client.pem"),
    );
    std::fs::write(dir.join("password"), "scada-reads-only\n").unwrap();
    std::fs::write(dir.join("wrong"), "not-the-password\n").unwrap();
    crate::common::config(
        dir,
        &[
            ("FEATHERLIFT_OPCUA_ENABLED", "true"),
            ("FEATHERLIFT_OPCUA_LISTEN", "0.0.0.0:0"),
            ("FEATHERLIFT_OPCUA_USER", "scada"),
            ("FEATHERLIFT_OPCUA_PASSWORD_PATH", &path("password")),
            ("FEATHERLIFT_OPCUA_CERT_PATH", &path("server.der")),
            ("FEATHERLIFT_OPCUA_KEY_PATH", &path("server.pem")),
            ("FEATHERLIFT_OPCUA_PKI_DIR", &path("pki")),
        ],
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn beyond_loopback_only_the_user_with_a_trusted_certificate_reads() {
    let dir = crate::common::temp_dir("opcua-secured");
    let path = |name: &str| dir.join(name).display().to_string();
    let client = (path("client.der"), path("client.pem"));
    let running = featherlift::start(secured_config(&dir)).await.unwrap();
    let port = running.opcua_addr.unwrap().port();
    let url = format!("opc.tcp://127.0.0.1:{port}/");
    let secure = |password: &str| {
        [
            url.clone(),
            "--secure".into(),
            client.0.clone(),
            client.1.clone(),
            "scada".into(),
            path(password),
        ]
    };

    let anonymous = crate::run_client(&[&url]).await;
    // The server offers no endpoint without security (and no anonymous token on the others).
    refused(
        &anonymous,
        "anonymous access beyond loopback",
        "No matching endpoints",
    );

    let untrusted = crate::run_client(&strs(&secure("password"))).await;
    refused(
        &untrusted,
        "an unknown client certificate",
        "BadCertificateUntrusted",
    );
    let rejected = files_in(&dir.join("pki/rejected"));
    assert_eq!(
        rejected.len(),
        1,
        "the refused certificate is kept: {rejected:?}"
    );
    let trusted = dir
        .join("pki/trusted")
        .join(rejected[0].file_name().unwrap());
    std::fs::rename(&rejected[0], &trusted).unwrap();

    let read = crate::read_all(&strs(&secure("password"))).await;
    crate::assert_shape(&read);
    assert_eq!(read["variables"]["Mode"]["status"], "Good", "{read}");
    let endpoint = |policy: &str| serde_json::json!({"security_policy": policy, "security_mode": "SignAndEncrypt", "user_tokens": ["UserName"]});
    let mut endpoints = read["endpoints"].as_array().unwrap().clone();
    endpoints.sort_by_key(|e| e["security_policy"].to_string());
    assert_eq!(
        endpoints,
        [endpoint("Aes256_Sha256_RsaPss"), endpoint("Basic256Sha256")],
        "signed and encrypted only, the user name only"
    );

    let wrong = crate::run_client(&strs(&secure("wrong"))).await;
    refused(&wrong, "a wrong password", "BadIdentityTokenRejected");
    running.shutdown().await;
}
