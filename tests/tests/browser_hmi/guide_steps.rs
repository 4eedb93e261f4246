//! Guiding the part onto its pins and the arm clear of it with the virtual hand's pads, as a
//! technician watching the guiding card's seating readout does: the move still to make along
//! X, Y and Z, each pin's offset across its axis and height above its tip, "seated on the pins",
//! the fixture's distance from the part and "arm clear". Every decision comes from the page.

use crate::SECS;
use crate::holding::{Hold, lapses, press_again_after_a_lapse};
use featherlift_tests::browser::Browser;
use std::time::{Duration, Instant};

/// Fmin of the shipped configuration (config/default.toml `force_min_n`), N.
pub(crate) const FMIN_N: f64 = 10.0;
/// The push of a long move across free space, N: well past the dead band, a third below Fmax.
const CRUISE_N: f64 = FMIN_N + 10.0;
/// The push of the last millimetres of a move and onto the pins, N: past the dead band by a
/// margin the readout's drift across a gentle push does not eat.
const GENTLE_N: f64 = FMIN_N + 6.0;
/// A coarse move is done within this, mm.
const DONE_MM: f64 = 1.5;
/// The last alignment over the pins is done within this, mm: the pins' lead-in takes up the
/// rest gently, the clearance past it is 0.1 mm.
const ALIGNED_MM: f64 = 0.5;
/// Below this much still to go, the push is gentle, mm.
const SLOW_FROM_MM: f64 = 40.0;
/// How far the part coasts after the hand lets go, in seconds of its speed then: the guiding
/// brings the heavy part to rest over about 1.3 s, braking evenly.
const COAST_S: f64 = 0.65;
/// The first nudge close in, and the bounds of the later ones.
const NUDGE_START: Duration = Duration::from_millis(400);
const NUDGE_MIN: Duration = Duration::from_millis(120);
const NUDGE_MAX: Duration = Duration::from_millis(2000);
/// The holes go this far down the pins before the hand lets go, mm: past the lead-in chamfer.
const PAST_LEAD_IN_MM: f64 = 6.0;
/// The holes stop this far above the pins' tips before going onto them, mm.
const ABOVE_TIPS_MM: f64 = 15.0;

/// What the guiding card's seating readout shows (English).
#[derive(Debug, Clone, Default, serde::Deserialize)]
pub(crate) struct Readout {
    /// The move still to make, base X, Y, Z, mm (None: not shown).
    pub to_seat: Option<[f64; 3]>,
    /// The turn still to make, degrees.
    pub turn: Option<f64>,
    /// Per pin: across its axis and above its tip, mm.
    pub pins: Vec<[f64; 2]>,
    /// "seated on the pins".
    pub seated: bool,
    /// The fixture's distance from a part left on the structure, mm.
    pub clearance: Option<f64>,
    /// "arm clear of the part".
    pub clear: bool,
    /// The text as shown, for messages.
    pub text: String,
}

impl Readout {
    fn lowest_above_tip(&self) -> f64 {
        self.pins.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min)
    }
}

