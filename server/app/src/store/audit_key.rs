//! The audit trail's key: 32 random bytes in a file of their own, outside the database (by
//! default beside it, `<database>.audit-key`; on a real cell a root-owned folder the database's
//! backups do not cover, `[store] audit_key_path`). Whoever can write the database but not read
//! the key cannot rewrite the trail so that it verifies.
//!
//! The file holds the key as 64 hex digits and a newline, mode 0600. It is created on the first
//! start with a database whose trail holds no keyed row; a database whose trail holds keyed
//! rows and no key file is refused (its trail could not be verified).

use super::StoreError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The key's length, bytes.
pub const KEY_BYTES: usize = 32;

/// The audit trail's HMAC-SHA256 key.
#[derive(Clone, PartialEq, Eq)]
pub struct AuditKey([u8; KEY_BYTES]);

impl std::fmt::Debug for AuditKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("AuditKey(..)")
    }
}

/// The default key file of the database at `db`: `<db>.audit-key` beside it.
pub fn default_path(db: &Path) -> PathBuf {
    super::beside(db, ".audit-key")
}

fn file_error(path: &Path, message: impl std::fmt::Display) -> StoreError {
    StoreError::File {
        path: path.to_owned(),
        message: message.to_string(),
    }
}

impl AuditKey {
    /// The key's bytes.
    pub fn bytes(&self) -> &[u8; KEY_BYTES] {
        &self.0
    }

    /// A fixed key for unit tests of the store's functions.
    #[cfg(test)]
    pub fn for_tests() -> AuditKey {
        AuditKey([7; KEY_BYTES])
    }

    /// A key from its 64 hex digits, for unit tests.
    #[cfg(test)]
    pub fn load_hex(text: &str) -> AuditKey {
        let mut key = [0u8; KEY_BYTES];
        hex::decode_to_slice(text, &mut key).expect("64 hex digits");
        AuditKey(key)
    }

    /// Reads the key file at `path`; `None` when there is none.
    pub fn load(path: &Path) -> Result<Option<AuditKey>, StoreError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(file_error(path, format!("cannot read the audit key: {e}"))),
        };
        let digits = text.trim();
        let mut key = [0u8; KEY_BYTES];
        hex::decode_to_slice(digits, &mut key).map_err(|_| {
            file_error(
                path,
                format!(
                    "the audit key must be {} hex digits on one line; found {} characters",
                    2 * KEY_BYTES,
                    digits.chars().count()
                ),
            )
        })?;
        Ok(Some(AuditKey(key)))
    }

    /// Makes a new random key and writes it to `path` (mode 0600, which must not exist yet).
    pub fn create(path: &Path) -> Result<AuditKey, StoreError> {
        let mut key = [0u8; KEY_BYTES];
        rand::fill(&mut key);
        let digits = hex::encode(key);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::create_dir_all(dir);
        }
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
        let fail =
            |e: std::io::Error| file_error(path, format!("cannot create the audit key: {e}"));
        let mut file = options.open(path).map_err(fail)?;
        writeln!(file, "{digits}").map_err(fail)?;
        file.sync_all().map_err(fail)?;
        tracing::info!(path = %path.display(), "created the audit trail's key (keep it outside the database's backups)");
        Ok(AuditKey(key))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_created_key_reads_back_and_a_malformed_one_is_named() {
        let dir = std::env::temp_dir().join(format!("featherlift-key-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("audit.key");
        assert_eq!(AuditKey::load(&path).unwrap(), None);
        let key = AuditKey::create(&path).unwrap();
        assert_eq!(AuditKey::load(&path).unwrap(), Some(key));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        assert!(
            AuditKey::create(&path).is_err(),
            "an existing key is never replaced"
        );
        std::fs::write(&path, "abc\n").unwrap();
        let err = AuditKey::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("64 hex digits") && err.contains("found 3"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
