//! Passwords: the policy every new password meets, a signed-in user's own change, and an
//! engineer's reset of another user's password.
//!
//! ```text
//!   PUT  /api/session/password          policy ─▶ limiter slot ─▶ hasher: verify current, hash new
//!                                       ─▶ store (hash + audit) ─▶ the user's other sessions end
//!   POST /api/users/{username}/password engineer ─▶ policy ─▶ hasher: hash new
//!                                       ─▶ store (hash, enabled + audit) ─▶ the user's sessions end
//! ```
//! Hashes run on the bounded hasher pool (busy: `429 too_many_logins` at once). A wrong current
//! password counts as a failed sign-in for the user and the address (`403 bad_credentials`; a
//! locked key: `429 too_many_attempts`). The audit rows name the user, never a password. Ended
//! sessions lose the control lease they held (the arm stands still).

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth};
use super::session::actor;
use crate::api::extract::ApiPath;
use crate::auth::{LimiterRefusal, address_key, password, user_key};
use crate::state::AppState;
use crate::store::{audit, records};
use axum::extract::State;
use axum::http::StatusCode;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::{PasswordChange, PasswordReset, Role};

/// Fewest characters of a password.
pub const MIN_PASSWORD_CHARS: usize = 10;
/// Most characters of a password.
pub const MAX_PASSWORD_CHARS: usize = 256;

/// Refuses (400 `invalid_value`, naming `field` and the rule) a password that is shorter than
/// [`MIN_PASSWORD_CHARS`], longer than [`MAX_PASSWORD_CHARS`], or the user name (in any case).
pub fn check_policy(field: &str, username: &str, password: &str) -> Result<(), ApiError> {
    let chars = password.chars().count();
    if chars < MIN_PASSWORD_CHARS {
        return Err(ApiError::invalid(format!(
            "{field} must have at least {MIN_PASSWORD_CHARS} characters; it has {chars}"
        )));
    }
    if chars > MAX_PASSWORD_CHARS {
        return Err(ApiError::invalid(format!(
            "{field} must have at most {MAX_PASSWORD_CHARS} characters; it has {chars}"
        )));
    }
    if password.to_lowercase() == username.to_lowercase() {
        return Err(ApiError::invalid(format!(
            "{field} must not be the user name {username:?}"
        )));
    }
    Ok(())
}

fn hashers_busy() -> ApiError {
    ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        ErrorCode::TooManyLogins,
        "the password hashers are busy; try again in a moment",
    )
}

fn hashing_failed() -> ApiError {
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        ErrorCode::Internal,
        "hashing the password failed; nothing was changed",
    )
}

/// Ends the sessions of `username` but the caller's, and the lease any of them held.
async fn end_sessions(state: &AppState, auth: &Auth, username: &str) {
    for id in state.sessions.revoke_user_except(username, &auth.token) {
        crate::api::control::end_lease(state, id, &actor(auth), "lease_revoked").await;
    }
}

fn locked_out(refusal: LimiterRefusal) -> ApiError {
    let wait_s = match refusal {
        LimiterRefusal::Locked(wait) => wait.as_secs() + 1,
        LimiterRefusal::Busy => 1,
    };
    ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        ErrorCode::TooManyAttempts,
        format!("too many wrong passwords; try again in {wait_s} s"),
    )
}

/// Stores `hash` as the password of `username` (with `enable`, enabling the account) and
/// audits `event` in the same transaction; false when there is no such user.
async fn store_password(
    state: &AppState,
    username: &str,
    hash: String,
    enable: bool,
    event: audit::AuditEvent,
) -> ApiResult<bool> {
    let name = username.to_owned();
    Ok(state
        .store
        .write(move |tx| {
            let found = records::set_user_password(tx, &name, &hash, enable)?;
            if found {
                audit::append(tx, &event)?;
            }
            Ok(found)
        })
        .await?)
}

