//! The control lease: at most one holder per cell (an operator session), identified by a
//! random lease id that motion-affecting requests carry in `x-featherlift-lease`.
//!
//! ```text
//!   acquire(session) ─▶ Mutex<Option<Lease>> ─▶ granted, or held_by_other (the first wins)
//!   heartbeat(session, id) refreshes it; expire() (a 100 ms ticker) ends a silent lease,
//!   and the server then releases the cell's enabling: the arm stands still.
//! ```

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The current lease.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// The id the holder sends with each command.
    pub lease_id: String,
    /// The holder's session.
    pub session_id: u64,
    /// The holder's user name.
    pub username: String,
    last_heartbeat: Instant,
}

/// Why a lease operation was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LeaseError {
    /// Someone else holds it.
    #[error("the control lease is held by {holder}; it must be released (or lapse) first")]
    HeldByOther {
        /// Their user name.
        holder: String,
    },
    /// The caller does not hold it.
    #[error("this command needs the control lease; acquire it first (POST /api/lease)")]
    NotHeld,
    /// The caller holds it but sent no or another id.
    #[error("the x-featherlift-lease header is missing or does not match the current lease")]
    BadToken,
}

/// The lease of one cell.
#[derive(Debug)]
pub struct LeaseManager {
    current: Mutex<Option<Lease>>,
    timeout: Duration,
}

impl LeaseManager {
    /// A lease lost after `timeout` without heartbeat.
    pub fn new(timeout: Duration) -> Self {
        Self {
            current: Mutex::new(None),
            timeout,
        }
    }

    fn slot(&self) -> std::sync::MutexGuard<'_, Option<Lease>> {
        self.current
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// The timeout.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// The current lease.
    pub fn current(&self) -> Option<Lease> {
        self.slot().clone()
    }

    /// Grants the lease to `session_id` unless another session holds it. Acquiring again by
    /// the holder returns the same lease. The bool is true when newly granted.
    pub fn acquire(&self, session_id: u64, username: &str) -> Result<(Lease, bool), LeaseError> {
        let mut slot = self.slot();
        match slot.as_mut() {
            Some(lease) if lease.session_id == session_id => {
                lease.last_heartbeat = Instant::now();
                Ok((lease.clone(), false))
            }
            Some(lease) => Err(LeaseError::HeldByOther {
                holder: lease.username.clone(),
            }),
            None => {
                let lease = Lease {
                    lease_id: crate::auth::random_token(),
                    session_id,
                    username: username.to_owned(),
                    last_heartbeat: Instant::now(),
                };
                *slot = Some(lease.clone());
                Ok((lease, true))
            }
        }
    }

    /// Checks that `session_id` holds the lease and `token` is its id.
    pub fn check(&self, session_id: u64, token: Option<&str>) -> Result<Lease, LeaseError> {
        let slot = self.slot();
        match slot.as_ref() {
            Some(lease) if lease.session_id == session_id => match token {
                Some(t) if t == lease.lease_id => Ok(lease.clone()),
                _ => Err(LeaseError::BadToken),
            },
            Some(lease) => Err(LeaseError::HeldByOther {
                holder: lease.username.clone(),
            }),
            None => Err(LeaseError::NotHeld),
        }
    }

    /// Refreshes the holder's lease.
    pub fn heartbeat(&self, session_id: u64, token: Option<&str>) -> Result<Lease, LeaseError> {
        let mut slot = self.slot();
        match slot.as_mut() {
            Some(lease) if lease.session_id == session_id => match token {
                Some(t) if t == lease.lease_id => {
                    lease.last_heartbeat = Instant::now();
                    Ok(lease.clone())
                }
                _ => Err(LeaseError::BadToken),
            },
            Some(lease) => Err(LeaseError::HeldByOther {
                holder: lease.username.clone(),
            }),
            None => Err(LeaseError::NotHeld),
        }
    }

    /// Releases the lease if `session_id` holds it; returns it.
    pub fn release(&self, session_id: u64) -> Option<Lease> {
        let mut slot = self.slot();
        if slot.as_ref().is_some_and(|l| l.session_id == session_id) {
            slot.take()
        } else {
            None
        }
    }

    /// Ends the lease when its heartbeat is older than the timeout or `alive` says the
    /// session is gone; returns the ended lease.
    pub fn expire(&self, alive: impl Fn(u64) -> bool) -> Option<Lease> {
        let mut slot = self.slot();
        let stale = slot
            .as_ref()
            .is_some_and(|l| l.last_heartbeat.elapsed() > self.timeout || !alive(l.session_id));
        if stale { slot.take() } else { None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_holder_and_the_token_must_match() {
        let lease = LeaseManager::new(Duration::from_secs(2));
        let (granted, new) = lease.acquire(1, "ann").unwrap();
        assert!(new);
        assert_eq!(
            lease.acquire(2, "bob"),
            Err(LeaseError::HeldByOther {
                holder: "ann".into()
            })
        );
        assert_eq!(
            lease.acquire(1, "ann").unwrap().0.lease_id,
            granted.lease_id
        );
        assert!(lease.check(1, Some(&granted.lease_id)).is_ok());
        assert_eq!(lease.check(1, Some("stale")), Err(LeaseError::BadToken));
        assert_eq!(lease.check(1, None), Err(LeaseError::BadToken));
        assert!(matches!(
            lease.check(2, Some(&granted.lease_id)),
            Err(LeaseError::HeldByOther { .. })
        ));
        assert!(lease.release(2).is_none());
        assert!(lease.release(1).is_some());
        assert_eq!(
            lease.check(1, Some(&granted.lease_id)),
            Err(LeaseError::NotHeld)
        );
    }

    #[test]
    fn a_silent_lease_expires() {
        let lease = LeaseManager::new(Duration::from_millis(30));
        lease.acquire(1, "ann").unwrap();
        assert!(lease.expire(|_| true).is_none());
        std::thread::sleep(Duration::from_millis(50));
        assert!(lease.expire(|_| true).is_some());
        lease.acquire(1, "ann").unwrap();
        assert!(
            lease.expire(|_| false).is_some(),
            "a revoked session loses the lease at once"
        );
    }
}
