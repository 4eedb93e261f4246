//! A small headless client of the Featherlift REST API (loopback only): sign in, carry the
//! bearer token and the control lease, send JSON, turn refusals into [`ScenarioError::Api`].
//!
//! Data flow: scenario step ─▶ [`Api::post`] / [`Api::get`] ─▶ reqwest ─▶ server;
//! answers are decoded into the protocol crate's types by the caller (`serde_json::from_value`).

use crate::ScenarioError;
use featherlift_protocol::lease::LEASE_HEADER;
use featherlift_protocol::telemetry::TelemetryFrame;
use serde_json::Value;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// Commands the client sent again, by the refusal that made it (over every clone of one
/// signed-in session). A run's counts are in its report and asserted by the acceptance tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Resends {
    /// Sent again after 503 `no_answer` ([`Api::post_idempotent`]).
    pub no_answer: u32,
    /// Sent again after 409 `data_not_fresh` ([`Api::post_when_fresh`]).
    pub data_not_fresh: u32,
}

impl std::ops::Add for Resends {
    type Output = Resends;

    fn add(self, other: Resends) -> Resends {
        Resends {
            no_answer: self.no_answer + other.no_answer,
            data_not_fresh: self.data_not_fresh + other.data_not_fresh,
        }
    }
}

#[derive(Debug, Default)]
struct ResendCounters {
    no_answer: AtomicU32,
    data_not_fresh: AtomicU32,
}

/// One signed-in user of the API.
#[derive(Debug, Clone)]
pub struct Api {
    client: reqwest::Client,
    url: String,
    token: String,
    lease: Option<String>,
    resends: Arc<ResendCounters>,
}

