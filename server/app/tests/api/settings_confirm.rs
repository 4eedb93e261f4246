//! Settings under the two-person rule, over the wire. With `[stations] allowed = ["127.0.0.1"]`,
//! an engineer away from the cell (127.0.0.2) proposes Fmax 40 N: the answer is 202 with the
//! proposal's id and checksum, and nothing applies. The proposer cannot confirm it from there
//! (403 `second_person_required`); a wrong id or checksum is `409 stale_settings_proposal`; a
//! second engineer confirms it from anywhere, and it applies, recorded with both names, the
//! settings in force then carrying the proposal's checksum. A
//! proposer at the station confirms their own. A withdrawn proposal is gone, and a confirmation
//! while an operator holds the lease is refused.

use serde_json::{Value, json};
use std::net::{IpAddr, Ipv4Addr};

struct Engineer {
    client: reqwest::Client,
    token: String,
    url: String,
}

impl Engineer {
    async fn at(address: [u8; 4], url: &str, user: &str, password: &str) -> Engineer {
        let client = reqwest::Client::builder()
            .local_address(IpAddr::V4(Ipv4Addr::from(address)))
            .build()
            .unwrap();
        let token = crate::common::login(&client, url, user, password).await;
        Engineer {
            client,
            token,
            url: url.to_owned(),
        }
    }

    async fn send(&self, method: reqwest::Method, path: &str, body: Option<Value>) -> (u16, Value) {
        let mut req = self
            .client
            .request(method, format!("{}{path}", self.url))
            .bearer_auth(&self.token);
        if let Some(body) = body {
            req = req.json(&body);
        }
        let response = req.send().await.unwrap();
        let status = response.status().as_u16();
        (status, response.json().await.unwrap_or(Value::Null))
    }

    async fn get(&self, path: &str) -> Value {
        self.send(reqwest::Method::GET, path, None).await.1
    }

    async fn propose(&self, settings: &Value) -> (u16, Value) {
        self.send(
            reqwest::Method::PUT,
            "/api/settings",
            Some(settings.clone()),
        )
        .await
    }

    async fn confirm(&self, id: &Value, checksum: &Value) -> (u16, Value) {
        self.send(
            reqwest::Method::POST,
            "/api/settings/confirm",
            Some(json!({"proposal_id": id, "checksum": checksum})),
        )
        .await
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_settings_change_applies_only_when_a_second_person_or_a_station_confirms_it() {
    let (server, _dir) = crate::common::start(
        "settings-confirm",
        &[("FEATHERLIFT_STATIONS_ALLOWED", "[\"127.0.0.1\"]")],
    )
    .await;
    let url = server.url();
    let away = Engineer::at([127, 0, 0, 2], &url, "engineer", "engineer-demo").await;
    let (status, body) = away
        .send(
            reqwest::Method::POST,
            "/api/users",
            Some(json!({"username": "second", "password": "second-engineer", "role": "engineer"})),
        )
        .await;
    assert_eq!(status, 201, "{body}");
    let second = Engineer::at([127, 0, 0, 2], &url, "second", "second-engineer").await;
    let before = away.get("/api/settings").await;

    // Proposed: nothing applies yet.
    let mut s = before.clone();
    s["force_max_n"] = json!(40.0);
    let (status, proposal) = away.propose(&s).await;
    assert_eq!(status, 202, "{proposal}");
    assert_eq!(proposal["proposed_by"], "engineer");
    assert_eq!(proposal["settings"]["force_max_n"], 40.0);
    assert_eq!(proposal["checksum"].as_str().map(str::len), Some(64));
    assert_eq!(
        away.get("/api/settings").await,
        before,
        "applied before confirmation"
    );
    assert_eq!(away.get("/api/settings/proposal").await, proposal);
    let (id, sum) = (&proposal["id"], &proposal["checksum"]);

    // The proposer, away from a station: refused.
    let (status, body) = away.confirm(id, sum).await;
    assert_eq!(status, 403, "{body}");
    assert_eq!(body["error"]["code"], "second_person_required", "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains("127.0.0.2"),
        "{body}"
    );
    // Another id, another checksum: stale.
    for (i, c) in [
        (json!(99), sum.clone()),
        (id.clone(), json!("0".repeat(64))),
    ] {
        let (status, body) = second.confirm(&i, &c).await;
        assert_eq!(status, 409, "{body}");
        assert_eq!(body["error"]["code"], "stale_settings_proposal", "{body}");
    }
    assert_eq!(away.get("/api/settings").await, before);

    // A second engineer, from anywhere: applied and recorded with both names.
    let (status, applied) = second.confirm(id, sum).await;
    assert_eq!(status, 200, "{applied}");
    assert_eq!(away.get("/api/settings").await["force_max_n"], 40.0);
    // The settings in force carry the proposal's checksum (the status bar shows it).
    assert_eq!(
        away.get("/api/state").await["settings_checksum"],
        *sum,
        "the checksum in force is not the confirmed one"
    );
    let history = away.get("/api/settings/history").await;
    assert_eq!(
        history["changes"][0]["username"], "engineer (confirmed by second)",
        "{history}"
    );
    let (status, _) = second.confirm(id, sum).await;
    assert_eq!(status, 409, "a proposal applied twice");

    // At the station the proposer confirms their own.
    let station = Engineer::at([127, 0, 0, 1], &url, "engineer", "engineer-demo").await;
    s["force_max_n"] = json!(35.0);
    let (_, p) = station.propose(&s).await;
    let (status, body) = station.confirm(&p["id"], &p["checksum"]).await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(station.get("/api/settings").await["force_max_n"], 35.0);

    // Withdrawn: gone, and nothing to confirm.
    s["force_max_n"] = json!(45.0);
    let (_, p) = away.propose(&s).await;
    let (status, _) = away
        .send(reqwest::Method::DELETE, "/api/settings/proposal", None)
        .await;
    assert_eq!(status, 204);
    let (status, _) = away
        .send(reqwest::Method::GET, "/api/settings/proposal", None)
        .await;
    assert_eq!(status, 404);
    let (status, _) = second.confirm(&p["id"], &p["checksum"]).await;
    assert_eq!(status, 409);

    // Proposed, then an operator takes the lease: the confirmation is refused.
    let (_, p) = away.propose(&s).await;
    let mut op = crate::common::operator::Api::login(&url, "operator", "operator-demo").await;
    op.acquire_lease().await;
    let (status, body) = second.confirm(&p["id"], &p["checksum"]).await;
    assert_eq!(status, 409, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains("holds the control lease"),
        "{body}"
    );
    assert_eq!(station.get("/api/settings").await["force_max_n"], 35.0);
    server.shutdown().await;
}
