//! Users, roles and sessions.

use serde::{Deserialize, Serialize};

/// What a user may do (enforced by the server on every endpoint and WebSocket message).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Works at the cell: control lease, guiding, calibration runs, unload, assembly sessions.
    Operator,
    /// Watches (read-only) and may request a protective stop; never holds the lease.
    Supervisor,
    /// Settings, loads library, users, accepting calibrations; read access to everything.
    Engineer,
}

impl Role {
    /// The snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Operator => "operator",
            Role::Supervisor => "supervisor",
            Role::Engineer => "engineer",
        }
    }

    /// Parses the snake_case name.
    pub fn parse(text: &str) -> Option<Role> {
        match text {
            "operator" => Some(Role::Operator),
            "supervisor" => Some(Role::Supervisor),
            "engineer" => Some(Role::Engineer),
            _ => None,
        }
    }
}

/// `POST /api/session`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LoginRequest {
    /// User name.
    pub username: String,
    /// Password.
    pub password: String,
}

/// The signed-in session, `GET /api/session`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionInfo {
    /// User name.
    pub username: String,
    /// Role.
    pub role: Role,
    /// When the session ends at the latest, Unix ms.
    pub expires_at_unix_ms: u64,
    /// The session also ends after this long without a request, ms.
    pub idle_timeout_ms: u64,
}

/// Answer to a successful login. The token is also set as the `featherlift_session` cookie.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LoginResponse {
    /// The session.
    pub session: SessionInfo,
    /// Bearer token for headless clients (`Authorization: Bearer <token>`).
    pub token: String,
}

/// A demonstration account of the simulated cell, shown on the login page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DemoAccount {
    /// User name.
    pub username: String,
    /// Password (demo only; refused by configurations with real drivers).
    pub password: String,
    /// Role.
    pub role: Role,
}

/// `GET /api/demo-accounts`: empty unless the configuration seeds demo accounts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DemoAccounts {
    /// The accounts.
    pub accounts: Vec<DemoAccount>,
}

/// `POST /api/users` (engineer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct UserCreate {
    /// User name: 1..=64 characters of `[A-Za-z0-9._-]`.
    pub username: String,
    /// Password: 10..=256 characters, not the user name.
    pub password: String,
    /// Role.
    pub role: Role,
}

/// `PUT /api/session/password`: the signed-in user changes their own password. A wrong
/// `current_password` is refused `403 bad_credentials` and counts as a failed sign-in.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PasswordChange {
    /// The password in force now.
    pub current_password: String,
    /// The new password: 10..=256 characters, not the user name.
    pub new_password: String,
}

/// `POST /api/users/{username}/password` (engineer): sets the user's password, enables the
/// account again if it was disabled, and signs out every session of the user.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PasswordReset {
    /// The new password: 10..=256 characters, not the user name.
    pub new_password: String,
}

/// A user account as listed by `GET /api/users` (engineer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct UserInfo {
    /// User name.
    pub username: String,
    /// Role.
    pub role: Role,
    /// False once disabled (all its sessions are revoked).
    pub enabled: bool,
}

/// `GET /api/users`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct UserList {
    /// The accounts.
    pub users: Vec<UserInfo>,
}
