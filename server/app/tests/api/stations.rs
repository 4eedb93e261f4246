//! Station-bound motion over the wire: with `[stations] allowed = ["127.0.0.1"]`, an operator
//! connecting from another address (127.0.0.2, a second loopback address standing in for a
//! tablet elsewhere on the plant network) may sign in, watch and send STOP, but taking the
//! control lease is refused with 403 `station_not_allowed` naming the address and the list; the
//! same operator at the station takes it. The default is loopback only, and a bad or empty list
//! is refused at start naming the entry.

use serde_json::Value;
use std::net::{IpAddr, Ipv4Addr};

fn client_from(address: [u8; 4]) -> reqwest::Client {
    reqwest::Client::builder()
        .local_address(IpAddr::V4(Ipv4Addr::from(address)))
        .build()
        .unwrap()
}

async fn post(client: &reqwest::Client, url: &str, token: &str, body: Value) -> (u16, Value) {
    let response = client
        .post(url)
        .bearer_auth(token)
        .json(&body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_a_station_takes_the_lease_others_watch_and_stop() {
    let (server, _dir) = crate::common::start(
        "stations",
        &[("FEATHERLIFT_STATIONS_ALLOWED", "[\"127.0.0.1\"]")],
    )
    .await;
    let url = server.url();
    let elsewhere = client_from([127, 0, 0, 2]);
    let station = client_from([127, 0, 0, 1]);

    let token = crate::common::login(&elsewhere, &url, "operator", "operator-demo").await;
    let (status, body) = post(&elsewhere, &format!("{url}/api/lease"), &token, Value::Null).await;
    assert_eq!(status, 403, "lease taken from elsewhere: {body}");
    assert_eq!(body["error"]["code"], "station_not_allowed", "{body}");
    let message = body["error"]["message"].as_str().unwrap_or_default();
    assert!(
        message.contains("127.0.0.2") && message.contains("127.0.0.1/32"),
        "the refusal names neither the address nor the stations: {message}"
    );
    assert!(
        server.state.lease.current().is_none(),
        "a refused lease was granted"
    );
    // Watching and STOP work from anywhere.
    let state = elsewhere
        .get(format!("{url}/api/state"))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(state.status().as_u16(), 200);
    let (status, body) = post(
        &elsewhere,
        &format!("{url}/api/stop"),
        &token,
        serde_json::json!({"reason": "seen from the office"}),
    )
    .await;
    assert_eq!(status, 200, "STOP refused away from a station: {body}");

    // At the station the same operator takes the lease.
    let token = crate::common::login(&station, &url, "operator", "operator-demo").await;
    let (status, body) = post(&station, &format!("{url}/api/lease"), &token, Value::Null).await;
    assert_eq!(status, 200, "lease refused at the station: {body}");
    server.shutdown().await;
}

#[test]
fn stations_default_to_loopback_and_bad_lists_are_refused_naming_the_entry() {
    let dir = crate::common::temp_dir("stations-config");
    let config = crate::common::config(&dir, &[]);
    let listed: Vec<String> = config
        .stations
        .allowed
        .iter()
        .map(|n| n.to_string())
        .collect();
    assert_eq!(listed, ["127.0.0.0/8", "::1/128"]);
    assert!(
        config
            .stations
            .allows("::ffff:127.0.0.1".parse().unwrap(), None)
    );
    assert!(
        !config
            .stations
            .allows("192.168.20.31".parse().unwrap(), None)
    );

    let root = crate::common::root();
    let path = root.join("config/default.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    for (value, key) in [
        ("[\"192.168.20.0/24\", \"cart-3\"]", "stations.allowed[1]"),
        ("[]", "stations.allowed"),
    ] {
        let vars = vec![("FEATHERLIFT_STATIONS_ALLOWED".to_owned(), value.to_owned())];
        let e = featherlift::config::Config::from_toml_with_env(&text, &path, vars)
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{value}: {e}");
    }
    let vars = vec![(
        "FEATHERLIFT_STATIONS_ALLOWED".to_owned(),
        "[\"192.168.20.0/24\", \"10.1.2.3\"]".to_owned(),
    )];
    let config = featherlift::config::Config::from_toml_with_env(&text, &path, vars)
        .unwrap()
        .0;
    assert!(
        config
            .stations
            .allows("192.168.20.31".parse().unwrap(), None)
    );
    assert!(config.stations.allows("10.1.2.3".parse().unwrap(), None));
    assert!(!config.stations.allows("10.1.2.4".parse().unwrap(), None));
    assert!(!config.stations.allows("127.0.0.1".parse().unwrap(), None));
}

/// Behind a trusted proxy (`[http] trusted_proxies`) the stations see the client the proxy
/// names in `X-Forwarded-For`, the rightmost entry that is not a proxy itself; from any other
/// peer the header is ignored, so a tablet cannot claim a station's address.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trusted_proxy_names_the_client_and_nobody_else_can() {
    let (server, _dir) = crate::common::start(
        "proxies",
        &[
            ("FEATHERLIFT_HTTP_TRUSTED_PROXIES", "[\"127.0.0.1\"]"),
            ("FEATHERLIFT_STATIONS_ALLOWED", "[\"192.0.2.7\"]"),
        ],
    )
    .await;
    let url = server.url();
    let proxy = client_from([127, 0, 0, 1]);
    let tablet = client_from([127, 0, 0, 2]);
    let token = crate::common::login(&proxy, &url, "operator", "operator-demo").await;
    let lease = |client: &reqwest::Client, forwarded: &'static str| {
        client
            .post(format!("{url}/api/lease"))
            .bearer_auth(&token)
            .header("x-forwarded-for", forwarded)
            .send()
    };
    let refused_naming = |response: reqwest::Response, address: &'static str| async move {
        let status = response.status().as_u16();
        let body: Value = response.json().await.unwrap_or(Value::Null);
        assert_eq!(status, 403, "{address}: {body}");
        let message = body["error"]["message"].as_str().unwrap_or_default();
        assert!(
            message.contains(&format!("{address} is not")),
            "{address}: {message}"
        );
    };
    // The header from a peer that is not a trusted proxy is ignored: the peer is the client.
    refused_naming(lease(&tablet, "192.0.2.7").await.unwrap(), "127.0.0.2").await;
    // Through the proxy, a client's own claim left of the proxy's entry is ignored.
    refused_naming(
        lease(&proxy, "192.0.2.7, 198.51.100.1").await.unwrap(),
        "198.51.100.1",
    )
    .await;
    // The station, named by the proxy.
    let granted = lease(&proxy, "192.0.2.7").await.unwrap();
    assert_eq!(granted.status().as_u16(), 200);
    server.shutdown().await;
}
