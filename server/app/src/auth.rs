//! Authentication: Argon2id password hashes, sessions with idle and absolute expiry and
//! server-side revocation, and a login rate limiter.
//!
//! ```text
//!   POST /api/session ─▶ LoginLimiter::check ─▶ verify (blocking pool) ─▶ Sessions::create
//!   every request     ─▶ Sessions::touch(token) ─▶ Session (id, user, role) or 401
//! ```
//! Tokens are 256 random bits from the thread CSPRNG, hex; they travel in the
//! `featherlift_session` cookie (HttpOnly, SameSite=Strict) or an `Authorization: Bearer` header,
//! never in a URL.

use argon2::Argon2;
use argon2::password_hash::{PasswordHash, PasswordHasher, PasswordVerifier, SaltString};
use featherlift_protocol::auth::Role;
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The session cookie's name.
pub const SESSION_COOKIE: &str = "featherlift_session";

/// Hashes `password` with Argon2id (default parameters, random salt) as a PHC string.
pub fn hash_password(password: &str) -> Result<String, String> {
    let mut salt = [0u8; 16];
    rand::fill(&mut salt);
    let salt = SaltString::encode_b64(&salt).map_err(|e| e.to_string())?;
    Argon2::default()
        .hash_password(password.as_bytes(), &salt)
        .map(|h| h.to_string())
        .map_err(|e| e.to_string())
}

/// True when `password` matches the PHC string `hash`.
pub fn verify_password(hash: &str, password: &str) -> bool {
    PasswordHash::new(hash).is_ok_and(|parsed| {
        Argon2::default()
            .verify_password(password.as_bytes(), &parsed)
            .is_ok()
    })
}

