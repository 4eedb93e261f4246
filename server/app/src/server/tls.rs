//! HTTPS: the certificate chain and private key of `[http] tls_cert_path` / `tls_key_path`,
//! served with rustls (the `ring` provider; TLS 1.2 and 1.3, HTTP/1.1 by ALPN, which the
//! telemetry WebSocket needs).
//!
//! ```text
//!  start ─▶ read both PEM files (refused at start, naming the file and why) ─▶ rustls config
//!  every connection ─▶ TLS handshake (10 s at most) ─▶ the same router as plain HTTP
//! ```
//! Over HTTPS the session cookie is `Secure` and every response carries HSTS
//! ([`super::guard`]); a state-changing request's origin must then be `https://`.

use crate::config::TlsFiles;
use axum::Router;
use rustls::ServerConfig;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;

/// A handshake not done after this is dropped (a silent client cannot hold a connection).
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Open connections get this long to finish when the server stops.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// Why HTTPS could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A PEM file could not be read or holds nothing usable.
    #[error("{what} {path}: {reason}")]
    File {
        /// "certificate chain (http.tls_cert_path)" or "private key (http.tls_key_path)".
        what: &'static str,
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// rustls refused the pair (e.g. the key does not match the certificate).
    #[error("the certificate and key of http.tls_cert_path / http.tls_key_path: {0}")]
    Config(String),
}

fn file_error(what: &'static str, path: &Path, reason: impl ToString) -> TlsError {
    TlsError::File {
        what,
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

/// The rustls server configuration of `files`.
pub fn server_config(files: &TlsFiles) -> Result<Arc<ServerConfig>, TlsError> {
    const CERT: &str = "certificate chain (http.tls_cert_path)";
    const KEY: &str = "private key (http.tls_key_path)";
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(&files.cert_path)
        .map_err(|e| file_error(CERT, &files.cert_path, e))?
        .collect::<Result<_, _>>()
        .map_err(|e| file_error(CERT, &files.cert_path, e))?;
    if certs.is_empty() {
        return Err(file_error(
            CERT,
            &files.cert_path,
            "no PEM CERTIFICATE block in the file",
        ));
    }
    let key = PrivateKeyDer::from_pem_file(&files.key_path)
        .map_err(|e| file_error(KEY, &files.key_path, e))?;
    // ring rather than aws-lc-rs: no CMake or assembler in the build. rustls marks ring's
    // provider deprecated because it has no post-quantum key exchange; X25519 and the NIST
    // curves remain, which the plant's tablets all speak.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut config = ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| TlsError::Config(e.to_string()))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| TlsError::Config(e.to_string()))?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
}

/// Serves `app` over HTTPS on `listener` until `stop` turns true.
pub async fn serve(
    listener: tokio::net::TcpListener,
    config: Arc<ServerConfig>,
    app: Router,
    mut stop: watch::Receiver<bool>,
) -> std::io::Result<()> {
    let listener = listener.into_std()?;
    let handle = axum_server::Handle::<SocketAddr>::new();
    let shutdown = handle.clone();
    tokio::spawn(async move {
        let _ = stop.wait_for(|s| *s).await;
        shutdown.graceful_shutdown(Some(SHUTDOWN_GRACE));
    });
    let acceptor = axum_server::tls_rustls::RustlsAcceptor::new(
        axum_server::tls_rustls::RustlsConfig::from_config(config),
    )
    .handshake_timeout(HANDSHAKE_TIMEOUT);
    axum_server::from_tcp(listener)?
        .acceptor(acceptor)
        .handle(handle)
        .serve(app.into_make_service_with_connect_info::<SocketAddr>())
        .await
}
