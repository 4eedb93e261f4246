//! Checks live answers against the OpenAPI document: the status must be documented for the
//! route, the content type must be one it documents for that status, and a JSON body must
//! validate against that status's schema (`$ref`s resolved into the document's components).

use futures_util::StreamExt;
use serde_json::{Value, json};
use std::collections::HashSet;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// `schema` as a standalone JSON Schema 2020-12 whose `$ref`s into `#/components/schemas`
/// resolve within it.
pub fn standalone(doc: &Value, schema: &Value) -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "components": doc["components"],
        "allOf": [schema],
    })
}

/// A role that may call a route documented with `roles`; None for a public route.
pub fn caller(roles: &str) -> Option<&'static str> {
    match roles {
        "anyone" => None,
        "engineer" => Some("engineer"),
        "engineer, supervisor" => Some("supervisor"),
        _ => Some("operator"),
    }
}

/// Who sends a request: a bearer token (None: no session) and the lease id (None: no lease
/// header).
#[derive(Debug, Clone, Copy, Default)]
pub struct Caller<'a> {
    /// The session's bearer token.
    pub token: Option<&'a str>,
    /// The control lease id.
    pub lease: Option<&'a str>,
}

/// The signed-in demo roles and the operator's lease.
#[derive(Debug, Clone, Default)]
pub struct Callers {
    /// The operator's token.
    pub operator: String,
    /// The supervisor's token.
    pub supervisor: String,
    /// The engineer's token.
    pub engineer: String,
    /// The operator's lease id, once taken.
    pub lease: String,
}

impl Callers {
    /// A caller that may call a route documented with `roles` (the operator with the lease).
    pub fn for_roles(&self, roles: &str) -> Caller<'_> {
        let token = caller(roles).map(|role| match role {
            "engineer" => self.engineer.as_str(),
            "supervisor" => self.supervisor.as_str(),
            _ => self.operator.as_str(),
        });
        let lease = (!self.lease.is_empty()).then_some(self.lease.as_str());
        Caller { token, lease }
    }

    /// The operator, without the lease header.
    pub fn operator(&self) -> Caller<'_> {
        Caller {
            token: Some(&self.operator),
            lease: None,
        }
    }

    /// The operator with the lease header.
    pub fn holder(&self) -> Caller<'_> {
        Caller {
            token: Some(&self.operator),
            lease: Some(&self.lease),
        }
    }

    /// The supervisor.
    pub fn supervisor(&self) -> Caller<'_> {
        Caller {
            token: Some(&self.supervisor),
            lease: None,
        }
    }

    /// The engineer.
    pub fn engineer(&self) -> Caller<'_> {
        Caller {
            token: Some(&self.engineer),
            lease: None,
        }
    }
}

/// A client of a live server that checks every answer against the server's own document.
pub struct Contract {
    url: String,
    client: reqwest::Client,
    /// The document the server serves.
    pub doc: Value,
    /// Every answer that did not match, one line each.
    pub failures: Vec<String>,
    /// Answers checked.
    pub checked: usize,
    /// How many answers had each status.
    pub statuses: std::collections::BTreeMap<u16, usize>,
    called: HashSet<(String, String)>,
}

