//! The fault-matrix row for a browser that stalls while guiding (HG-2: an enabling lapse needs
//! a fresh press). Its heartbeats stop for longer than the cell's 200 ms enabling rule while the
//! lease is kept; then they resume with the button still held but no new press:
//!
//! ```text
//!   guiding, hand pushing ─▶ heartbeats stop (stall) ─▶ standstill within 200 ms + 5 cycles
//!     ─▶ {"enabling": true} again ─▶ 409 enabling_lapsed on every beat, audited once, the
//!        commanded target never moves
//!     ─▶ {"enabling": true, "press": true} (released and pressed again) ─▶ the arm follows
//! ```

use super::{assert_moving, assert_target_still, heartbeat_stops_and_the_arm_stands_still};
use crate::common::operator::{Heartbeat, calibrate_and_guide, mode};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_browser_needs_a_fresh_press() {
    let (running, _dir, mut op, eng) = super::start("fault-stall", "4000").await;
    let sim = super::sim(&running);
    let heartbeat = calibrate_and_guide(&mut op, &eng, 60_000).await;
    heartbeat_stops_and_the_arm_stands_still(&sim, heartbeat).await;

    // The page is back; the button is still held, nobody pressed it again.
    let held = Heartbeat::hold(&op);
    assert_target_still(&sim, 1000, "plain heartbeats after the lapse").await;
    let (status, body) = op
        .post("/api/lease/heartbeat", Some(json!({"enabling": true})))
        .await;
    let answers = held.answers();
    held.stop().await;
    assert!(answers.len() >= 5, "the page beat on: {answers:?}");
    assert!(
        answers
            .iter()
            .all(|(status, code)| *status == 409 && code.as_deref() == Some("enabling_lapsed")),
        "every plain heartbeat after the lapse is refused: {answers:?}"
    );
    let message = body["error"]["message"].as_str().unwrap_or_default();
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (409, Some("enabling_lapsed")),
        "{body}"
    );
    assert!(
        message.starts_with("the enabling lapsed ")
            && message.ends_with("release the enabling button and press it again"),
        "{message}"
    );
    let state = op.state().await;
    assert_eq!(
        (mode(&state).as_str(), &state["supervisor"]["enabling"]),
        ("hand_guiding", &json!(false)),
        "{state}"
    );
    let audit = eng.get("/api/audit").await;
    let lapses: Vec<_> = audit
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["event"] == "enabling_lapsed")
        .collect();
    assert_eq!(lapses.len(), 1, "audited once, not per beat: {lapses:?}");
    assert_eq!(lapses[0]["result"], "refused:enabling_lapsed", "{lapses:?}");

    // Released and pressed again: the press takes the enabling, the arm follows the hand.
    let pressed = Heartbeat::start(&op);
    assert_moving(&sim, "pressed again").await;
    pressed.stop().await;
    running.shutdown().await;
}
