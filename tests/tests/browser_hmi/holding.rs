//! How the technician holds an enabling (a hold-to-run button or the space bar) and presses it
//! again after a lapse, counting the lapses the page reports.

use crate::space;
use featherlift_tests::browser::Browser;
use std::time::Duration;

/// How the technician holds the enabling: the pointer on a hold-to-run button, or the space bar.
#[derive(Clone, Copy)]
pub(crate) enum Hold<'a> {
    /// The pointer on this button.
    Pointer(&'a str),
    /// The space bar.
    Space,
}

impl Hold<'_> {
    pub(crate) async fn press(self, b: &Browser) {
        match self {
            Hold::Pointer(css) => b.pointer_down(css, 0.0, 0.0).await,
            Hold::Space => space(b, true).await,
        }
    }

    pub(crate) async fn release(self, b: &Browser) {
        match self {
            Hold::Pointer(_) => b.pointer_up().await,
            Hold::Space => space(b, false).await,
        }
    }
}

/// The times the page has asked for a new press so far: the enabling lapses the server
/// reported (`data-enabling-lapses`) and the holds the page let go by itself, its link or lease
/// lost (`data-holds-cancelled`).
pub(crate) async fn lapses(b: &Browser) -> u64 {
    b.js("const d = document.body.dataset; return Number(d.enablingLapses || 0) + Number(d.holdsCancelled || 0);")
        .await
        .as_u64()
        .unwrap_or(0)
}

/// What the card asks after a lapse of a held enabling (the page stalled past the enabling's
/// validity, HG-2): release the enabling and press it again. True when it did so (`seen` is the
/// count of lapses already answered).
pub(crate) async fn press_again_after_a_lapse(b: &Browser, hold: Hold<'_>, seen: &mut u64) -> bool {
    let now = lapses(b).await;
    if now <= *seen {
        return false;
    }
    *seen = now;
    hold.release(b).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    hold.press(b).await;
    true
}

/// Keeps `hold` pressed (it is pressed already) until `condition` holds, pressing again after
/// each lapse of the enabling as a technician does; panics with the page's state after
/// `timeout`. Returns how many times it pressed again.
pub(crate) async fn hold_until(
    b: &Browser,
    hold: Hold<'_>,
    what: &str,
    condition: &str,
    timeout: Duration,
) -> u64 {
    let deadline = std::time::Instant::now() + timeout;
    let script = format!("return !!({condition});");
    let mut seen = lapses(b).await;
    let mut again = 0;
    loop {
        if b.js(&script).await == serde_json::Value::Bool(true) {
            if again > 0 {
                eprintln!("{what}: pressed again after {again} lapse(s) of the enabling");
            }
            return again;
        }
        // A latched stop ends the hold: pressing again cannot bring the condition.
        let stopped = b
            .js("return document.getElementById('mode-v').innerText.includes('STOP');")
            .await
            == serde_json::Value::Bool(true);
        if stopped || std::time::Instant::now() > deadline {
            b.wait_for(what, condition, Duration::ZERO).await;
        }
        if press_again_after_a_lapse(b, hold, &mut seen).await {
            again += 1;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}
