//! The control lease: a single point of control per cell.
//!
//! One operator session at a time holds the lease (`POST /api/lease`), which answers a
//! [`LeaseGrant`] with a `lease_id`. Every motion-affecting request must carry that id in the
//! [`LEASE_HEADER`] header. The holder sends `POST /api/lease/heartbeat` with
//! [`HeartbeatRequest`] at least every 100 ms. The enabling (hold-to-run) follows the button:
//!
//! ```text
//!   button pressed (1 → 2) ─▶ {"enabling": true, "press": true}   once: takes the enabling
//!   still held             ─▶ {"enabling": true}                  keeps it (every ≤ 100 ms)
//!   released (→ 1)         ─▶ {"enabling": false}                 releases it
//! ```
//! The cell's enabling lapses 200 ms after the last heartbeat it took, and the arm stands still.
//! A lapsed enabling never comes back by itself: a plain `{"enabling": true}` only keeps an
//! enabling that is still alive, and otherwise answers 409 with the code
//! [`crate::ErrorCode::EnablingLapsed`] and changes nothing; the technician must release the
//! button and press it again (a new `press`). With no heartbeat at all for `lease_timeout_ms`
//! the lease is lost. A supervisor never holds the lease.

use serde::{Deserialize, Serialize};

/// The request header that carries the lease id on motion-affecting commands.
pub const LEASE_HEADER: &str = "x-featherlift-lease";

/// `GET /api/lease`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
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
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LeaseGrant {
    /// The id to send in [`LEASE_HEADER`].
    pub lease_id: String,
    /// The lease now.
    pub status: LeaseStatus,
}

/// `POST /api/lease/heartbeat`: `{"enabling": bool, "press": bool}` (`press` may be left out:
/// false).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct HeartbeatRequest {
    /// True while the enabling button is held.
    pub enabling: bool,
    /// True on the first heartbeat after the button was pressed (the 1 → 2 edge): only such a
    /// heartbeat may take the enabling. Needs `enabling: true`.
    #[serde(default)]
    pub press: bool,
}

impl HeartbeatRequest {
    /// The first heartbeat after a press: takes the enabling.
    pub const PRESS: Self = Self {
        enabling: true,
        press: true,
    };
    /// The button is still held: keeps an enabling that is alive.
    pub const HELD: Self = Self {
        enabling: true,
        press: false,
    };
    /// The button is released (or no hold-to-run is in use).
    pub const RELEASED: Self = Self {
        enabling: false,
        press: false,
    };

    /// The heartbeat for a button that is `held`, with `press` on the beat after a press.
    pub fn new(held: bool, press: bool) -> Self {
        Self {
            enabling: held,
            press: held && press,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::HeartbeatRequest;

    #[test]
    fn press_defaults_to_false_and_round_trips() {
        let plain: HeartbeatRequest = serde_json::from_str(r#"{"enabling": true}"#).unwrap();
        assert_eq!(plain, HeartbeatRequest::HELD);
        let text = serde_json::to_string(&HeartbeatRequest::PRESS).unwrap();
        assert_eq!(text, r#"{"enabling":true,"press":true}"#);
        assert_eq!(
            serde_json::from_str::<HeartbeatRequest>(&text).unwrap(),
            HeartbeatRequest::PRESS
        );
        assert!(serde_json::from_str::<HeartbeatRequest>(r#"{"enabling": true, "x": 1}"#).is_err());
    }

    #[test]
    fn a_released_button_never_presses() {
        assert_eq!(
            HeartbeatRequest::new(false, true),
            HeartbeatRequest::RELEASED
        );
        assert_eq!(HeartbeatRequest::new(true, true), HeartbeatRequest::PRESS);
        assert_eq!(HeartbeatRequest::new(true, false), HeartbeatRequest::HELD);
    }
}