impl Api {
    /// Signs in as `username` on the server at `url` (which must be a loopback address).
    pub async fn login(url: &str, username: &str, password: &str) -> Result<Api, ScenarioError> {
        check_loopback(url)?;
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(10))
            .no_proxy()
            .build()
            .map_err(|e| ScenarioError::Transport(e.to_string()))?;
        let mut api = Api {
            client,
            url: url.trim_end_matches('/').to_owned(),
            token: String::new(),
            lease: None,
            resends: Arc::default(),
        };
        let body = serde_json::json!({ "username": username, "password": password });
        let answer = api.post("/api/session", Some(body)).await?;
        let token = answer["token"].as_str().ok_or_else(|| {
            ScenarioError::Unexpected(format!("login answer without token: {answer}"))
        })?;
        api.token = token.to_owned();
        Ok(api)
    }

    /// The same session (token and lease) over a connection pool of its own, for a task that
    /// runs on another runtime (the enabling heartbeat's thread).
    pub fn on_own_connection(&self) -> Result<Api, ScenarioError> {
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(10))
            .no_proxy()
            .build()
            .map_err(|e| ScenarioError::Transport(e.to_string()))?;
        Ok(Api {
            client,
            ..self.clone()
        })
    }

    /// The commands sent again so far by this signed-in user (every clone).
    pub fn resends(&self) -> Resends {
        Resends {
            no_answer: self.resends.no_answer.load(Ordering::Relaxed),
            data_not_fresh: self.resends.data_not_fresh.load(Ordering::Relaxed),
        }
    }

    /// The server's base URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The bearer token of the signed-in user.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// Acquires the control lease; later requests carry it.
    pub async fn acquire_lease(&mut self) -> Result<String, ScenarioError> {
        let grant = self.post("/api/lease", None).await?;
        let id = grant["lease_id"]
            .as_str()
            .ok_or_else(|| ScenarioError::Unexpected(format!("lease grant without id: {grant}")))?
            .to_owned();
        self.lease = Some(id.clone());
        Ok(id)
    }

    /// Sends `method path` with an optional JSON body; a non-2xx answer is an error.
    pub async fn send(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Option<Value>,
    ) -> Result<Value, ScenarioError> {
        let mut request = self
            .client
            .request(method.clone(), format!("{}{path}", self.url));
        if !self.token.is_empty() {
            request = request.bearer_auth(&self.token);
        }
        if let Some(lease) = &self.lease {
            request = request.header(LEASE_HEADER, lease);
        }
        if let Some(body) = body {
            request = request.json(&body);
        }
        let response = request
            .send()
            .await
            .map_err(|e| ScenarioError::Transport(format!("{method} {path}: {e}")))?;
        let status = response.status().as_u16();
        let text = response
            .text()
            .await
            .map_err(|e| ScenarioError::Transport(format!("{method} {path}: {e}")))?;
        let value = if text.is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        };
        if (200..300).contains(&status) {
            Ok(value)
        } else {
            Err(ScenarioError::Api {
                request: format!("{method} {path}"),
                status,
                code: value["error"]["code"].as_str().unwrap_or("").to_owned(),
                message: value["error"]["message"]
                    .as_str()
                    .map_or_else(|| value.to_string(), str::to_owned),
            })
        }
    }

    /// `POST path`.
    pub async fn post(&self, path: &str, body: Option<Value>) -> Result<Value, ScenarioError> {
        self.send(reqwest::Method::POST, path, body).await
    }

    /// `POST path` of a command that may be sent again (stop guiding, start guiding with the
    /// same settings): when the server answers 503 `no_answer` (the cell thread did not answer
    /// in time, e.g. on a stalled machine), asks `done` of the state and sends it again while
    /// it is not (up to 5 times, 200 ms apart). Each resend is counted ([`Api::resends`]).
    pub async fn post_idempotent(
        &self,
        path: &str,
        body: Option<Value>,
        done: impl Fn(&TelemetryFrame) -> bool,
    ) -> Result<Value, ScenarioError> {
        let mut tries = 0;
        loop {
            match self.post(path, body.clone()).await {
                Err(ScenarioError::Api {
                    status: 503,
                    ref code,
                    ..
                }) if code == "no_answer" && tries < 5 => {
                    tries += 1;
                    self.resends.no_answer.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(path, tries, "the cell did not answer in time");
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    if done(&self.state().await?) {
                        return Ok(Value::Null);
                    }
                }
                other => return other,
            }
        }
    }

    /// `POST path` of a command that needs fresh data, as a technician sends it: once the status
    /// shows fresh robot and sensor data (up to 5 s), and again (up to 20 times, 250 ms apart)
    /// when the cell refuses it `data_not_fresh` (over the wire, right after a load is mounted
    /// in the simulation behind the emulators, robot states can come late for a moment). Each
    /// resend is counted ([`Api::resends`]).
    pub async fn post_when_fresh(
        &self,
        path: &str,
        body: Option<Value>,
    ) -> Result<Value, ScenarioError> {
        self.wait_for("fresh robot and sensor data", Duration::from_secs(5), |f| {
            f.supervisor.robot_fresh && f.supervisor.sensor_fresh
        })
        .await?;
        let mut tries = 0;
        loop {
            match self.post(path, body.clone()).await {
                Err(ScenarioError::Api {
                    status: 409,
                    ref code,
                    ..
                }) if code == "data_not_fresh" && tries < 20 => {
                    tries += 1;
                    self.resends.data_not_fresh.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(path, tries, "refused for stale data; sending again");
                    tokio::time::sleep(Duration::from_millis(250)).await;
                }
                other => return other,
            }
        }
    }

    /// `PUT path`.
    pub async fn put(&self, path: &str, body: Value) -> Result<Value, ScenarioError> {
        self.send(reqwest::Method::PUT, path, Some(body)).await
    }

    /// `DELETE path`.
    pub async fn delete(&self, path: &str) -> Result<Value, ScenarioError> {
        self.send(reqwest::Method::DELETE, path, None).await
    }

    /// `GET path`.
    pub async fn get(&self, path: &str) -> Result<Value, ScenarioError> {
        self.send(reqwest::Method::GET, path, None).await
    }

    /// `GET /api/state`, decoded.
    pub async fn state(&self) -> Result<TelemetryFrame, ScenarioError> {
        let value = self.get("/api/state").await?;
        serde_json::from_value(value).map_err(|e| {
            ScenarioError::Unexpected(format!("/api/state is not a telemetry frame: {e}"))
        })
    }

    /// Polls `/api/state` every 50 ms until `pred` holds or `timeout` passes on the cell's
    /// clock (robot cycles: the simulated cell falls behind the wall clock on a loaded machine),
    /// or [`crate::hand::WALL_BACKSTOP_FACTOR`] times that in wall time (a cell that stalled).
    pub async fn wait_for(
        &self,
        what: &str,
        timeout: Duration,
        pred: impl Fn(&TelemetryFrame) -> bool,
    ) -> Result<TelemetryFrame, ScenarioError> {
        let start = tokio::time::Instant::now();
        let mut cell_start = None;
        loop {
            let frame = self.state().await?;
            if pred(&frame) {
                return Ok(frame);
            }
            let cell_now = crate::hand::cell_time_s(&frame);
            let cell_elapsed = cell_now - *cell_start.get_or_insert(cell_now);
            if cell_elapsed > timeout.as_secs_f64()
                || start.elapsed() > timeout * crate::hand::WALL_BACKSTOP_FACTOR
            {
                return Err(ScenarioError::Timeout {
                    what: what.to_owned(),
                    after_s: timeout.as_secs_f64(),
                    mode: format!("{:?}", frame.mode),
                    why: why(&frame),
                });
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// Why the cell is where it is, for an error: the last stop, how the last guided sequence
/// ended and the space limit holding motion (each when the server reports one).
pub fn why(frame: &TelemetryFrame) -> String {
    let mut parts = Vec::new();
    if let Some(c) = &frame.last_stop {
        parts.push(format!("last stop {}: {}", c.code, c.message));
    }
    if let Some(c) = &frame.last_exit {
        parts.push(format!("last exit {}: {}", c.code, c.message));
    }
    if let Some(c) = &frame.motion_limit {
        parts.push(format!("held by {}: {}", c.code, c.message));
    }
    if parts.is_empty() {
        "no stop, exit or limit reported".to_owned()
    } else {
        parts.join("; ")
    }
}

/// Refuses anything but `http://127.0.0.1…`, `http://localhost…` or `http://[::1]…`.
pub fn check_loopback(url: &str) -> Result<(), ScenarioError> {
    let rest = url
        .strip_prefix("http://")
        .ok_or_else(|| ScenarioError::NotLoopback(url.to_owned()))?;
    let host_ok = ["127.0.0.1", "localhost", "[::1]"].iter().any(|h| {
        rest.starts_with(h) && matches!(rest[h.len()..].chars().next(), None | Some(':' | '/'))
    });
    if host_ok {
        Ok(())
    } else {
        Err(ScenarioError::NotLoopback(url.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::check_loopback;

    #[test]
    fn only_loopback_urls_are_accepted() {
        for ok in [
            "http://127.0.0.1:8080",
            "http://localhost",
            "http://[::1]:1/",
        ] {
            assert!(check_loopback(ok).is_ok(), "{ok}");
        }
        for bad in [
            "https://127.0.0.1",
            "http://127.0.0.10",
            "http://example.com",
            "http://localhost.evil",
        ] {
            assert!(check_loopback(bad).is_err(), "{bad}");
        }
    }
}
