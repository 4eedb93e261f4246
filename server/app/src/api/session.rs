//! Health, sign-in and sign-out, the current session, demo accounts, and user administration
//! (passwords: [`super::password`]).

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath, Auth, source_of};
use crate::auth::limiter::MAX_KEY_USERNAME_CHARS;
use crate::auth::{LimiterRefusal, SESSION_COOKIE, address_key, password, user_key};
use crate::state::{Actor, AppState};
use crate::store::records;
use axum::Json;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use featherlift_protocol::auth::{
    DemoAccounts, LoginRequest, LoginResponse, Role, SessionInfo, UserCreate, UserList,
};
use featherlift_protocol::{ErrorCode, Health};

/// The actor of a request.
pub fn actor(auth: &Auth) -> Actor {
    Actor {
        username: auth.session.username.clone(),
        role: auth.session.role.as_str().to_owned(),
        source: auth.source.clone(),
    }
}

/// The caller of `POST /api/stop`: a live session, or one that passed its idle timeout while
/// its page stayed open (within the session's lifetime). STOP is never refused for idleness.
#[derive(Debug, Clone)]
pub struct StopAuth {
    /// The session, as for any request.
    pub auth: Auth,
    /// The session had gone idle (it may STOP, nothing else).
    pub idle_expired: bool,
}

impl axum::extract::FromRequestParts<AppState> for StopAuth {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let token = super::extract::token_of(parts).ok_or_else(ApiError::unauthenticated)?;
        let (session, idle_expired) = state
            .sessions
            .for_stop(&token)
            .ok_or_else(ApiError::unauthenticated)?;
        Ok(StopAuth {
            auth: Auth {
                session,
                token,
                lease_token: None,
                source: source_of(parts, &state.config.http),
                client_certificate_sha256: super::extract::client_certificate_of(parts),
            },
            idle_expired,
        })
    }
}

/// `GET /api/health`.
pub async fn health(State(state): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        simulated: state.cell.sim.is_some(),
        store_ok: state.store.is_healthy(),
        cell_fifo_priority: state.cell.handle.realtime().and_then(|r| r.fifo_priority),
        audit_head: state.store.audit_head(),
    })
}

/// `GET /api/demo-accounts`.
pub async fn demo_accounts(State(state): State<AppState>) -> Json<DemoAccounts> {
    Json(DemoAccounts {
        accounts: state.demo_accounts.clone(),
    })
}

fn session_info(state: &AppState, s: &crate::auth::Session) -> SessionInfo {
    SessionInfo {
        username: s.username.clone(),
        role: s.role,
        expires_at_unix_ms: s.expires_at_unix_ms,
        idle_timeout_ms: state.sessions.idle().as_millis() as u64,
    }
}

fn too_many(code: ErrorCode, message: String) -> ApiError {
    ApiError::new(StatusCode::TOO_MANY_REQUESTS, code, message)
}

fn count_failed(state: &AppState) {
    state
        .metrics
        .logins_failed
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
}

/// Checks the password of `user` on the hasher pool (a dummy hash of the same cost when there
/// is no user that may sign in); `None` when every hasher is busy. Returns whether it matched
/// and, on a refusal, why (for the audit).
async fn check_password(
    state: &AppState,
    user: Option<&records::StoredUser>,
    password: String,
) -> Option<Result<(), &'static str>> {
    let demo_off = !state.config.auth.demo_accounts;
    let why_not = match user {
        None => Some("bad_credentials"),
        Some(u) if !u.enabled => Some("bad_credentials"),
        Some(u) if u.demo && demo_off => Some("demo_accounts_off"),
        Some(_) => None,
    };
    let hash = user
        .filter(|_| why_not.is_none())
        .map(|u| u.password_hash.clone());
    let job = state.hasher.try_run(move |memory| match hash {
        Some(hash) => password::verify_with(memory, &hash, &password),
        None => {
            // Same cost whether or not the user may sign in.
            let _ = password::hash_with(memory, &password);
            false
        }
    })?;
    let matched = job.await.unwrap_or(false);
    Some(match why_not {
        Some(why) => Err(why),
        None if matched => Ok(()),
        None => Err("bad_credentials"),
    })
}