/// The hash of `new` when `current` matches the user's stored `hash`, else None; both on one
/// hasher (busy: 429).
async fn verify_then_hash(
    state: &AppState,
    hash: String,
    current: String,
    new: String,
) -> ApiResult<Option<String>> {
    let job = state
        .hasher
        .try_run(move |memory| {
            password::verify_with(memory, &hash, &current)
                .then(|| password::hash_with(memory, &new))
        })
        .ok_or_else(hashers_busy)?;
    match job.await {
        Some(Some(Ok(new_hash))) => Ok(Some(new_hash)),
        Some(None) => Ok(None),
        None | Some(Some(Err(_))) => Err(hashing_failed()),
    }
}

/// `PUT /api/session/password` (any signed-in user): checks the current password, sets the new
/// one, and signs out the user's other sessions.
pub async fn change(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<PasswordChange>,
) -> ApiResult<StatusCode> {
    let username = auth.session.username.clone();
    check_policy("new_password", &username, &body.new_password)?;
    let slot = state
        .limiter
        .begin([user_key(&username), address_key(&auth.source)])
        .map_err(locked_out)?;
    let name = username.clone();
    let Some(user) = state
        .store
        .read(move |c| records::find_user(c, &name))
        .await?
    else {
        slot.not_tried();
        return Err(ApiError::unauthenticated());
    };
    let checked = verify_then_hash(
        &state,
        user.password_hash,
        body.current_password,
        body.new_password,
    )
    .await;
    let event = |result: &str| {
        AppState::event(
            &actor(&auth),
            "auth",
            "password_change",
            result.into(),
            String::new(),
        )
    };
    let new_hash = match checked {
        Ok(Some(new_hash)) => new_hash,
        Ok(None) => {
            drop(slot);
            state.audit(event("refused:bad_credentials")).await?;
            return Err(ApiError::new(
                StatusCode::FORBIDDEN,
                ErrorCode::BadCredentials,
                "current_password is not your password; nothing was changed",
            ));
        }
        Err(e) => {
            slot.not_tried();
            return Err(e);
        }
    };
    slot.succeeded();
    if !store_password(&state, &username, new_hash, false, event("ok")).await? {
        return Err(ApiError::unauthenticated());
    }
    end_sessions(&state, &auth, &username).await;
    Ok(StatusCode::NO_CONTENT)
}

/// `POST /api/users/{username}/password` (engineer): sets the user's password, enables the
/// account again, and signs out every session of the user (but the caller's own).
pub async fn reset(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(username): ApiPath<String>,
    ApiJson(body): ApiJson<PasswordReset>,
) -> ApiResult<StatusCode> {
    auth.require(&[Role::Engineer], "reset passwords")?;
    check_policy("new_password", &username, &body.new_password)?;
    let name = username.clone();
    let Some(user) = state
        .store
        .read(move |c| records::find_user(c, &name))
        .await?
    else {
        return Err(ApiError::not_found(format!("user {username}")));
    };
    let new = body.new_password;
    let job = state
        .hasher
        .try_run(move |memory| password::hash_with(memory, &new))
        .ok_or_else(hashers_busy)?;
    let Some(Ok(new_hash)) = job.await else {
        return Err(hashing_failed());
    };
    let detail = serde_json::json!({ "username": username, "re_enabled": !user.enabled });
    let event = AppState::event(
        &actor(&auth),
        "users",
        "user_password_reset",
        "ok".into(),
        detail.to_string(),
    );
    if !store_password(&state, &username, new_hash, true, event).await? {
        return Err(ApiError::not_found(format!("user {username}")));
    }
    end_sessions(&state, &auth, &username).await;
    Ok(StatusCode::NO_CONTENT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_names_the_field_and_the_rule() {
        let short = check_policy("new_password", "ann", "too-short").unwrap_err();
        assert_eq!(short.status, StatusCode::BAD_REQUEST);
        assert_eq!(short.code, "invalid_value");
        assert_eq!(
            short.message,
            "new_password must have at least 10 characters; it has 9"
        );
        let long = check_policy("new_password", "ann", &"x".repeat(257)).unwrap_err();
        assert!(long.message.contains("at most 256"), "{}", long.message);
        let name = check_policy("password", "Technician", "technician").unwrap_err();
        assert_eq!(
            name.message,
            "password must not be the user name \"Technician\""
        );
        assert!(check_policy("new_password", "ann", "ten chars!").is_ok());
    }
}
