//! `[opcua]`: the read-only OPC UA server for SCADA and MES clients (see [`crate::opcua`]).
//!
//! ```text
//!   [opcua] enabled, listen, user, password_path, cert_path, key_path, pki_dir
//!     ──read──▶ OpcuaConfig { listen, access: Anonymous (loopback only) | Secured }
//! ```
//! Off by default. Without a user and a server certificate only anonymous reading is served,
//! and only on a loopback address; a listen address beyond this computer without them stops
//! start-up naming the keys that are missing. Setting any of `user`, `password_path`,
//! `cert_path`, `key_path` asks for all four (signed and encrypted endpoints, user name and
//! password, no anonymous access).

use super::ConfigError;
use super::reader::Section;
use std::net::SocketAddr;
use std::path::PathBuf;

/// The port OPC UA servers listen on by convention.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:4840";

/// `[opcua]`.
#[derive(Debug, Clone, PartialEq)]
pub struct OpcuaConfig {
    /// Serve OPC UA (default off).
    pub enabled: bool,
    /// Where it listens (`127.0.0.1:0` picks a free port; the bound one is logged and in
    /// [`crate::Running::opcua_addr`]).
    pub listen: SocketAddr,
    /// Who may read.
    pub access: OpcuaAccess,
    /// The certificate store of the secured endpoints (`trusted/` holds the client certificates
    /// accepted, `rejected/` the ones seen and refused); None: beside the database,
    /// `<store.path>.opcua-pki`.
    pub pki_dir: Option<PathBuf>,
}

/// Who may read, and over which endpoints.
#[derive(Debug, Clone, PartialEq)]
pub enum OpcuaAccess {
    /// Anyone on this computer: one endpoint without security, anonymous (loopback only).
    AnonymousLoopback,
    /// One user over signed and encrypted endpoints.
    Secured(OpcuaSecured),
}

/// The files and the user of the secured endpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct OpcuaSecured {
    /// The user name clients sign in with.
    pub user: String,
    /// A file holding that user's password (its first line; never inline in the config).
    pub password_path: PathBuf,
    /// The server's application instance certificate (RSA, `.der` or `.pem`).
    pub cert_path: PathBuf,
    /// Its private key (PEM).
    pub key_path: PathBuf,
}

/// The keys that together configure the secured endpoints.
const SECURED_KEYS: [&str; 4] = ["user", "password_path", "cert_path", "key_path"];

/// Reads `[opcua]`.
pub(super) fn opcua(mut s: Section) -> Result<OpcuaConfig, ConfigError> {
    let enabled = s.boolean("enabled", false)?;
    let listen = s
        .socket_addr("listen", Some(DEFAULT_LISTEN))?
        .unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 4840)));
    let mut secured = [String::new(), String::new(), String::new(), String::new()];
    for (value, key) in secured.iter_mut().zip(SECURED_KEYS) {
        *value = s.string(key, "")?;
    }
    let pki_dir = super::sections::optional_path(&mut s, "pki_dir")?;
    s.finish()?;
    let missing: Vec<String> = SECURED_KEYS
        .iter()
        .zip(&secured)
        .filter(|(_, value)| value.is_empty())
        .map(|(key, _)| format!("opcua.{key}"))
        .collect();
    let [user, password_path, cert_path, key_path] = secured;
    let access = if missing.len() == SECURED_KEYS.len() {
        if enabled && !listen.ip().is_loopback() {
            return Err(beyond_loopback(listen, &missing));
        }
        OpcuaAccess::AnonymousLoopback
    } else if missing.is_empty() {
        OpcuaAccess::Secured(OpcuaSecured {
            user,
            password_path: password_path.into(),
            cert_path: cert_path.into(),
            key_path: key_path.into(),
        })
    } else {
        return Err(ConfigError::Combination(format!(
            "the secured OPC UA endpoints need {} together; missing: {}",
            SECURED_KEYS.map(|k| format!("opcua.{k}")).join(", "),
            missing.join(", ")
        )));
    };
    Ok(OpcuaConfig {
        enabled,
        listen,
        access,
        pki_dir,
    })
}

fn beyond_loopback(listen: SocketAddr, missing: &[String]) -> ConfigError {
    ConfigError::Combination(format!(
        "opcua.listen = \"{listen}\" serves the cell state beyond this computer, where anonymous \
         reading is refused: set {} (a user, a file holding the password, the server's \
         certificate and private key), or listen on a loopback address",
        missing.join(", ")
    ))
}
