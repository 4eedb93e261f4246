//! The control lease: a single point of control per cell.
//!
//! One operator session at a time holds the lease (`POST /api/lease`), which answers a
//! [`LeaseGrant`] with a `lease_id`. Every motion-affecting request must carry that id in the
//! [`LEASE_HEADER`] header. The holder sends `POST /api/lease/heartbeat` with
//! [`HeartbeatRequest`] at least every 100 ms: `enabling: true` while the enabling (hold-to-run)
//! button is held, which keeps the cell's enabling alive (it lapses 200 ms after the last
//! heartbeat and the arm stands still; a lapsed enabling must be taken again by the next
//! `enabling: true`). With no heartbeat at all for `lease_timeout_ms` the lease is lost. A
//! supervisor never holds the lease.

use serde::{Deserialize, Serialize};

/// The request header that carries the lease id on motion-affecting commands.
pub const LEASE_HEADER: &str = "x-featherlift-lease";

/// `GET /api/lease`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseStatus {
    /// The user who holds the lease, if any.
    pub holder: Option<String>,
    /// True when the caller's session holds it.
    pub held_by_you: bool,
    /// True while the holder's enabling (hold-to-run) is alive in the cell.
    pub enabling: bool,
    /// The lease is lost after this long without a heartbeat, ms.
    pub lease_timeout_ms: u64,
}

/// `POST /api/lease` answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseGrant {
    /// The id to send in [`LEASE_HEADER`].
    pub lease_id: String,
    /// The lease now.
    pub status: LeaseStatus,
}

/// `POST /api/lease/heartbeat`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeartbeatRequest {
    /// True while the enabling button is held.
    pub enabling: bool,
}