/// A random token: 32 bytes, hex.
pub fn random_token() -> String {
    let mut bytes = [0u8; 32];
    rand::fill(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A random password for the first engineer: 20 characters from an unambiguous alphabet.
pub fn random_password() -> String {
    const ALPHABET: &[u8] = b"abcdefghijkmnpqrstuvwxyzABCDEFGHJKLMNPQRSTUVWXYZ23456789";
    let mut bytes = [0u8; 20];
    rand::fill(&mut bytes);
    bytes
        .iter()
        .map(|b| ALPHABET[*b as usize % ALPHABET.len()] as char)
        .collect()
}

/// A signed-in session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Session {
    /// Unique per session (the cell's enabling holder id).
    pub id: u64,
    /// User name.
    pub username: String,
    /// Role.
    pub role: Role,
    /// The client address at login.
    pub source: String,
    /// Absolute end, Unix ms.
    pub expires_at_unix_ms: u64,
    created: Instant,
    last_seen: Instant,
}

/// All sessions, by token.
#[derive(Debug)]
pub struct Sessions {
    by_token: Mutex<HashMap<String, Session>>,
    next_id: Mutex<u64>,
    idle: Duration,
    lifetime: Duration,
}

impl Sessions {
    /// Sessions that end after `idle` without a request or `lifetime` after login.
    pub fn new(idle: Duration, lifetime: Duration) -> Self {
        Self {
            by_token: Mutex::new(HashMap::new()),
            next_id: Mutex::new(1),
            idle,
            lifetime,
        }
    }

    fn map(&self) -> std::sync::MutexGuard<'_, HashMap<String, Session>> {
        self.by_token
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// The idle timeout.
    pub fn idle(&self) -> Duration {
        self.idle
    }

    /// Opens a session; returns its token.
    pub fn create(&self, username: &str, role: Role, source: &str) -> (String, Session) {
        let id = {
            let mut next = self
                .next_id
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let id = *next;
            *next += 1;
            id
        };
        let now = Instant::now();
        let session = Session {
            id,
            username: username.to_owned(),
            role,
            source: source.to_owned(),
            expires_at_unix_ms: crate::store::now_unix_ms() + self.lifetime.as_millis() as u64,
            created: now,
            last_seen: now,
        };
        let token = random_token();
        self.map().insert(token.clone(), session.clone());
        (token, session)
    }

    /// The live session of `token` (refreshing its idle timer), or None (expired ones are
    /// removed).
    pub fn touch(&self, token: &str) -> Option<Session> {
        let mut map = self.map();
        let now = Instant::now();
        let session = map.get_mut(token)?;
        if now.duration_since(session.last_seen) > self.idle
            || now.duration_since(session.created) > self.lifetime
        {
            map.remove(token);
            return None;
        }
        session.last_seen = now;
        Some(session.clone())
    }

    /// The live session of `token` without refreshing it.
    pub fn peek(&self, token: &str) -> Option<Session> {
        let map = self.map();
        let now = Instant::now();
        map.get(token)
            .filter(|s| {
                now.duration_since(s.last_seen) <= self.idle
                    && now.duration_since(s.created) <= self.lifetime
            })
            .cloned()
    }

    /// True while session `id` exists and has not expired.
    pub fn is_alive(&self, id: u64) -> bool {
        let now = Instant::now();
        self.map().values().any(|s| {
            s.id == id
                && now.duration_since(s.last_seen) <= self.idle
                && now.duration_since(s.created) <= self.lifetime
        })
    }

    /// Ends the session of `token`.
    pub fn revoke(&self, token: &str) -> Option<Session> {
        self.map().remove(token)
    }

    /// Ends every session of `username`; returns their ids.
    pub fn revoke_user(&self, username: &str) -> Vec<u64> {
        let mut map = self.map();
        let ids: Vec<u64> = map
            .values()
            .filter(|s| s.username == username)
            .map(|s| s.id)
            .collect();
        map.retain(|_, s| s.username != username);
        ids
    }

    /// Removes expired sessions; returns how many remain.
    pub fn sweep(&self) -> usize {
        let now = Instant::now();
        let mut map = self.map();
        map.retain(|_, s| {
            now.duration_since(s.last_seen) <= self.idle
                && now.duration_since(s.created) <= self.lifetime
        });
        map.len()
    }
}

/// Counts failed logins per key (`user:<name>`, `ip:<address>`) and locks a key out for a while
/// after too many: `max_failures` for a user name, four times that for a client address (a
/// shared HMI station must not be locked by one user's typos, a password sprayer must).
#[derive(Debug)]
pub struct LoginLimiter {
    failures: Mutex<HashMap<String, (u32, Option<Instant>)>>,
    max_failures: u32,
    lockout: Duration,
}

impl LoginLimiter {
    /// `max_failures` failures lock a key out for `lockout`.
    pub fn new(max_failures: u32, lockout: Duration) -> Self {
        Self {
            failures: Mutex::new(HashMap::new()),
            max_failures,
            lockout,
        }
    }

    fn map(&self) -> std::sync::MutexGuard<'_, HashMap<String, (u32, Option<Instant>)>> {
        self.failures
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Remaining lockout of any of `keys`, if locked.
    pub fn locked(&self, keys: &[&str]) -> Option<Duration> {
        let mut map = self.map();
        let now = Instant::now();
        let mut worst = None;
        for key in keys {
            if let Some((_, Some(until))) = map.get(*key).copied() {
                if until > now {
                    worst = Some(worst.map_or(until - now, |w: Duration| w.max(until - now)));
                } else {
                    map.remove(*key);
                }
            }
        }
        worst
    }

    /// Counts a failure for each key.
    pub fn fail(&self, keys: &[&str]) {
        let mut map = self.map();
        for key in keys {
            let entry = map.entry((*key).to_owned()).or_insert((0, None));
            entry.0 += 1;
            let max = if key.starts_with("ip:") {
                self.max_failures.saturating_mul(4)
            } else {
                self.max_failures
            };
            if entry.0 >= max {
                entry.1 = Some(Instant::now() + self.lockout);
                entry.0 = 0;
            }
        }
    }

    /// Clears the keys after a success.
    pub fn succeed(&self, keys: &[&str]) {
        let mut map = self.map();
        for key in keys {
            map.remove(*key);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argon2id_hashes_verify_only_the_right_password() {
        let hash = hash_password("correct horse").unwrap();
        assert!(hash.starts_with("$argon2id$"), "{hash}");
        assert!(verify_password(&hash, "correct horse"));
        assert!(!verify_password(&hash, "correct horsf"));
        assert!(!verify_password("not a hash", "x"));
    }

    #[test]
    fn sessions_expire_when_idle_and_can_be_revoked() {
        let sessions = Sessions::new(Duration::from_millis(50), Duration::from_secs(60));
        let (token, s) = sessions.create("ann", Role::Operator, "127.0.0.1");
        assert_eq!(sessions.touch(&token).map(|x| x.id), Some(s.id));
        std::thread::sleep(Duration::from_millis(80));
        assert!(sessions.touch(&token).is_none());
        let (token, _) = sessions.create("ann", Role::Operator, "127.0.0.1");
        assert_eq!(sessions.revoke_user("ann").len(), 1);
        assert!(sessions.touch(&token).is_none());
    }

    #[test]
    fn the_limiter_locks_out_after_max_failures() {
        let limiter = LoginLimiter::new(3, Duration::from_secs(60));
        for _ in 0..2 {
            limiter.fail(&["user:ann"]);
            assert!(limiter.locked(&["user:ann"]).is_none());
        }
        limiter.fail(&["user:ann"]);
        assert!(limiter.locked(&["user:ann", "ip:x"]).is_some());
        assert!(limiter.locked(&["user:bob"]).is_none());
    }
}