/// Reads the seating readout off the guiding card.
pub(crate) async fn readout(b: &Browser) -> Readout {
    let v = b
        .js(r"const lis = [...document.querySelectorAll('#seat-lines li')].map(li => li.innerText);
              const mm = '(-?[0-9.]+)\\s*mm';
              const move = lis.map(t => t.match(new RegExp('X ' + mm + ' Y ' + mm + ' Z ' + mm + ' .* turn (-?[0-9.]+)°'))).find(m => m);
              const pins = lis.map(t => t.match(new RegExp('^pin \\d+: ' + mm + ' across, ' + mm + ' above the tip'))).filter(m => m).map(m => [Number(m[1]), Number(m[2])]);
              const cl = lis.map(t => t.match(new RegExp('^fixture ' + mm + ' from the part'))).find(m => m);
              return { to_seat: move ? [Number(move[1]), Number(move[2]), Number(move[3])] : null,
                       turn: move ? Number(move[4]) : null, pins,
                       seated: lis.includes('seated on the pins'), clearance: cl ? Number(cl[1]) : null,
                       clear: lis.includes('arm clear of the part'), text: lis.join(' | ') };")
        .await;
    serde_json::from_value(v).unwrap_or_default()
}

/// Sets the pad force with the keyboard on its slider; answers the force shown.
pub(crate) async fn set_push_n(b: &Browser, newtons: f64) -> f64 {
    b.slide_to("#hand-force", newtons).await
}

/// Waits until the readout stops changing (the arm at rest after the hand let go): two reads
/// 300 ms apart within 0.1 mm.
pub(crate) async fn settle(b: &Browser, what: &str) -> Readout {
    let deadline = Instant::now() + SECS(10);
    let mut last = readout(b).await;
    loop {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let now = readout(b).await;
        let still = match (last.to_seat, now.to_seat) {
            (Some(a), Some(b)) => (0..3).all(|i| (a[i] - b[i]).abs() <= 0.1),
            _ => match (last.clearance, now.clearance) {
                (Some(a), Some(b)) => (a - b).abs() <= 0.1,
                _ => true,
            },
        };
        if still {
            return now;
        }
        assert!(
            Instant::now() < deadline,
            "{what}: the arm did not come to rest within 10 s: {}",
            now.text
        );
        last = now;
    }
}

/// The pad pushing along base `axis` (0 X, 1 Y, 2 Z) towards `remaining`'s sign.
fn pad(axis: usize, remaining: f64) -> String {
    format!(
        ".pad[data-push='{}{}']",
        if remaining > 0.0 { "+" } else { "-" },
        ["x", "y", "z"][axis]
    )
}

/// Moves the part along base `axis` until what is still to go along it (read by `left` from the
/// readout) is within [`DONE_MM`], as a technician does with the pads: far off, the pad held at a
/// cruising push and let go where the part coasts onto the mark (its speed then, for
/// [`COAST_S`]); close in, short gentle nudges, each judged at rest and the next one's length
/// scaled by how far the last one went. The space bar is held.
pub(crate) async fn move_along(
    b: &Browser,
    axis: usize,
    what: &str,
    left: impl Fn(&Readout) -> Option<f64>,
    timeout: Duration,
) {
    move_within(b, axis, what, left, DONE_MM, timeout).await;
}

/// [`move_along`] until within `done_mm`.
async fn move_within(
    b: &Browser,
    axis: usize,
    what: &str,
    left: impl Fn(&Readout) -> Option<f64>,
    done_mm: f64,
    timeout: Duration,
) {
    let begun = Instant::now();
    let mut seen = lapses(b).await;
    let mut nudge = NUDGE_START;
    loop {
        let r = settle(b, what).await;
        let Some(remaining) = left(&r) else {
            panic!("{what}: the readout does not show it: {}", r.text);
        };
        if remaining.abs() <= done_mm {
            eprintln!(
                "{what}: done in {:.1} s ({})",
                begun.elapsed().as_secs_f64(),
                r.text
            );
            return;
        }
        assert!(
            begun.elapsed() < timeout,
            "{what}: not there within {timeout:?}: {}",
            r.text
        );
        if press_again_after_a_lapse(b, Hold::Space, &mut seen).await {
            eprintln!("{what}: the enabling lapsed; space bar pressed again");
        }
        if remaining.abs() >= SLOW_FROM_MM {
            cruise(b, axis, remaining, &left).await;
            continue;
        }
        set_push_n(b, GENTLE_N).await;
        b.pointer_down(&pad(axis, remaining), 0.0, 0.0).await;
        tokio::time::sleep(nudge).await;
        b.pointer_up().await;
        let after = settle(b, what).await;
        if let Some(now) = left(&after) {
            let moved = (remaining - now).abs().max(0.05);
            let want = (remaining.abs() * 0.8) / moved;
            nudge = nudge
                .mul_f64(want.clamp(0.3, 3.0))
                .clamp(NUDGE_MIN, NUDGE_MAX);
        }
    }
}

/// Holds the pad towards `remaining` at the cruising push until the part, coasting at the
/// speed it has, would come to rest [`SLOW_FROM_MM`] short of the mark (or past it).
async fn cruise(b: &Browser, axis: usize, remaining: f64, left: &impl Fn(&Readout) -> Option<f64>) {
    set_push_n(b, CRUISE_N).await;
    b.pointer_down(&pad(axis, remaining), 0.0, 0.0).await;
    let mut last = (Instant::now(), remaining);
    let mut speed_mm_per_s = 0.0_f64;
    let begun = Instant::now();
    while begun.elapsed() < SECS(60) {
        let Some(to_go) = left(&readout(b).await) else {
            break;
        };
        let dt = last.0.elapsed().as_secs_f64();
        if dt >= 0.1 {
            speed_mm_per_s = (last.1 - to_go).abs() / dt;
            last = (Instant::now(), to_go);
        }
        let crossed = to_go.signum() != remaining.signum();
        if crossed || to_go.abs() <= 0.5 * SLOW_FROM_MM + speed_mm_per_s * COAST_S {
            break;
        }
        tokio::time::sleep(Duration::from_millis(40)).await;
    }
    b.pointer_up().await;
}

/// Brings the part from wherever it is over its pins: across (X, Y) first, high above the
/// structure, then down until the holes are [`ABOVE_TIPS_MM`] above the pins' tips (translation
/// mode, the space bar held). Answers the readout there; [`align_over_the_pins`] finishes.
pub(crate) async fn guide_to_the_face(b: &Browser) -> Readout {
    let start = settle(b, "the part at rest").await;
    eprintln!(
        "guide to the face from: {} (turn {:?} deg)",
        start.text, start.turn
    );
    let to_seat = |i: usize| move |r: &Readout| r.to_seat.map(|m| m[i]);
    move_along(b, 0, "over the pins along X", to_seat(0), SECS(120)).await;
    move_along(b, 1, "over the pins along Y", to_seat(1), SECS(120)).await;
    move_along(
        b,
        2,
        "down to just above the pins",
        |r: &Readout| {
            let lowest = r.lowest_above_tip();
            lowest.is_finite().then(|| -(lowest - ABOVE_TIPS_MM))
        },
        SECS(180),
    )
    .await;
    settle(b, "just above the pins").await
}

/// Across again, close to the pins: the last millimetres over them (translation mode, the
/// space bar held). Answers the readout there.
pub(crate) async fn align_over_the_pins(b: &Browser) -> Readout {
    let to_seat = |i: usize| move |r: &Readout| r.to_seat.map(|m| m[i]);
    move_within(b, 0, "aligned along X", to_seat(0), ALIGNED_MM, SECS(90)).await;
    move_within(b, 1, "aligned along Y", to_seat(1), ALIGNED_MM, SECS(90)).await;
    settle(b, "over the pins").await
}

/// Pushes the part onto its pins with the pad `pad` held at a steady gentle push (translation,
/// the space bar held): the arm slows to its contact speed as the gap closes, and the lead-in
/// cones push the holes across onto the pins' axes. Until the readout shows the part seated with
/// the holes past the lead-in. Answers how long it took.
pub(crate) async fn push_onto_the_pins(b: &Browser, pad: &str, timeout: Duration) -> Duration {
    let begun = Instant::now();
    let push = set_push_n(b, GENTLE_N).await;
    b.pointer_down(pad, 0.0, 0.0).await;
    let mut report = begun;
    let mut seen = lapses(b).await;
    loop {
        let r = readout(b).await;
        // Pushed on until the holes are past the lead-in: let go on the cone and the part is
        // left with the cone's reaction, in the dead band, off the pins' axes.
        if r.seated && r.lowest_above_tip() <= -PAST_LEAD_IN_MM {
            b.pointer_up().await;
            eprintln!(
                "seated in {:.1} s: {}",
                begun.elapsed().as_secs_f64(),
                r.text
            );
            return begun.elapsed();
        }
        if press_again_after_a_lapse(b, Hold::Space, &mut seen).await {
            eprintln!("seating: the enabling lapsed; space bar pressed again");
        }
        if report.elapsed() >= SECS(5) {
            report = Instant::now();
            eprintln!(
                "seating {:.0} s: push {push} N; page: {} | mode {}",
                begun.elapsed().as_secs_f64(),
                r.text,
                b.text("#mode-v").await
            );
        }
        if begun.elapsed() > timeout {
            b.wait_for(
                &format!("the part seated on its pins within {timeout:?}"),
                "false",
                Duration::ZERO,
            )
            .await;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Guides the arm (only the fixture now) away from the part on the structure with the `+z` pad
/// until the readout shows "arm clear of the part" (translation mode, the space bar held).
pub(crate) async fn guide_clear(b: &Browser, timeout: Duration) -> Readout {
    let begun = Instant::now();
    set_push_n(b, CRUISE_N).await;
    b.pointer_down(".pad[data-push='+z']", 0.0, 0.0).await;
    let mut seen = lapses(b).await;
    loop {
        if press_again_after_a_lapse(b, Hold::Space, &mut seen).await {
            eprintln!("clearing: the enabling lapsed; space bar pressed again");
        }
        let r = readout(b).await;
        if r.clear {
            b.pointer_up().await;
            return settle(b, "the arm clear").await;
        }
        if begun.elapsed() > timeout {
            b.wait_for(
                &format!("the arm clear of the part within {timeout:?} ({})", r.text),
                "false",
                Duration::ZERO,
            )
            .await;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