impl Contract {
    /// Fetches the document from the server at `url`.
    pub async fn start(url: &str) -> Self {
        let client = reqwest::Client::new();
        let doc = client
            .get(format!("{url}/api/openapi.json"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        Self {
            url: url.to_owned(),
            client,
            doc,
            failures: Vec::new(),
            checked: 0,
            statuses: Default::default(),
            called: HashSet::new(),
        }
    }

    /// Where `instance` breaks `schema` (a schema of `doc`), one line each.
    pub fn errors(doc: &Value, schema: &Value, instance: &Value) -> Vec<String> {
        let validator = jsonschema::validator_for(&standalone(doc, schema)).unwrap();
        validator
            .iter_errors(instance)
            .map(|e| format!("{e} at {}", e.instance_path()))
            .collect()
    }

    /// The (method, route) pairs called so far.
    pub fn called(&self) -> &HashSet<(String, String)> {
        &self.called
    }

    /// Signs in as the demo account `user`; its bearer token.
    pub async fn login(&mut self, user: &str) -> String {
        let body = json!({"username": user, "password": format!("{user}-demo")});
        let (status, answer) = self
            .call(
                "post /api/session",
                "/api/session",
                Caller::default(),
                Some(body),
            )
            .await;
        assert_eq!(status, 200, "{answer}");
        answer["token"].as_str().unwrap().to_owned()
    }

    /// Sends the request example the document gives for `operation` ("method /route") to
    /// `path`.
    pub async fn example(&mut self, operation: &str, path: &str, who: Caller<'_>) -> (u16, Value) {
        let (method, route) = operation.split_once(' ').unwrap();
        let example =
            self.doc["paths"][route][method]["requestBody"]["content"]["application/json"]
                ["example"]
                .clone();
        assert!(!example.is_null(), "{operation} documents no example");
        self.call(operation, path, who, Some(example)).await
    }

    /// Sends `operation` ("method /route") to `path` (the route with its parameters filled in)
    /// and checks the answer.
    pub async fn call(
        &mut self,
        operation: &str,
        path: &str,
        who: Caller<'_>,
        body: Option<Value>,
    ) -> (u16, Value) {
        let (method, route) = operation.split_once(' ').unwrap();
        let verb = reqwest::Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
        let mut request = self.client.request(verb, format!("{}{path}", self.url));
        if let Some(token) = who.token {
            request = request.bearer_auth(token);
        }
        if let Some(lease) = who.lease {
            request = request.header("x-featherlift-lease", lease);
        }
        if let Some(body) = &body {
            request = request.json(body);
        }
        let response = request.send().await.unwrap();
        let status = response.status().as_u16();
        let content_type = response
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .map(str::to_owned);
        let bytes = response.bytes().await.unwrap();
        self.called.insert((method.to_owned(), route.to_owned()));
        let name = format!("{method} {path} -> {status}");
        let answer = self.check(
            &name,
            method,
            route,
            status,
            content_type.as_deref(),
            &bytes,
        );
        (status, answer)
    }

    fn check(
        &mut self,
        name: &str,
        method: &str,
        route: &str,
        status: u16,
        content_type: Option<&str>,
        bytes: &[u8],
    ) -> Value {
        self.checked += 1;
        *self.statuses.entry(status).or_default() += 1;
        let response = &self.doc["paths"][route][method]["responses"][status.to_string()];
        let text = String::from_utf8_lossy(bytes);
        if response.is_null() {
            self.failures
                .push(format!("{name}: status not documented ({text})"));
            return Value::Null;
        }
        let content = response["content"].as_object().cloned().unwrap_or_default();
        if content.is_empty() {
            if !bytes.is_empty() {
                self.failures
                    .push(format!("{name}: a body where none is documented ({text})"));
            }
            return Value::Null;
        }
        let media_of = |t: &str| t.split(';').next().unwrap_or("").trim().to_owned();
        let media = media_of(content_type.unwrap_or(""));
        if !content.keys().any(|k| media_of(k) == media) {
            self.failures
                .push(format!("{name}: content type {media:?} not documented"));
            return Value::Null;
        }
        if media != "application/json" {
            return Value::Null;
        }
        let Ok(body) = serde_json::from_slice::<Value>(bytes) else {
            self.failures.push(format!("{name}: not JSON ({text})"));
            return Value::Null;
        };
        let schema = content["application/json"]["schema"].clone();
        for error in Self::errors(&self.doc, &schema, &body) {
            self.failures.push(format!("{name}: {error}"));
        }
        body
    }

    /// Opens the telemetry WebSocket as `token`: the upgrade's status must be documented, and
    /// the first frames must validate against the server-message schema.
    pub async fn telemetry(&mut self, token: &str) {
        let url = format!("{}/api/telemetry", self.url.replace("http://", "ws://"));
        let mut request = url.into_client_request().unwrap();
        let bearer = format!("Bearer {token}").parse().unwrap();
        request.headers_mut().insert("authorization", bearer);
        let (mut ws, response) = tokio_tungstenite::connect_async(request).await.unwrap();
        self.called
            .insert(("get".to_owned(), "/api/telemetry".to_owned()));
        let responses = self.doc["paths"]["/api/telemetry"]["get"]["responses"].clone();
        let status = response.status().as_u16();
        self.checked += 1;
        if responses[status.to_string()].is_null() {
            self.failures
                .push(format!("telemetry upgrade -> {status}: not documented"));
        }
        let schema = responses["101"]["x-websocket-messages"]["server"].clone();
        let mut frames = 0;
        while frames < 3 {
            let Some(Ok(message)) = ws.next().await else {
                self.failures.push("telemetry: the socket ended".to_owned());
                return;
            };
            let Message::Text(text) = message else {
                continue;
            };
            let frame: Value = serde_json::from_str(&text).unwrap();
            self.checked += 1;
            for error in Self::errors(&self.doc, &schema, &frame) {
                self.failures.push(format!("telemetry frame: {error}"));
            }
            frames += 1;
        }
    }
}
