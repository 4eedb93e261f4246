//! The test machine's own stalls: a thread that sleeps 1 ms at a time and notes every oversleep
//! above 2 ms. The wire rigs' 20 ms data rules are live; when a set-up trips one, this says
//! whether the whole host stalled meanwhile (not the row under test).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Stalls kept (the newest overwrite the oldest).
const KEPT: usize = 256;

/// (when it ended, how long, ms).
static STALLS: Mutex<Vec<(Instant, f64)>> = Mutex::new(Vec::new());
static NEXT: AtomicUsize = AtomicUsize::new(0);
static WATCH: OnceLock<()> = OnceLock::new();

/// Starts the watch (once per test process).
pub fn watch() {
    WATCH.get_or_init(|| {
        std::thread::Builder::new()
            .name("host-stall-watch".into())
            .spawn(|| {
                loop {
                    let t0 = Instant::now();
                    std::thread::sleep(Duration::from_millis(1));
                    let over = t0.elapsed().saturating_sub(Duration::from_millis(1));
                    if over > Duration::from_millis(2) {
                        note(over.as_secs_f64() * 1e3);
                    }
                }
            })
            .expect("host stall watch thread");
    });
}

fn note(ms: f64) {
    let mut stalls = STALLS.lock().unwrap_or_else(|e| e.into_inner());
    let entry = (Instant::now(), ms);
    if stalls.len() < KEPT {
        stalls.push(entry);
    } else {
        let i = NEXT.fetch_add(1, Ordering::Relaxed) % KEPT;
        stalls[i] = entry;
    }
}

/// The longest host stall that ended after `since`, ms (0 when none above 2 ms).
pub fn largest_stall_since_ms(since: Instant) -> f64 {
    let stalls = STALLS.lock().unwrap_or_else(|e| e.into_inner());
    stalls
        .iter()
        .filter(|(at, _)| *at >= since)
        .map(|(_, ms)| *ms)
        .fold(0.0, f64::max)
}
