//! The control lease: at most one holder per cell (an operator session), identified by a
//! random lease id that motion-affecting requests carry in `x-featherlift-lease`.
//!
//! ```text
//!   acquire(session) ─▶ Mutex<Option<Lease>> ─▶ granted, or held_by_other (the first wins)
//!   heartbeat(session, id) refreshes it; expire() (a 100 ms ticker) ends a silent lease,
//!   and the server then releases the cell's enabling: the arm stands still.
//! ```
//! The lease also remembers when the cell last took the holder's enabling heartbeat
//! ([`LeaseManager::enabling_kept`]), so that a heartbeat finding the enabling lapsed can say
//! how long ago, and the lapse is audited once ([`LeaseManager::enabling_lapse`]).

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
    enabling: EnablingRecord,
}

/// The holder's enabling as the server saw the cell take it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct EnablingRecord {
    /// When the cell last took a press or heartbeat of this holder (None: not since it ended).
    kept_at: Option<Instant>,
    /// The end of this enabling has been reported (audited) already.
    end_reported: bool,
}

/// What [`LeaseManager::enabling_lapse`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnablingEnd {
    /// Time since the cell last took a heartbeat of this enabling (None: it was released, or
    /// never taken under this lease).
    pub since_last_beat: Option<Duration>,
    /// True the first time this end is reported (audit it then, not on every heartbeat).
    pub first_report: bool,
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
                    enabling: EnablingRecord::default(),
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

    fn with_holder<T>(
        &self,
        session_id: u64,
        f: impl FnOnce(&mut EnablingRecord) -> T,
    ) -> Option<T> {
        let mut slot = self.slot();
        slot.as_mut()
            .filter(|l| l.session_id == session_id)
            .map(|l| f(&mut l.enabling))
    }

    /// The cell took a press or heartbeat of the holder's enabling just now.
    pub fn enabling_kept(&self, session_id: u64) {
        self.with_holder(session_id, |e| {
            *e = EnablingRecord {
                kept_at: Some(Instant::now()),
                end_reported: false,
            }
        });
    }

    /// The holder released the enabling.
    pub fn enabling_released(&self, session_id: u64) {
        self.with_holder(session_id, |e| *e = EnablingRecord::default());
    }

    /// The cell found the holder's enabling not alive: how long since its last heartbeat, and
    /// whether this is the first report of that end. None when `session_id` holds no lease.
    pub fn enabling_lapse(&self, session_id: u64) -> Option<EnablingEnd> {
        self.with_holder(session_id, |e| {
            let first_report = !e.end_reported;
            e.end_reported = true;
            EnablingEnd {
                since_last_beat: e.kept_at.map(|t| t.elapsed()),
                first_report,
            }
        })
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
    fn an_enabling_end_is_reported_once_per_enabling() {
        let lease = LeaseManager::new(Duration::from_secs(2));
        assert_eq!(lease.enabling_lapse(1), None, "no lease");
        lease.acquire(1, "ann").unwrap();
        let never = lease.enabling_lapse(1).unwrap();
        assert_eq!((never.since_last_beat, never.first_report), (None, true));
        lease.enabling_kept(1);
        std::thread::sleep(Duration::from_millis(20));
        let lapse = lease.enabling_lapse(1).unwrap();
        assert!(lapse.first_report);
        assert!(lapse.since_last_beat.unwrap() >= Duration::from_millis(20));
        let again = lease.enabling_lapse(1).unwrap();
        assert!(!again.first_report, "reported once");
        assert!(again.since_last_beat >= lapse.since_last_beat);
        assert_eq!(
            lease.enabling_lapse(2),
            None,
            "another session holds no lease"
        );
        lease.enabling_kept(1);
        assert!(
            lease.enabling_lapse(1).unwrap().first_report,
            "a new enabling"
        );
        lease.enabling_released(1);
        assert_eq!(lease.enabling_lapse(1).unwrap().since_last_beat, None);
        lease.release(1);
        lease.acquire(1, "ann").unwrap();
        assert_eq!(
            lease.enabling_lapse(1).unwrap().since_last_beat,
            None,
            "a new lease starts with no enabling"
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
