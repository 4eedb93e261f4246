//! The login limiter: failed sign-ins counted per key (`user:<name>`, `ip:<address>`), each key
//! locked out on its own after too many.
//!
//! A sign-in takes a [`Slot`] before its password is hashed: [`LoginLimiter::begin`] refuses at
//! once when a key is locked, or when the failures already counted plus the attempts still in
//! flight reach the key's limit, so parallel attempts cannot outrun the count. The slot ends as a
//! failure unless [`Slot::succeeded`] (or [`Slot::not_tried`]) is called: a request dropped
//! while its hash runs counts as a failure.
//!
//! A success clears the user key's failures and leaves the address key's alone: a sprayer's
//! address is not unlocked by signing in with a valid account. A key's failures are forgotten
//! [`FAILURE_WINDOW`] after its last failure, and a lockout ends after `lockout`.
//! The limit is `max_failures` per user name and four times that per address (a shared HMI
//! station must not be locked by one user's typos, a password sprayer must). Only the password
//! path is limited: STOP and every other signed-in request never pass here.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How long a key's failures are remembered after its last failure.
pub const FAILURE_WINDOW: Duration = Duration::from_secs(15 * 60);

/// Longest user name kept in a key (longer names are cut; no valid user name is longer).
pub const MAX_KEY_USERNAME_CHARS: usize = 64;

#[derive(Debug, Clone, Copy)]
struct Entry {
    failures: u32,
    in_flight: u32,
    locked_until: Option<Instant>,
    last_failure: Instant,
}

impl Entry {
    fn new(now: Instant) -> Self {
        Self {
            failures: 0,
            in_flight: 0,
            locked_until: None,
            last_failure: now,
        }
    }

    /// Ends a lockout that has run out and forgets failures older than the window.
    fn refresh(&mut self, now: Instant) {
        if self.locked_until.is_some_and(|until| until <= now) {
            self.locked_until = None;
            self.failures = 0;
        }
        if now.duration_since(self.last_failure) > FAILURE_WINDOW {
            self.failures = 0;
        }
    }

    fn is_idle(&self) -> bool {
        self.failures == 0 && self.in_flight == 0 && self.locked_until.is_none()
    }
}

/// Why [`LoginLimiter::begin`] refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A key is locked out for this much longer.
    Locked(Duration),
    /// Attempts in flight would reach a key's limit; they decide first.
    Busy,
}

/// The limiter (see the module doc).
#[derive(Debug)]
pub struct LoginLimiter {
    entries: Mutex<HashMap<String, Entry>>,
    max_failures: u32,
    lockout: Duration,
}

/// The key of a user name.
pub fn user_key(username: &str) -> String {
    let name: String = username.chars().take(MAX_KEY_USERNAME_CHARS).collect();
    format!("user:{name}")
}

/// The key of a client address.
pub fn address_key(source: &str) -> String {
    format!("ip:{source}")
}

impl LoginLimiter {
    /// `max_failures` failures lock a user key out for `lockout` (an address key: four times as
    /// many).
    pub fn new(max_failures: u32, lockout: Duration) -> Self {
        Self {
            entries: Mutex::new(HashMap::new()),
            max_failures,
            lockout,
        }
    }

    fn map(&self) -> std::sync::MutexGuard<'_, HashMap<String, Entry>> {
        self.entries
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn limit(&self, key: &str) -> u32 {
        if key.starts_with("ip:") {
            self.max_failures.saturating_mul(4)
        } else {
            self.max_failures
        }
    }