/// `POST /api/session`: sign in. A limiter slot is taken before the hash, the hash runs on the
/// bounded hasher pool (busy: 429 `too_many_logins` at once), and demo accounts sign in only
/// while `auth.demo_accounts` is on.
pub async fn login(State(state): State<AppState>, req: Request) -> ApiResult<Response> {
    let (parts, body) = req.into_parts();
    let source = source_of(&parts, &state.config.http);
    let ApiJson(body) =
        <ApiJson<LoginRequest> as axum::extract::FromRequest<AppState>>::from_request(
            Request::from_parts(parts, body),
            &state,
        )
        .await?;
    let slot = match state
        .limiter
        .begin([user_key(&body.username), address_key(&source)])
    {
        Ok(slot) => slot,
        Err(refusal) => {
            count_failed(&state);
            let wait_s = match refusal {
                LimiterRefusal::Locked(wait) => wait.as_secs() + 1,
                LimiterRefusal::Busy => 1,
            };
            return Err(too_many(
                ErrorCode::TooManyAttempts,
                format!("too many failed sign-ins; try again in {wait_s} s"),
            ));
        }
    };
    let username = body.username.clone();
    let user = state
        .store
        .read(move |c| records::find_user(c, &username))
        .await?;
    let Some(checked) = check_password(&state, user.as_ref(), body.password.clone()).await else {
        slot.not_tried();
        count_failed(&state);
        return Err(too_many(
            ErrorCode::TooManyLogins,
            format!(
                "{} sign-ins are being checked already; try again in a moment",
                state.config.auth.login_concurrent_hashes
            ),
        ));
    };
    let actor = Actor {
        username: body.username.chars().take(MAX_KEY_USERNAME_CHARS).collect(),
        role: user
            .as_ref()
            .map_or("unknown", |u| u.role.as_str())
            .to_owned(),
        source: source.clone(),
    };
    let user = match (checked, user) {
        (Ok(()), Some(user)) => user,
        (refused, _) => {
            drop(slot);
            count_failed(&state);
            let why = refused.err().unwrap_or("bad_credentials");
            state
                .audit(AppState::event(
                    &actor,
                    "auth",
                    "login",
                    format!("refused:{why}"),
                    String::new(),
                ))
                .await?;
            return Err(ApiError::new(
                StatusCode::UNAUTHORIZED,
                ErrorCode::BadCredentials,
                "wrong user name or password",
            ));
        }
    };
    slot.succeeded();
    signed_in(&state, &actor, &user, &source).await
}

async fn signed_in(
    state: &AppState,
    actor: &Actor,
    user: &records::StoredUser,
    source: &str,
) -> ApiResult<Response> {
    let (token, session) = state.sessions.create(&user.username, user.role, source);
    if let Err(e) = state
        .audit(AppState::event(
            actor,
            "auth",
            "login",
            "ok".into(),
            String::new(),
        ))
        .await
    {
        state.sessions.revoke(&token);
        return Err(e);
    }
    let cookie = format!(
        "{SESSION_COOKIE}={token}; HttpOnly; SameSite=Strict; Path=/; Max-Age={}{}",
        state.config.auth.session_lifetime_s,
        cookie_secure(state)
    );
    let body = LoginResponse {
        session: session_info(state, &session),
        token,
    };
    let mut response = Json(body).into_response();
    if let Ok(value) = HeaderValue::from_str(&cookie) {
        response.headers_mut().insert(header::SET_COOKIE, value);
    }
    Ok(response)
}

/// `; Secure` over HTTPS (the browser then never sends the cookie over plain HTTP).
fn cookie_secure(state: &AppState) -> &'static str {
    if state.config.http.tls.is_some() {
        "; Secure"
    } else {
        ""
    }
}

