//! Health, sign-in and sign-out, the current session, demo accounts, and user administration.

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Auth, source_of};
use crate::auth::{SESSION_COOKIE, hash_password, verify_password};
use crate::state::{Actor, AppState};
use crate::store::records;
use axum::Json;
use axum::extract::{Path, Request, State};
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

/// `GET /api/health`.
pub async fn health(State(state): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        simulated: state.cell.sim.is_some(),
        store_ok: state.store.is_healthy(),
        cell_fifo_priority: state.cell.handle.realtime().and_then(|r| r.fifo_priority),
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

/// `POST /api/session`: sign in.
pub async fn login(State(state): State<AppState>, req: Request) -> ApiResult<Response> {
    let (parts, body) = req.into_parts();
    let source = source_of(&parts);
    let ApiJson(body) =
        <ApiJson<LoginRequest> as axum::extract::FromRequest<AppState>>::from_request(
            Request::from_parts(parts, body),
            &state,
        )
        .await?;
    let user_key = format!("user:{}", body.username);
    let ip_key = format!("ip:{source}");
    let keys = [user_key.as_str(), ip_key.as_str()];
    if let Some(wait) = state.limiter.locked(&keys) {
        state
            .metrics
            .logins_failed
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        return Err(ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            ErrorCode::TooManyAttempts,
            format!(
                "too many failed sign-ins; try again in {} s",
                wait.as_secs() + 1
            ),
        ));
    }
    let username = body.username.clone();
    let user = state
        .store
        .read(move |c| records::find_user(c, &username))
        .await?;
    let password = body.password.clone();
    let verified = match user.clone() {
        Some(u) if u.enabled => {
            tokio::task::spawn_blocking(move || verify_password(&u.password_hash, &password))
                .await
                .unwrap_or(false)
        }
        _ => {
            // Same cost whether or not the user exists.
            let _ = tokio::task::spawn_blocking(move || hash_password(&password)).await;
            false
        }
    };
    let actor = Actor {
        username: body.username.clone(),
        role: user
            .as_ref()
            .map_or("unknown", |u| u.role.as_str())
            .to_owned(),
        source: source.clone(),
    };
    let Some(user) = user.filter(|_| verified) else {
        state.limiter.fail(&keys);
        state
            .metrics
            .logins_failed
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        state
            .audit(AppState::event(
                &actor,
                "auth",
                "login",
                "refused:bad_credentials".into(),
                String::new(),
            ))
            .await?;
        return Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            ErrorCode::BadCredentials,
            "wrong user name or password",
        ));
    };
    state.limiter.succeed(&keys);
    let (token, session) = state.sessions.create(&user.username, user.role, &source);
    if let Err(e) = state
        .audit(AppState::event(
            &actor,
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
        "{SESSION_COOKIE}={token}; HttpOnly; SameSite=Strict; Path=/; Max-Age={}",
        state.config.auth.session_lifetime_s
    );
    let body = LoginResponse {
        session: session_info(&state, &session),
        token,
    };
    let mut response = Json(body).into_response();
    if let Ok(value) = HeaderValue::from_str(&cookie) {
        response.headers_mut().insert(header::SET_COOKIE, value);
    }
    Ok(response)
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
    let cookie = format!("{SESSION_COOKIE}=; HttpOnly; SameSite=Strict; Path=/; Max-Age=0");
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
    if !(10..=256).contains(&body.password.chars().count()) {
        return Err(ApiError::invalid(
            "the password must have 10..=256 characters",
        ));
    }
    let password = body.password.clone();
    let hash = tokio::task::spawn_blocking(move || hash_password(&password))
        .await
        .map_err(|_| {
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
    Path(username): Path<String>,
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
