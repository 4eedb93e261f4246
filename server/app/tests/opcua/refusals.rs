//! Start-up refusals: OPC UA beyond loopback without a user and a server certificate stops the
//! binary naming the file and the missing keys; a configured file that cannot be read (or an
//! empty password) stops the start naming its key.

use std::process::Command;

#[test]
fn beyond_loopback_without_user_and_certificate_the_binary_stops_naming_the_keys() {
    let dir = crate::common::temp_dir("opcua-bin");
    let output = Command::new(env!("CARGO_BIN_EXE_featherlift"))
        .current_dir(crate::common::root())
        .env("FEATHERLIFT_HTTP_LISTEN", "127.0.0.1:0")
        .env("FEATHERLIFT_STORE_PATH", dir.join("bin.db"))
        .env("FEATHERLIFT_ADMIN_PASSWORD", "binary-test-password")
        .env("FEATHERLIFT_OPCUA_ENABLED", "true")
        .env("FEATHERLIFT_OPCUA_LISTEN", "0.0.0.0:4840")
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    for needle in [
        "config/default.toml",
        "opcua.listen = \"0.0.0.0:4840\"",
        "opcua.user",
        "opcua.password_path",
        "opcua.cert_path",
        "opcua.key_path",
    ] {
        assert!(stderr.contains(needle), "{needle} in: {stderr}");
    }
    assert!(
        !dir.join("bin.db").exists(),
        "refused before anything starts"
    );
}

/// The start's error with these secured files.
async fn start_error(dir: &std::path::Path, password: &str, cert: &str, key: &str) -> String {
    let config = crate::common::config(
        dir,
        &[
            ("FEATHERLIFT_OPCUA_ENABLED", "true"),
            ("FEATHERLIFT_OPCUA_LISTEN", "0.0.0.0:0"),
            ("FEATHERLIFT_OPCUA_USER", "scada"),
            ("FEATHERLIFT_OPCUA_PASSWORD_PATH", password),
            ("FEATHERLIFT_OPCUA_CERT_PATH", cert),
            ("FEATHERLIFT_OPCUA_KEY_PATH", key),
        ],
    );
    featherlift::start(config).await.unwrap_err().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreadable_password_certificate_or_key_stops_the_start_naming_its_key() {
    let dir = crate::common::temp_dir("opcua-files");
    let path = |name: &str| dir.join(name).display().to_string();
    std::fs::write(dir.join("password"), "a-long-password\n").unwrap();
    std::fs::write(dir.join("empty"), "\n").unwrap();
    crate::secured::certificate(
        "featherlift",
        featherlift::opcua::APPLICATION_URI,
        &dir.join("cert.der"),
        &dir.join("key.pem"),
    );
    let missing = path("missing.pem");
    let (password, cert, key) = (path("password"), path("cert.der"), path("key.pem"));
    for (password, cert, key, named) in [
        (&missing, &cert, &key, "opcua.password_path"),
        (&path("empty"), &cert, &key, "opcua.password_path"),
        (&password, &missing, &key, "opcua.cert_path"),
        (&password, &cert, &missing, "opcua.key_path"),
    ] {
        let err = start_error(&dir, password, cert, key).await;
        assert!(err.contains(named), "{named}: {err}");
        assert!(
            !dir.join("featherlift.db").exists(),
            "refused before the store and the cell start"
        );
    }
}