/// `DELETE /api/session`: sign out (the lease, if held, is released and the arm stands still).
pub async fn logout(State(state): State<AppState>, auth: Auth) -> ApiResult<Response> {
    state.sessions.revoke(&auth.token);
    crate::api::control::end_lease(
        &state,
        auth.session.id,
        &actor(&auth),
        "lease_release_logout",
    )
    .await;
    state
        .audit(AppState::event(
            &actor(&auth),
            "auth",
            "logout",
            "ok".into(),
            String::new(),
        ))
        .await?;
    let mut response = StatusCode::NO_CONTENT.into_response();
    let cookie = format!(
        "{SESSION_COOKIE}=; HttpOnly; SameSite=Strict; Path=/; Max-Age=0{}",
        cookie_secure(&state)
    );
    if let Ok(value) = HeaderValue::from_str(&cookie) {
        response.headers_mut().insert(header::SET_COOKIE, value);
    }
    Ok(response)
}

/// `GET /api/session`.
pub async fn current(State(state): State<AppState>, auth: Auth) -> Json<SessionInfo> {
    Json(session_info(&state, &auth.session))
}

/// `GET /api/users` (engineer).
pub async fn list_users(State(state): State<AppState>, auth: Auth) -> ApiResult<Json<UserList>> {
    auth.require(&[Role::Engineer], "list users")?;
    Ok(Json(UserList {
        users: state.store.read(records::list_users).await?,
    }))
}

fn valid_username(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
}

/// `POST /api/users` (engineer).
pub async fn create_user(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<UserCreate>,
) -> ApiResult<StatusCode> {
    auth.require(&[Role::Engineer], "create users")?;
    if !valid_username(&body.username) {
        return Err(ApiError::invalid(format!(
            "user name {:?} must be 1..=64 characters of A-Z a-z 0-9 . _ -",
            body.username
        )));
    }
    super::password::check_policy("password", &body.username, &body.password)?;
    let password = body.password.clone();
    let Some(job) = state
        .hasher
        .try_run(move |memory| password::hash_with(memory, &password))
    else {
        return Err(too_many(
            ErrorCode::TooManyLogins,
            "the password hashers are busy; try again in a moment".into(),
        ));
    };
    let hash = job
        .await
        .ok_or_else(|| {
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                ErrorCode::Internal,
                "hashing failed",
            )
        })?
        .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, ErrorCode::Internal, e))?;
    let event = AppState::event(
        &actor(&auth),
        "users",
        "user_create",
        "ok".into(),
        format!(
            "{{\"username\":{:?},\"role\":\"{}\"}}",
            body.username,
            body.role.as_str()
        ),
    );
    let (name, role) = (body.username.clone(), body.role);
    let created = state
        .store
        .write(move |tx| {
            if records::find_user(tx, &name)?.is_some() {
                return Ok(false);
            }
            records::insert_user(tx, &name, role, &hash, false)?;
            crate::store::audit::append(tx, &event)?;
            Ok(true)
        })
        .await?;
    if created {
        Ok(StatusCode::CREATED)
    } else {
        Err(ApiError::conflict(
            ErrorCode::Conflict,
            format!("user {} exists", body.username),
        ))
    }
}

/// `DELETE /api/users/{username}` (engineer): disables the account and revokes its sessions.
pub async fn disable_user(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(username): ApiPath<String>,
) -> ApiResult<StatusCode> {
    auth.require(&[Role::Engineer], "disable users")?;
    if username == auth.session.username {
        return Err(ApiError::conflict(
            ErrorCode::Conflict,
            "an engineer cannot disable their own account",
        ));
    }
    let event = AppState::event(
        &actor(&auth),
        "users",
        "user_disable",
        "ok".into(),
        format!("{{\"username\":{username:?}}}"),
    );
    let name = username.clone();
    let found = state
        .store
        .write(move |tx| {
            let found = records::set_user_enabled(tx, &name, false)?;
            if found {
                crate::store::audit::append(tx, &event)?;
            }
            Ok(found)
        })
        .await?;
    if !found {
        return Err(ApiError::not_found(format!("user {username}")));
    }
    for id in state.sessions.revoke_user(&username) {
        crate::api::control::end_lease(&state, id, &actor(&auth), "lease_revoked").await;
    }
    Ok(StatusCode::NO_CONTENT)
}
