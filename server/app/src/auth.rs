//! Authentication: Argon2id password hashes, sessions with idle and absolute expiry and
//! server-side revocation, and a login rate limiter.
//!
//! ```text
//!   POST /api/session ─▶ LoginLimiter::begin (slot) ─▶ HashPool (permit or 429) ─▶ Sessions::create
//!   every request     ─▶ Sessions::touch(token) ─▶ Session (id, user, role) or 401
//!   POST /api/stop    ─▶ Sessions::for_stop(token) ─▶ also a session that went idle
//! ```
//! Tokens are 256 random bits from the thread CSPRNG, hex; they travel in the
//! `featherlift_session` cookie (HttpOnly, SameSite=Strict) or an `Authorization: Bearer` header,
//! never in a URL.
//!
//! A session that passed its idle timeout is signed out for everything but STOP: the page that
//! still shows its STOP button may press it until the session's absolute lifetime ends (the
//! stop is audited under the session's user). A revoked session (sign-out, account disabled)
//! is gone for STOP too. [`Sessions::sweep`] (run periodically) drops sessions past their
//! lifetime.

mod hasher;
pub mod limiter;
pub mod password;

pub use hasher::HashPool;
pub use limiter::{LoginLimiter, Refusal as LimiterRefusal, Slot, address_key, user_key};

use featherlift_protocol::auth::Role;
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The session cookie's name.
pub const SESSION_COOKIE: &str = "featherlift_session";

/// Hashes `password` with Argon2id (default parameters, random salt) as a PHC string.
pub fn hash_password(password: &str) -> Result<String, String> {
    password::hash_with(&mut password::Memory::new(), password)
}

/// True when `password` matches the PHC string `hash`.
pub fn verify_password(hash: &str, password: &str) -> bool {
    password::verify_with(&mut password::Memory::new(), hash, password)
}

/// A random token: 32 bytes, hex.
pub fn random_token() -> String {
    let mut bytes = [0u8; 32];
    rand::fill(&mut bytes);
    hex::encode(bytes)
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
    /// Set once the idle timeout passed: from then on the session may only STOP.
    idle_expired: bool,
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
            idle_expired: false,
        };
        let token = random_token();
        self.map().insert(token.clone(), session.clone());
        (token, session)
    }

    fn past_lifetime(&self, s: &Session, now: Instant) -> bool {
        now.duration_since(s.created) > self.lifetime
    }

    /// Marks `s` idle-expired when its idle timeout passed; true while it is live.
    fn still_live(&self, s: &mut Session, now: Instant) -> bool {
        if !s.idle_expired && now.duration_since(s.last_seen) > self.idle {
            s.idle_expired = true;
        }
        !s.idle_expired && !self.past_lifetime(s, now)
    }

    /// The live session of `token` (refreshing its idle timer), or None. A session past its
    /// lifetime is removed; one past its idle timeout is kept for STOP only.
    pub fn touch(&self, token: &str) -> Option<Session> {
        let mut map = self.map();
        let now = Instant::now();
        let session = map.get_mut(token)?;
        if self.past_lifetime(session, now) {
            map.remove(token);
            return None;
        }
        if !self.still_live(session, now) {
            return None;
        }
        session.last_seen = now;
        Some(session.clone())
    }

    /// The live session of `token` without refreshing it.
    pub fn peek(&self, token: &str) -> Option<Session> {
        let mut map = self.map();
        let now = Instant::now();
        let session = map.get_mut(token)?;
        self.still_live(session, now).then(|| session.clone())
    }

    /// The session of `token` for a STOP: live, or idle-expired but within its lifetime; with
    /// `true` when it had gone idle. Does not refresh it.
    pub fn for_stop(&self, token: &str) -> Option<(Session, bool)> {
        let mut map = self.map();
        let now = Instant::now();
        let session = map.get_mut(token)?;
        if self.past_lifetime(session, now) {
            return None;
        }
        let live = self.still_live(session, now);
        Some((session.clone(), !live))
    }

    /// True while session `id` exists and is live.
    pub fn is_alive(&self, id: u64) -> bool {
        let now = Instant::now();
        self.map()
            .values_mut()
            .any(|s| s.id == id && self.still_live(s, now))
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

    /// Ends every session of `username` but the one of token `keep` (the caller's own); returns
    /// their ids.
    pub fn revoke_user_except(&self, username: &str, keep: &str) -> Vec<u64> {
        let mut map = self.map();
        let ids: Vec<u64> = map
            .iter()
            .filter(|(token, s)| s.username == username && token.as_str() != keep)
            .map(|(_, s)| s.id)
            .collect();
        map.retain(|token, s| s.username != username || token == keep);
        ids
    }

    /// Removes sessions past their lifetime and marks idle ones; returns how many are live.
    pub fn sweep(&self) -> usize {
        let now = Instant::now();
        let mut map = self.map();
        map.retain(|_, s| !self.past_lifetime(s, now));
        map.values_mut()
            .filter_map(|s| self.still_live(s, now).then_some(()))
            .count()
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
        assert!(
            sessions.peek(&token).is_none(),
            "an idle session is not revived"
        );
        assert_eq!(
            sessions.for_stop(&token).map(|(x, idle)| (x.id, idle)),
            Some((s.id, true))
        );
        assert!(!sessions.is_alive(s.id));
        assert_eq!(sessions.sweep(), 0);
        assert!(
            sessions.for_stop(&token).is_some(),
            "kept for STOP until its lifetime ends"
        );
        let (token, _) = sessions.create("ann", Role::Operator, "127.0.0.1");
        assert_eq!(sessions.revoke_user("ann").len(), 2, "the idle one too");
        assert!(sessions.touch(&token).is_none());
    }

    #[test]
    fn revoking_a_users_other_sessions_keeps_the_callers_and_other_users() {
        let sessions = Sessions::new(Duration::from_secs(60), Duration::from_secs(60));
        let (mine, me) = sessions.create("ann", Role::Operator, "127.0.0.1");
        let (other, them) = sessions.create("ann", Role::Operator, "10.0.0.2");
        let (bob, _) = sessions.create("bob", Role::Operator, "127.0.0.1");
        assert_eq!(sessions.revoke_user_except("ann", &mine), vec![them.id]);
        assert_eq!(sessions.touch(&mine).map(|s| s.id), Some(me.id));
        assert!(sessions.touch(&other).is_none());
        assert!(sessions.touch(&bob).is_some());
    }
}