    /// Takes a slot for an attempt on `keys`, atomically with the check.
    pub fn begin(&self, keys: [String; 2]) -> Result<Slot<'_>, Refusal> {
        let now = Instant::now();
        let mut map = self.map();
        let mut locked: Option<Duration> = None;
        let mut busy = false;
        for key in &keys {
            let Some(entry) = map.get_mut(key) else {
                continue;
            };
            entry.refresh(now);
            if let Some(until) = entry.locked_until {
                let left = until - now;
                locked = Some(locked.map_or(left, |l| l.max(left)));
            } else if entry.failures + entry.in_flight >= self.limit(key) {
                busy = true;
            }
        }
        if let Some(left) = locked {
            return Err(Refusal::Locked(left));
        }
        if busy {
            return Err(Refusal::Busy);
        }
        for key in &keys {
            map.entry(key.clone())
                .or_insert_with(|| Entry::new(now))
                .in_flight += 1;
        }
        Ok(Slot {
            limiter: self,
            keys,
            outcome: Outcome::Failed,
        })
    }

    fn finish(&self, keys: &[String; 2], outcome: Outcome) {
        let now = Instant::now();
        let mut map = self.map();
        for key in keys {
            let limit = self.limit(key);
            let entry = map.entry(key.clone()).or_insert_with(|| Entry::new(now));
            entry.in_flight = entry.in_flight.saturating_sub(1);
            match outcome {
                Outcome::NotTried => continue,
                Outcome::Succeeded => {
                    if key.starts_with("user:") {
                        entry.failures = 0;
                    }
                    continue;
                }
                Outcome::Failed => {}
            }
            entry.failures += 1;
            entry.last_failure = now;
            if entry.failures >= limit {
                entry.locked_until = Some(now + self.lockout);
                entry.failures = 0;
            }
        }
    }

    /// Remaining lockout of `key`, if locked.
    pub fn locked(&self, key: &str) -> Option<Duration> {
        let now = Instant::now();
        let mut map = self.map();
        let entry = map.get_mut(key)?;
        entry.refresh(now);
        entry.locked_until.map(|until| until - now)
    }

    /// Drops entries that hold nothing any more; returns how many remain.
    pub fn sweep(&self) -> usize {
        let now = Instant::now();
        let mut map = self.map();
        map.retain(|_, e| {
            e.refresh(now);
            !e.is_idle()
        });
        map.len()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Failed,
    Succeeded,
    NotTried,
}

/// One attempt's hold on its keys; a failure unless [`Slot::succeeded`] or
/// [`Slot::not_tried`] is called.
#[derive(Debug)]
pub struct Slot<'a> {
    limiter: &'a LoginLimiter,
    keys: [String; 2],
    outcome: Outcome,
}

impl Slot<'_> {
    /// The password was right: the user key's failures are cleared, the address key's kept.
    pub fn succeeded(mut self) {
        self.outcome = Outcome::Succeeded;
    }

    /// No password was tried (the hasher was busy): the slot is given back uncounted.
    pub fn not_tried(mut self) {
        self.outcome = Outcome::NotTried;
    }
}

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        self.limiter.finish(&self.keys, self.outcome);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(user: &str, ip: &str) -> [String; 2] {
        [user_key(user), address_key(ip)]
    }

    #[test]
    fn attempts_in_flight_count_against_the_limit() {
        let limiter = LoginLimiter::new(3, Duration::from_secs(60));
        let slots: Vec<_> = (0..3)
            .map(|_| limiter.begin(keys("ann", "a")).unwrap())
            .collect();
        assert_eq!(limiter.begin(keys("ann", "a")).unwrap_err(), Refusal::Busy);
        drop(slots);
        assert!(matches!(
            limiter.begin(keys("ann", "b")),
            Err(Refusal::Locked(_))
        ));
        assert!(limiter.begin(keys("bob", "a")).is_ok());
    }

    #[test]
    fn a_success_clears_the_user_but_not_the_address() {
        let limiter = LoginLimiter::new(2, Duration::from_secs(60));
        for user in ["u1", "u2", "u3", "u4", "u5", "u6", "u7"] {
            drop(limiter.begin(keys(user, "spray")).unwrap());
            limiter.begin(keys("real", "spray")).unwrap().succeeded();
        }
        drop(limiter.begin(keys("u8", "spray")).unwrap());
        assert!(limiter.locked(&address_key("spray")).is_some());
        assert!(limiter.locked(&user_key("real")).is_none());
    }

    #[test]
    fn sweeping_drops_idle_entries_only() {
        let limiter = LoginLimiter::new(1, Duration::from_millis(20));
        drop(limiter.begin(keys("ann", "a")).unwrap());
        limiter.begin(keys("bob", "b")).unwrap().succeeded();
        assert_eq!(limiter.sweep(), 2, "ann locked and a with one failure stay");
        std::thread::sleep(Duration::from_millis(30));
        assert!(limiter.locked(&user_key("ann")).is_none());
        assert_eq!(
            limiter.sweep(),
            1,
            "the address keeps its failure for the window"
        );
    }
}
