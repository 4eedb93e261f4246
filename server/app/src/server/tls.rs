//! HTTPS: the certificate chain and private key of `[http] tls_cert_path` / `tls_key_path`,
//! served with rustls (the `ring` provider; TLS 1.2 and 1.3, HTTP/1.1 by ALPN, which the
//! telemetry WebSocket needs).
//!
//! ```text
//!  start ─▶ read both PEM files (refused at start, naming the file and why) ─▶ rustls config
//!  every connection ─▶ TLS handshake (10 s at most) ─▶ the same router as plain HTTP,
//!                      each request carrying the client certificate's SHA-256, if one was sent
//! ```
//! When a station of `[stations] allowed` is bound to a client certificate, the handshake asks
//! for one (never requires it: a supervisor's phone signs in without). A certificate sent is
//! accepted whatever its issuer, once its holder proved the private key in the handshake; it
//! counts only where its fingerprint is the one a station names (pinning, no CA).
//! Over HTTPS the session cookie is `Secure` and every response carries HSTS
//! ([`super::guard`]); a state-changing request's origin must then be `https://`.

use crate::api::extract::ClientCertificate;
use crate::config::TlsFiles;
use axum::Router;
use axum_server::accept::{Accept, DefaultAcceptor};
use axum_server::tls_rustls::RustlsAcceptor;
use rustls::client::danger::HandshakeSignatureValid;
use rustls::crypto::{CryptoProvider, WebPkiSupportedAlgorithms};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, UnixTime};
use rustls::server::danger::{ClientCertVerified, ClientCertVerifier};
use rustls::{DigitallySignedStruct, DistinguishedName, ServerConfig, SignatureScheme};
use sha2::{Digest, Sha256};
use std::future::Future;
use std::net::SocketAddr;
use std::path::Path;
use std::pin::Pin;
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

/// Asks for a client certificate without requiring one, and accepts any whose holder proves
/// its key: which certificate counts is decided by the stations' fingerprints.
#[derive(Debug)]
struct PinnedByStations {
    algorithms: WebPkiSupportedAlgorithms,
}

impl ClientCertVerifier for PinnedByStations {
    fn offer_client_auth(&self) -> bool {
        true
    }

    fn client_auth_mandatory(&self) -> bool {
        false
    }

    fn root_hint_subjects(&self) -> &[DistinguishedName] {
        &[]
    }

    fn verify_client_cert(
        &self,
        _end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _now: UnixTime,
    ) -> Result<ClientCertVerified, rustls::Error> {
        Ok(ClientCertVerified::assertion())
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls12_signature(message, cert, dss, &self.algorithms)
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls13_signature(message, cert, dss, &self.algorithms)
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.algorithms.supported_schemes()
    }
}

/// The rustls server configuration of `files`; `client_certificates`: ask clients for a
/// certificate (a station is bound to one).
pub fn server_config(
    files: &TlsFiles,
    client_certificates: bool,
) -> Result<Arc<ServerConfig>, TlsError> {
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
    let provider: Arc<CryptoProvider> = Arc::new(rustls::crypto::ring::default_provider());
    let builder = ServerConfig::builder_with_provider(provider.clone())
        .with_safe_default_protocol_versions()
        .map_err(|e| TlsError::Config(e.to_string()))?;
    let builder = if client_certificates {
        builder.with_client_cert_verifier(Arc::new(PinnedByStations {
            algorithms: provider.signature_verification_algorithms,
        }))
    } else {
        builder.with_no_client_auth()
    };
    let mut config = builder
        .with_single_cert(certs, key)
        .map_err(|e| TlsError::Config(e.to_string()))?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
}

/// The rustls acceptor, then the client certificate's fingerprint on every request of the
/// connection.
#[derive(Clone)]
struct WithClientCertificate(RustlsAcceptor<DefaultAcceptor>);

type Accepted<I, S> = std::io::Result<(
    tokio_rustls::server::TlsStream<I>,
    tower_http::add_extension::AddExtension<S, ClientCertificate>,
)>;

impl<I, S> Accept<I, S> for WithClientCertificate
where
    I: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin + Send + 'static,
    S: Send + 'static,
{
    type Stream = tokio_rustls::server::TlsStream<I>;
    type Service = tower_http::add_extension::AddExtension<S, ClientCertificate>;
    type Future = Pin<Box<dyn Future<Output = Accepted<I, S>> + Send>>;

    fn accept(&self, stream: I, service: S) -> Self::Future {
        let handshake = self.0.accept(stream, service);
        Box::pin(async move {
            let (stream, service) = handshake.await?;
            let sha256 = stream
                .get_ref()
                .1
                .peer_certificates()
                .and_then(|chain| chain.first())
                .map(|cert| <[u8; 32]>::from(Sha256::digest(cert.as_ref())));
            let extension = ClientCertificate { sha256 };
            Ok((
                stream,
                tower_http::add_extension::AddExtension::new(service, extension),
            ))
        })
    }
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
    let acceptor = WithClientCertificate(
        RustlsAcceptor::new(axum_server::tls_rustls::RustlsConfig::from_config(config))
            .handshake_timeout(HANDSHAKE_TIMEOUT),
    );
    axum_server::from_tcp(listener)?
        .acceptor(acceptor)
        .handle(handle)
        .serve(app.into_make_service_with_connect_info::<SocketAddr>())
        .await
}
