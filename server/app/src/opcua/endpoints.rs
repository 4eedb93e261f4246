//! The server's endpoints and who may use them, from `[opcua]`.
//!
//! ```text
//!   OpcuaAccess::AnonymousLoopback ─▶ one endpoint, security None, anonymous
//!   OpcuaAccess::Secured ─▶ password file read, certificate and key read (refused at start
//!       when unreadable) ─▶ Basic256Sha256 and Aes256-Sha256-RsaPss, sign and encrypt, one user
//!       name and password; client certificates trusted from <pki_dir>/trusted
//! ```

use super::OpcuaError;
use crate::config::Config;
use crate::config::opcua::OpcuaAccess;
use ::opcua::crypto::CertificateStore;
use ::opcua::server::{ANONYMOUS_USER_TOKEN_ID, ServerBuilder, ServerEndpoint, ServerUserToken};
use ::opcua::types::{BuildInfo, DateTime};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// The server's application URI (its own; the cell's variables are in [`super::NAMESPACE_URI`]).
pub const APPLICATION_URI: &str = "urn:featherlift:server";

/// The id of the configured user's token.
const USER_TOKEN_ID: &str = "featherlift_user";

/// `opc.tcp://<address>/`.
pub fn endpoint_url(addr: SocketAddr) -> String {
    format!("opc.tcp://{addr}/")
}

/// Who may read, with the secured endpoints' files read and checked.
pub enum Access {
    /// Anonymous, over one endpoint without security (loopback only: see the config).
    Anonymous,
    /// The configured user over the signed and encrypted endpoints.
    Secured {
        /// The user name.
        user: String,
        /// Its password, from the password file.
        password: String,
        /// The server's certificate, absolute.
        cert_path: PathBuf,
        /// Its private key, absolute.
        key_path: PathBuf,
    },
}

impl std::fmt::Debug for Access {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Access::Anonymous => f.write_str("Anonymous"),
            Access::Secured { user, .. } => write!(f, "Secured {{ user: {user:?}, .. }}"),
        }
    }
}

/// Reads `[opcua]`'s password file and checks its certificate and key, so a missing or
/// unreadable file stops the start naming its key before anything else starts.
pub fn read_access(config: &Config) -> Result<Access, OpcuaError> {
    let OpcuaAccess::Secured(secured) = &config.opcua.access else {
        return Ok(Access::Anonymous);
    };
    let password = read_password(&secured.password_path)?;
    let cert_path = absolute(&secured.cert_path)?;
    let key_path = absolute(&secured.key_path)?;
    CertificateStore::read_cert(&cert_path).map_err(|message| OpcuaError::File {
        key: "opcua.cert_path",
        path: cert_path.clone(),
        message: format!("{message} (an RSA certificate, .der or .pem)"),
    })?;
    CertificateStore::read_pkey(&key_path).map_err(|message| OpcuaError::File {
        key: "opcua.key_path",
        path: key_path.clone(),
        message: format!("{message} (its RSA private key, PEM)"),
    })?;
    Ok(Access::Secured {
        user: secured.user.clone(),
        password,
        cert_path,
        key_path,
    })
}

/// The builder for a server on `addr` (already bound): identity, certificate store, endpoints.
pub fn builder(
    config: &Config,
    access: Access,
    addr: SocketAddr,
) -> Result<ServerBuilder, OpcuaError> {
    let pki_dir = pki_dir(config);
    let host = match addr {
        SocketAddr::V4(a) => a.ip().to_string(),
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
    };
    let builder = ServerBuilder::new()
        .application_name(format!("Featherlift {}", config.cell.name))
        .application_uri(APPLICATION_URI)
        .product_uri(APPLICATION_URI)
        .build_info(BuildInfo {
            product_uri: APPLICATION_URI.into(),
            manufacturer_name: "Featherlift".into(),
            product_name: "Featherlift cell (read-only)".into(),
            software_version: env!("CARGO_PKG_VERSION").into(),
            build_number: option_env!("FEATHERLIFT_GIT_COMMIT")
                .unwrap_or("unknown")
                .into(),
            build_date: DateTime::now(),
        })
        .host(host)
        .port(addr.port())
        .pki_dir(absolute(&pki_dir)?)
        .trust_client_certs(false)
        .discovery_urls(vec![endpoint_url(addr)]);
    Ok(match access {
        // The application instance certificate the endpoint descriptions carry: self-signed,
        // made in the PKI folder at the first start and kept there.
        Access::Anonymous => builder.create_sample_keypair(true).add_endpoint(
            "none",
            ServerEndpoint::new_none("/", &[ANONYMOUS_USER_TOKEN_ID.to_owned()]),
        ),
        Access::Secured {
            user,
            password,
            cert_path,
            key_path,
        } => secured_endpoints(builder, user, password, cert_path, key_path),
    })
}

/// The certificate store's folder: `[opcua] pki_dir`, or `<store.path>.opcua-pki`.
pub fn pki_dir(config: &Config) -> PathBuf {
    config
        .opcua
        .pki_dir
        .clone()
        .unwrap_or_else(|| crate::store::beside(&config.store.path, ".opcua-pki"))
}

/// Makes the self-signed key the library wrote (world-readable) readable by this user only.
pub fn restrict_own_key(pki_dir: &Path) -> Result<(), OpcuaError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let private = pki_dir.join("private");
        for (path, mode) in [(private.join("private.pem"), 0o600), (private, 0o700)] {
            match std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(OpcuaError::Other(format!("{}: {e}", path.display())));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// The signed and encrypted endpoints for one user.
fn secured_endpoints(
    builder: ServerBuilder,
    user: String,
    password: String,
    cert_path: PathBuf,
    key_path: PathBuf,
) -> ServerBuilder {
    let tokens = [USER_TOKEN_ID.to_owned()];
    builder
        .certificate_path(cert_path)
        .private_key_path(key_path)
        .add_user_token(USER_TOKEN_ID, ServerUserToken::user_pass(user, password))
        .add_endpoint(
            "basic256sha256_sign_encrypt",
            ServerEndpoint::new_basic256sha256_sign_encrypt("/", &tokens),
        )
        .add_endpoint(
            "aes256_sha256_rsapss_sign_encrypt",
            ServerEndpoint::new_aes256_sha256_rsapss_sign_encrypt("/", &tokens),
        )
}

/// The password: the file's first line, which must not be empty.
fn read_password(path: &Path) -> Result<String, OpcuaError> {
    let fail = |message: String| OpcuaError::File {
        key: "opcua.password_path",
        path: path.to_owned(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
    let password = text.lines().next().unwrap_or("").to_owned();
    if password.is_empty() {
        return Err(fail("the first line (the password) is empty".into()));
    }
    Ok(password)
}

/// `path` against the working directory (the library would take a relative path against its
/// PKI folder).
fn absolute(path: &Path) -> Result<PathBuf, OpcuaError> {
    std::path::absolute(path).map_err(|e| OpcuaError::Other(format!("{}: {e}", path.display())))
}
