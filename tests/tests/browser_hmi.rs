//! The operator HMI in headless Chromium against the real server on the simulated cell: sign in,
//! calibrate to an accepted fit, guide the part with the virtual hand, trip Fmax and re-arm, run
//! gravity unload to completion, and watch it all from a supervisor's page that cannot command.
//!
//! Needs the HMI bundle (`static/pkg/`, built by `build_web`) and Chromium + chromedriver
//! (`ensure_chromium`); `scripts/test.sh` provides both. A screenshot of every step is saved in
//! `$CARGO_TARGET_TMPDIR/browser/`.

#![allow(clippy::expect_used)]

use fantoccini::actions::{InputSource, KeyAction, KeyActions};

use featherlift_cell::sim::{SimControl, StructureConfig};
use featherlift_tests::browser::{Browser, require_bundle};
use featherlift_tests::sim_server::TestServer;
use nalgebra::Vector3;
use std::path::PathBuf;
use std::time::Duration;

const SECS: fn(u64) -> Duration = Duration::from_secs;

fn shots_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser")
}

async fn sign_in(b: &Browser, url: &str, user: &str, password: &str) {
    b.client.goto(url).await.expect("open the HMI");
    b.wait_for(
        "the sign-in form",
        "!document.getElementById('signin').hidden",
        SECS(20),
    )
    .await;
    b.type_into("#signin-user", user).await;
    b.type_into("#signin-pass", password).await;
    b.click("#signin-go").await;
    b.wait_for(
        &format!("signed in as {user}"),
        "document.getElementById('signin').hidden && document.body.dataset.role !== 'none'",
        SECS(15),
    )
    .await;
    b.wait_for("telemetry", "document.body.dataset.conn === 'up' && document.getElementById('pose-row').innerText.includes('mm')", SECS(20)).await;
}

/// The JS expression: the text of `#id` contains `needle`.
fn text_has(id: &str, needle: &str) -> String {
    format!("document.getElementById('{id}').innerText.includes('{needle}')")
}

/// Waits for the first 3D frame and prints start-up's milestones (ms after navigation start):
/// the page shell shown, the wasm received, the wasm running, the renderer made, the first frame
/// drawn; with the
/// wasm's bytes on the wire and unpacked. Checks that the shell showed before the wasm ran, that
/// the wasm came compressed, and that the frame drew something. The goal (first frame within
/// 1.0 s on a quiet machine) is printed, not asserted: wall time on a shared machine is not a
/// test's to judge.
async fn start_up(b: &Browser) {
    b.wait_for(
        "the first 3D frame",
        "document.body.dataset.firstFrameMs",
        SECS(20),
    )
    .await;
    let t = b
        .js("const d = document.body.dataset; \
             const nav = performance.getEntriesByType('navigation')[0]; \
             const paint = performance.getEntriesByName('first-contentful-paint')[0]; \
             const wasm = performance.getEntriesByType('resource').find(e => e.name.endsWith('/pkg/web_bg.wasm')); \
             return { shell: paint ? paint.startTime : nav.domContentLoadedEventEnd, \
                      wasm_received: wasm ? wasm.responseEnd : null, wasm_start: Number(d.wasmStartMs), \
                      renderer_ready: Number(d.rendererReadyMs), \
                      first_frame: Number(d.firstFrameMs), pixels: Number(d.drawnPixels), \
                      wasm_wire_bytes: wasm ? wasm.encodedBodySize : null, wasm_bytes: wasm ? wasm.decodedBodySize : null, \
                      wasm_fetches: performance.getEntriesByType('resource').filter(e => e.name.endsWith('/pkg/web_bg.wasm')).length };")
        .await;
    let n = |k: &str| t[k].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "start-up: shell painted at {:.0} ms, wasm received at {:.0} ms ({:.0} of {:.0} bytes on the wire), \
         wasm running at {:.0} ms, renderer ready at {:.0} ms, first 3D frame at {:.0} ms (goal <= 1000 ms quiet, \
         <= 1500 ms at load 4), {} pixels drawn",
        n("shell"),
        n("wasm_received"),
        n("wasm_wire_bytes"),
        n("wasm_bytes"),
        n("wasm_start"),
        n("renderer_ready"),
        n("first_frame"),
        n("pixels")
    );
    assert!(
        n("pixels") > 10_000.0,
        "the first frame drew almost nothing: {t}"
    );
    // The shell is the page's own HTML (labels, state): it paints without the wasm, so it is on
    // screen before the 3D view, however early the wasm starts on a fast machine.
    assert!(
        n("shell") < n("first_frame"),
        "the page showed nothing before the 3D view: {t}"
    );
    assert!(
        n("wasm_wire_bytes") < 0.5 * n("wasm_bytes"),
        "the wasm came uncompressed: {t}"
    );
    // The preload's fetch is the one init() compiles from (streaming; a fallback is an HMI error).
    assert_eq!(
        n("wasm_fetches"),
        1.0,
        "the wasm was fetched more than once: {t}"
    );
}

/// 15 mm in CSS pixels (96 px per inch): the smallest height of the STOP button.
const STOP_MIN_HEIGHT_PX: f64 = 15.0 * 96.0 / 25.4;

/// The page fits its viewport: no sideways scroll, and the STOP button wholly on screen and at
/// least 15 mm tall.
async fn assert_fits(b: &Browser, what: &str) {
    let [width, height, scroll_width] = b.viewport().await;
    assert!(
        scroll_width <= width,
        "{what}: the page scrolls sideways (scroll width {scroll_width} px, viewport {width} px)"
    );
    let stop = b
        .js("const r = document.getElementById('estop').getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom];")
        .await;
    let r = |i: usize| stop[i].as_f64().unwrap_or(f64::NAN);
    assert!(
        r(0) >= 0.0 && r(1) >= 0.0 && r(2) <= width && r(3) <= height,
        "{what}: STOP at {stop} is not inside the {width}x{height} viewport"
    );
    assert!(
        r(3) - r(1) >= STOP_MIN_HEIGHT_PX,
        "{what}: STOP is {} px tall, less than 15 mm ({STOP_MIN_HEIGHT_PX:.1} px)",
        r(3) - r(1)
    );
}

async fn tool_pose_mm(b: &Browser) -> [f64; 3] {
    let v = b.js("return [...document.querySelectorAll('#pose-row td')].slice(0,3).map(td => parseFloat(td.innerText));").await;
    let n = |i: usize| v[i].as_f64().unwrap_or(f64::NAN);
    [n(0), n(1), n(2)]
}

async fn space(b: &Browser, down: bool) {
    let action = if down {
        KeyAction::Down { value: ' ' }
    } else {
        KeyAction::Up { value: ' ' }
    };
    b.client
        .perform_actions(KeyActions::new("keyboard".into()).then(action))
        .await
        .expect("space bar");
}

/// Sign in as operator and supervisor, see the live cell in 3D, switch language, and check that
/// the supervisor's page shows no command and the server refuses its commands, while its
/// protective stop works.
/// One browser test at a time. On two cores, two headless Chromiums drawing WebGL in software
/// (three while the workflow's engineer signs in) starve each other's pages for seconds, and a
/// page starved for 2 s loses its control lease. A technician's workstation runs one HMI.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_and_supervisor_see_the_live_cell() {
    let _one = ONE_AT_A_TIME.lock().await;
    let static_dir = require_bundle();
    let server = TestServer::start(&static_dir, &[]).await;
    let url = server.url.clone();
    let shots = shots_dir().join("live");
    // A tablet's viewport: the technician's whole workflow must fit it.
    let mut op = Browser::open(1024, 768, &shots).await;
    op.client.goto(&url).await.expect("open the HMI");
    start_up(&op).await;
    op.shot("sign-in").await;
    sign_in(&op, &url, "operator", "operator-demo").await;
    op.wait_for(
        "the arm, fixture, part and structure",
        "Number(document.body.dataset.shapes) > 12",
        SECS(10),
    )
    .await;
    let pose = tool_pose_mm(&op).await;
    assert!(
        pose.iter().all(|v| v.is_finite()),
        "no live tool pose: {pose:?}"
    );
    op.shot("operator-live").await;
    assert_eq!(
        op.viewport().await[..2],
        [1024.0, 768.0],
        "the tablet's viewport"
    );
    assert_fits(&op, "operator at 1024x768").await;
    op.click("#lease-take").await;
    op.wait_for("the lease", &text_has("lease-v", "operator"), SECS(10))
        .await;

    let mut sup = Browser::open(1600, 1000, &shots).await;
    sign_in(&sup, &url, "supervisor", "supervisor-demo").await;
    let hidden = sup.js("return ['cal-hold','guide-hold','lease-take','unload-hold','cal-accept','hand'].map(id => document.getElementById(id).offsetParent === null);").await;
    assert_eq!(
        hidden,
        serde_json::json!([true, true, true, true, true, true]),
        "a supervisor sees command controls"
    );
    // That the server refuses a supervisor's commands is tested over HTTP (server/app/tests/
    // api_roles.rs); the page only offers none.
    sup.shot("supervisor-read-only").await;

    op.click("#lang").await;
    op.wait_for("Chinese labels", "document.documentElement.lang === 'zh-CN' && document.querySelector('#estop .big').innerText === '停止'", SECS(5)).await;
    op.shot("operator-zh-CN").await;
    assert_fits(&op, "operator at 1024x768 in Chinese").await;
    // The status bar wraps between items, never inside one: "release control" stays on one line.
    let release = op
        .js("const b = document.getElementById('lease-release'); return [b.innerText, b.getBoundingClientRect().height, b.getBoundingClientRect().width];")
        .await;
    assert_eq!(release[0], "释放控制权", "the release button in Chinese");
    assert!(
        release[1].as_f64().unwrap_or(f64::NAN) < 60.0
            && release[2].as_f64().unwrap_or(0.0) > release[1].as_f64().unwrap_or(f64::NAN),
        "释放控制权 wraps: {release}"
    );

    let errors = op.js("return window.hmiErrors;").await;
    assert_eq!(
        errors,
        serde_json::json!([]),
        "the operator's page logged errors"
    );
    sup.close().await;
    op.close().await;
    server.stop().await;
}

/// A supervisor on a phone (390x844): the cell's state, the 3D view, the wrench, the recent
/// events and STOP, in one column without sideways scroll; STOP stays on screen wherever the
/// page is scrolled, and stops the cell.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn supervisor_on_a_phone() {
    let _one = ONE_AT_A_TIME.lock().await;
    let static_dir = require_bundle();
    let server = TestServer::start(&static_dir, &[]).await;
    let url = server.url.clone();
    let mut sup = Browser::open(390, 844, &shots_dir().join("phone")).await;
    assert_eq!(
        sup.viewport().await[..2],
        [390.0, 844.0],
        "the phone's viewport"
    );
    sign_in(&sup, &url, "supervisor", "supervisor-demo").await;
    sup.wait_for(
        "the 3D view and the events",
        "Number(document.body.dataset.shapes) > 12 && document.getElementById('sup-events').children.length > 0",
        SECS(20),
    )
    .await;
    sup.shot("phone-supervisor").await;
    assert_fits(&sup, "supervisor at 390x844").await;
    let shown = sup
        .js("return ['mode-v', 'scene', 'wrench-chart', 'sup-events', 'estop'].map(id => { const r = document.getElementById(id).getBoundingClientRect(); return [id, Math.round(r.width), Math.round(r.height)]; });")
        .await;
    for item in shown.as_array().into_iter().flatten() {
        assert!(
            item[1].as_f64().unwrap_or(0.0) > 40.0 && item[2].as_f64().unwrap_or(0.0) > 10.0,
            "the phone does not show {item} (id, width, height in px)"
        );
    }
    let hidden = sup
        .js("return ['cal-hold','guide-hold','lease-take','unload-hold','hand'].every(id => document.getElementById(id).offsetParent === null);")
        .await;
    assert_eq!(hidden, serde_json::json!(true), "the phone shows commands");
    // Scrolled to the end (the events), STOP is still on screen.
    sup.js("window.scrollTo(0, document.documentElement.scrollHeight); return 0;")
        .await;
    sup.shot("phone-supervisor-scrolled").await;
    assert_fits(&sup, "supervisor at 390x844, scrolled down").await;
    sup.click("#estop").await;
    sup.wait_for(
        "the protective stop on the phone",
        "document.getElementById('mode-v').innerText.includes('PROTECTIVE STOP')",
        SECS(10),
    )
    .await;
    sup.shot("phone-supervisor-stop").await;
    assert_eq!(
        sup.js("return window.hmiErrors;").await,
        serde_json::json!([]),
        "the phone's page logged errors"
    );
    sup.close().await;
    server.stop().await;
}

/// The error under field `name` of the settings form ("" when none shows).
async fn settings_error(b: &Browser, name: &str) -> String {
    let v = b
        .js(&format!(
            "const e = document.getElementById('err-{name}'); return e.hidden ? '' : e.innerText;"
        ))
        .await;
    v.as_str().unwrap_or_default().to_string()
}

/// An engineer edits the settings on a tablet: values shown rounded with their units and
/// allowed ranges; "abc", "10,5" and an Fmax below Fmin refused in place, under the field that is
/// wrong, and not saved; an Fmax above the paper's default marked; a good value proposed (with its
/// checksum, not yet in force) and, confirmed at the station, saved. In English and in Chinese.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn engineer_settings_are_checked_in_place() {
    let _one = ONE_AT_A_TIME.lock().await;
    let static_dir = require_bundle();
    let server = TestServer::start(&static_dir, &[]).await;
    let url = server.url.clone();
    let mut eng = Browser::open(1024, 768, &shots_dir().join("settings")).await;
    sign_in(&eng, &url, "engineer", "engineer-demo").await;
    eng.click("#tabs [data-card=settings]").await;
    eng.wait_for(
        "the settings form",
        "document.getElementById('set-force_max_n') && document.getElementById('set-force_max_n').value === '30'",
        SECS(10),
    )
    .await;
    let form = eng.text("#settings-form").await;
    assert!(
        !form.contains('_') && form.contains("allowed: over 0 up to 7200 N"),
        "the form shows wire names or no ranges: {form}"
    );
    let turn = eng
        .js("return document.getElementById('set-angular_speed_max_deg_per_s').value;")
        .await;
    assert_eq!(turn, "30", "the turn rate is not rounded for display");

    for (typed, expect) in [
        ("abc", "“abc” is not a number"),
        ("10,5", "“10,5” is not a number"),
    ] {
        eng.type_into("#set-force_max_n", typed).await;
        eng.click("#settings-save").await;
        let err = settings_error(&eng, "force_max_n").await;
        assert!(
            err.contains(expect),
            "{typed}: the error under Fmax is {err:?}"
        );
        let status = eng.text("#settings-status").await;
        assert!(
            status.starts_with("Not saved"),
            "{typed}: the status beside Save is {status:?}"
        );
    }
    eng.type_into("#set-force_max_n", "8").await;
    eng.click("#settings-save").await;
    assert_eq!(
        settings_error(&eng, "force_max_n").await,
        "must be more than Fmin (10 N)"
    );
    assert_eq!(
        settings_error(&eng, "force_min_n").await,
        "",
        "an error under Fmin"
    );
    eng.shot("settings-fmax-below-fmin").await;

    eng.type_into("#set-force_max_n", "3000").await;
    let mark = eng
        .js("const e = document.getElementById('mark-force_max_n'); return e.hidden ? '' : e.innerText;")
        .await;
    assert_eq!(mark, "above the default (30 N)");
    eng.type_into("#set-force_max_n", "25").await;
    eng.click("#settings-save").await;
    // Save proposes; at the cell computer (a station) the engineer confirms it.
    eng.wait_for(
        "the proposal and its checksum",
        "!document.getElementById('settings-proposal').hidden && /^Proposed by engineer \\(checksum [0-9a-f]{12}\\)/.test(document.getElementById('settings-proposal-text').innerText)",
        SECS(10),
    )
    .await;
    eng.shot("settings-proposed").await;
    let in_force = server.running.state.thresholds.lock().unwrap().force_max_n;
    assert_eq!(in_force, 30.0, "a proposal applied before its confirmation");
    let proposed = eng
        .js("return document.getElementById('settings-proposal-text').innerText.match(/checksum ([0-9a-f]{8})/)[1];")
        .await;
    eng.click("#settings-confirm").await;
    eng.wait_for(
        "Saved, and the status bar showing the confirmed settings' checksum",
        &format!("document.getElementById('settings-status').innerText === 'Saved' && document.getElementById('settings-proposal').hidden && document.getElementById('settings-sum-v').innerText === {proposed}"),
        SECS(10),
    )
    .await;
    let in_force = server.running.state.thresholds.lock().unwrap().force_max_n;
    assert_eq!(in_force, 25.0, "the confirmed change is not in force");
    eng.shot("settings-saved").await;

    eng.click("#lang").await;
    eng.wait_for(
        "Chinese labels",
        "document.documentElement.lang === 'zh-CN'",
        SECS(5),
    )
    .await;
    eng.type_into("#set-torque_max_nm", "1").await;
    eng.click("#settings-save").await;
    assert_eq!(
        settings_error(&eng, "torque_max_nm").await,
        "必须大于 Mmin（2 N·m）"
    );
    assert_eq!(
        eng.text("#settings-status").await,
        "未保存：请更正标红的字段"
    );
    eng.shot("settings-zh-CN").await;
    assert_eq!(
        eng.js("return window.hmiErrors;").await,
        serde_json::json!([]),
        "the engineer's page logged errors"
    );
    eng.close().await;
    server.stop().await;
}

/// Waits until `done` holds for the simulation's ground truth (what a technician at the cell
/// would see), checking every 50 ms.
async fn until_truth(
    sim: &SimControl,
    what: &str,
    timeout: Duration,
    done: impl Fn(&featherlift_cell::sim::SimTruth) -> bool,
) {
    let deadline = std::time::Instant::now() + timeout;
    while !done(&sim.truth()) {
        assert!(
            std::time::Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what} in the simulation"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// How the technician holds the enabling: the pointer on a hold-to-run button, or the space bar.
#[derive(Clone, Copy)]
enum Hold<'a> {
    Pointer(&'a str),
    Space,
}

impl Hold<'_> {
    async fn press(self, b: &Browser) {
        match self {
            Hold::Pointer(css) => b.pointer_down(css, 0.0, 0.0).await,
            Hold::Space => space(b, true).await,
        }
    }

    async fn release(self, b: &Browser) {
        match self {
            Hold::Pointer(_) => b.pointer_up().await,
            Hold::Space => space(b, false).await,
        }
    }
}

/// The times the page has asked for a new press so far: the enabling lapses the server
/// reported (`data-enabling-lapses`) and the holds the page let go by itself, its link or lease
/// lost (`data-holds-cancelled`).
async fn lapses(b: &Browser) -> u64 {
    b.js("const d = document.body.dataset; return Number(d.enablingLapses || 0) + Number(d.holdsCancelled || 0);")
        .await
        .as_u64()
        .unwrap_or(0)
}

/// What the card asks after a lapse of a held enabling (the page stalled past the enabling's
/// validity, HG-2): release the enabling and press it again. True when it did so (`seen` is the
/// count of lapses already answered).
async fn press_again_after_a_lapse(b: &Browser, hold: Hold<'_>, seen: &mut u64) -> bool {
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
async fn hold_until(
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

/// Holds HOLD TO UNLOAD (pressed already) until the page shows the unload record, pressing again
/// after a lapse of the enabling. Every 2 s (and on a stop) it prints the ramp (elapsed, target
/// and measured support from the cell), who carries the weight (sim truth) and the contact force
/// on the part, so a ramp that stalls or trips says where.
async fn watch_unload(
    op: &Browser,
    sim: &SimControl,
    handle: &featherlift_cell::control::CellHandle,
    timeout: Duration,
) {
    let hold = Hold::Pointer("#unload-hold");
    let begun = std::time::Instant::now();
    let mut report = begun;
    let mut seen = lapses(op).await;
    let done = "return !document.getElementById('unload-record').hidden;";
    loop {
        let s = handle.snapshot();
        let stopped = matches!(
            s.mode,
            featherlift_cell::control::CellMode::ProtectiveStop { .. }
                | featherlift_cell::control::CellMode::Fault { .. }
        );
        if stopped || report.elapsed() >= SECS(2) || begun.elapsed() > timeout {
            report = std::time::Instant::now();
            let t = sim.truth();
            let c = t.contact_on_part_in_base.force;
            eprintln!(
                "unload {:.1} s: ramp {:?}, arm {:.1} N, structure {:.1} N, hand {:.1} N, contact on part [{:.1}, {:.1}, {:.1}] N, pins {}, fastened {}, mode {:?}",
                begun.elapsed().as_secs_f64(),
                s.unload.map(|u| (
                    (u.elapsed_s * 10.0).round() / 10.0,
                    u.duration_s,
                    (u.target_support_n * 10.0).round() / 10.0,
                    u.measured_support_n.map(|m| (m * 10.0).round() / 10.0)
                )),
                t.weight_carried_by_arm_n,
                t.weight_carried_by_structure_n,
                t.weight_carried_by_hand_n,
                c.x,
                c.y,
                c.z,
                t.pins_engaged,
                t.fastened,
                s.mode,
            );
        }
        if stopped || begun.elapsed() > timeout {
            op.wait_for(
                "the unload complete",
                "!document.getElementById('unload-record').hidden",
                Duration::ZERO,
            )
            .await;
        }
        if op.js(done).await == serde_json::Value::Bool(true) {
            return;
        }
        press_again_after_a_lapse(op, hold, &mut seen).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// Fmin of the shipped configuration (config/default.toml `force_min_n`), N.
const FMIN_N: f64 = 10.0;
/// The push a careful technician aims for along the face normal, N: just past the dead band,
/// a few mm/s at 20 % speed (the S-curve is flat near Fmin).
const SEATING_ALONG_NORMAL_N: f64 = FMIN_N + 4.0;
/// The hardest push along the normal the technician uses, N (a third below Fmax 30 N).
const SEATING_MAX_ALONG_NORMAL_N: f64 = FMIN_N + 9.0;

/// Sets the virtual hand's push force with the keyboard on its slider (a held pad follows it
/// at once).
async fn set_push_n(b: &Browser, newtons: f64) {
    b.slide_to("#hand-force", newtons).await;
}

/// How the part is pushed onto the pins: the pad, the part's pose when the structure was placed,
/// the face normal, and the share of the pad's push along that normal.
struct Approach {
    pad: String,
    start: nalgebra::Isometry3<f64>,
    normal: Vector3<f64>,
    along: f64,
}

/// Seats the part with the pad `pad` held, as a careful technician does: a steady push just past
/// the dead band; 1 N more every 2 s while the part creeps (below 1 mm/s) short of the pins,
/// 1 N less while it runs faster than 5 mm/s. Every 5 s it prints the travel along the face
/// normal from `start` (face 30 mm away, pin tips ~10 mm), contact, push and mode, so a slow
/// or stuck seating says why. `along` is |normal · pad axis|: the share of the pad's push
/// along the normal.
async fn seat(
    op: &Browser,
    sim: &SimControl,
    handle: &featherlift_cell::control::CellHandle,
    approach: &Approach,
    timeout: Duration,
) {
    let Approach {
        pad,
        start,
        normal,
        along,
    } = approach;
    let along = *along;
    let begun = std::time::Instant::now();
    let mut push_n = (SEATING_ALONG_NORMAL_N / along).round();
    let max_push_n = (SEATING_MAX_ALONG_NORMAL_N / along).floor();
    set_push_n(op, push_n).await;
    op.pointer_down(pad, 0.0, 0.0).await;
    let travel = |t: &featherlift_cell::sim::SimTruth| {
        t.base_from_payload
            .map(|p| (p.translation.vector - start.translation.vector).dot(normal) * 1e3)
            .unwrap_or(f64::NAN)
    };
    let (mut report, mut adjust) = (begun, begun);
    let mut last_mm = travel(&sim.truth());
    let mut seen = lapses(op).await;
    loop {
        let t = sim.truth();
        if t.seated {
            return;
        }
        if press_again_after_a_lapse(op, Hold::Space, &mut seen).await {
            eprintln!(
                "seating {:.0} s: the enabling lapsed or the page let go of the hold; space bar released and pressed again",
                begun.elapsed().as_secs_f64()
            );
        }
        let now_mm = travel(&t);
        if adjust.elapsed() >= SECS(2) {
            let speed = (now_mm - last_mm) / adjust.elapsed().as_secs_f64();
            let next = if speed < 1.0 && !t.in_contact {
                (push_n + 1.0).min(max_push_n)
            } else if speed > 5.0 {
                push_n - 1.0
            } else {
                push_n
            };
            if next != push_n {
                // One step of the slider with the arrow keys (the held pad follows it).
                let key = if next > push_n {
                    fantoccini::key::Key::Right
                } else {
                    fantoccini::key::Key::Left
                };
                op.press_keys("#hand-force", &[key]).await;
                push_n = next;
            }
            (adjust, last_mm) = (std::time::Instant::now(), now_mm);
        }
        if report.elapsed() >= SECS(5) || begun.elapsed() > timeout {
            report = std::time::Instant::now();
            let s = handle.snapshot();
            eprintln!(
                "seating {:.0} s: travel {now_mm:.1} mm, push {push_n} N, pins engaged {}, contact {:.1} N, measured {:?} N, mode {:?}, held by {:?}, conditions {:?}, page lapses {}, commanded {:.1} mm/s, limits {:?}, sim stopped {} clamped {}, joints {:?} commanded {:?}; page: {}",
                begun.elapsed().as_secs_f64(),
                t.pins_engaged,
                t.contact_on_part_in_base.force.norm(),
                s.filtered_wrench_in_tool
                    .map(|w| (w.force.z * 10.0).round() / 10.0),
                s.mode,
                s.motion_limit,
                s.supervisor,
                lapses(op).await,
                s.commanded_twist_in_base.linear.norm() * 1e3,
                s.motion_limits.linear,
                t.stopped,
                t.clamped_targets,
                s.joints_rad.map(|q| q.map(|v| (v.to_degrees() * 100.0).round() / 100.0)),
                s.commanded_joints_rad.map(|q| q.map(|v| (v.to_degrees() * 100.0).round() / 100.0)),
                op.js("return 'status ' + document.getElementById('statusbar').innerText.replace(/\\s+/g, ' ') + ' | notice ' + document.getElementById('notice').innerText + ' | hold held ' + document.getElementById('guide-hold').classList.contains('held') + ' | link ' + (document.body.dataset.link || '?');").await,
            );
        }
        if begun.elapsed() > timeout {
            // Fails with the page's status bar, events and a screenshot.
            op.wait_for(
                &format!("the part seated on its pins within {timeout:?}"),
                "false",
                Duration::ZERO,
            )
            .await;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// One calibration stage through the wizard: hold to run until the fit is shown, check the
/// verdict, and have the engineer accept it at their station.
async fn calibration_stage(op: &mut Browser, eng: &mut Browser, stage: &str) {
    op.wait_for(
        &format!("the {stage} stage"),
        &format!("document.querySelector('#cal-stages li.current')?.dataset.stage === '{stage}' && [...document.querySelectorAll('#cal-pre li')].every(li => li.classList.contains('met'))"),
        SECS(15),
    )
    .await;
    op.type_into("#cal-pose-count", "4").await;
    op.pointer_down("#cal-hold", 0.0, 0.0).await;
    op.wait_for(
        "poses being visited",
        &text_has("mode-v", "calibrating"),
        SECS(15),
    )
    .await;
    hold_until(
        op,
        Hold::Pointer("#cal-hold"),
        "the second pose",
        "/pose [2-9]/.test(document.getElementById('cal-pose-of').innerText)",
        SECS(60),
    )
    .await;
    op.shot(&format!("calibration-{stage}-running")).await;
    // The collision monitor watches the stage and says how close it is to its limit.
    let monitor = op.text("#cal-monitor").await;
    assert!(
        monitor.starts_with("Collision monitor:") && monitor.contains("N peak, stops above"),
        "no collision monitor line while the {stage} stage runs: {monitor:?}"
    );
    eprintln!("{stage} stage: {monitor}");
    hold_until(op, Hold::Pointer("#cal-hold"), "the fit", "!document.getElementById('cal-fit').hidden && document.getElementById('cal-verdict').innerText.length > 0", SECS(180)).await;
    op.pointer_up().await;
    let verdict = op.text("#cal-verdict").await;
    assert!(
        verdict.starts_with("PASS"),
        "the {stage} fit did not pass: {verdict}"
    );
    op.js("document.getElementById('cal-fit').scrollIntoView({block: 'center'}); return true;")
        .await;
    op.shot(&format!("calibration-{stage}-fit")).await;
    eng.wait_for(
        "the pending fit at the engineer's station",
        "!document.getElementById('cal-fit').hidden && !document.getElementById('cal-accept').disabled",
        SECS(15),
    )
    .await;
    eng.shot(&format!("engineer-{stage}-fit")).await;
    eng.click("#cal-accept").await;
    op.wait_for(
        &format!("the accepted {stage} fit"),
        &format!("document.querySelector('#cal-stages li[data-stage={stage}]').classList.contains('done') && document.getElementById('cal-fit').hidden"),
        SECS(15),
    )
    .await;
}

async fn select_loads(b: &Browser, fixture: bool, payload: bool) {
    // The first option is "none", the last the configured load; chosen by clicking.
    for (css, on) in [("#mount-fixture", fixture), ("#mount-payload", payload)] {
        let last = b
            .js(&format!(
                "return document.querySelector('{css}').options.length - 1;"
            ))
            .await
            .as_u64()
            .unwrap_or(0) as usize;
        b.choose_option(css, if on { last } else { 0 }).await;
    }
    b.click("#mount-apply").await;
    b.wait_for(
        "the loads declared",
        "document.getElementById('events-list').innerText.split('\\n')[0].includes('loads declared')",
        SECS(10),
    )
    .await;
}

/// The whole workflow of a technician, with an engineer accepting the fits and a supervisor
/// watching: calibration (fixture, then part), hand guiding with the virtual hand, an Fmax trip
/// and re-arm, seating and fastening, the gravity unload held to completion (the structure
/// then carries the part) and watched live, the supervisor's stop reaching the operator's page.
/// The operator works on a tablet (1024×768): the page fits it, STOP on screen, at each stage.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn technician_workflow_in_headless_chromium() {
    let _one = ONE_AT_A_TIME.lock().await;
    let static_dir = require_bundle();
    let server = TestServer::start(&static_dir, &[]).await;
    let sim = server
        .running
        .state
        .cell
        .sim
        .clone()
        .expect("a simulated cell");
    let world = server
        .running
        .state
        .cell
        .sim_world
        .clone()
        .expect("the simulated world");
    // Calibration happens away from the satellite (a 1.5 m panel tilted 20..40 degrees sweeps
    // half a metre); the structure comes back, facing the part, before it is seated.
    sim.set_structure_present(false)
        .expect("the structure out of the way");
    let url = server.url.clone();
    let shots = shots_dir().join("workflow");
    let _ = std::fs::remove_dir_all(&shots);
    let mut op = Browser::open(1024, 768, &shots).await;

    // Page load → first 3D frame (performance.now() when the frame was read back).
    op.client.goto(&url).await.expect("open the HMI");
    start_up(&op).await;
    op.shot("sign-in").await;

    // 1. Sign in as the operator, take control.
    sign_in(&op, &url, "operator", "operator-demo").await;
    op.click("#lease-take").await;
    op.wait_for("the lease", &text_has("lease-v", "operator"), SECS(10))
        .await;
    op.wait_for(
        "the arm drawn from the server's robot model",
        "Number(document.body.dataset.shapes) > 12",
        SECS(10),
    )
    .await;
    op.shot("signed-in-operator").await;

    // 2. Calibration (paper §2.1): the part off, the fixture alone; then the part clamped on.
    let mut eng = Browser::open(1600, 1000, &shots).await;
    sign_in(&eng, &url, "engineer", "engineer-demo").await;
    op.click("#sim-payload-remove").await;
    op.wait_for(
        "the part taken off",
        &text_has("events-list", "part taken off"),
        SECS(10),
    )
    .await;
    until_truth(&sim, "the part off the fixture", SECS(10), |t| {
        !t.payload_on_arm
    })
    .await;
    select_loads(&op, true, false).await;
    calibration_stage(&mut op, &mut eng, "fixture").await;
    // Declared before it is clamped on: the cell then expects the new weight.
    select_loads(&op, true, true).await;
    op.wait_for(
        "the part declared",
        "document.querySelector('#cal-stages li.current')?.dataset.stage === 'payload'",
        SECS(10),
    )
    .await;
    op.click("#sim-payload-clamp").await;
    op.wait_for(
        "the part clamped on",
        &text_has("events-list", "part clamped on"),
        SECS(10),
    )
    .await;
    until_truth(&sim, "the part clamped on", SECS(10), |t| t.payload_on_arm).await;
    calibration_stage(&mut op, &mut eng, "payload").await;
    eng.close().await;
    op.click("#cal-verify-start").await;
    op.wait_for(
        "calibration valid",
        "document.querySelector('#guide-pre li:first-child').classList.contains('met')",
        SECS(30),
    )
    .await;
    op.shot("calibration-verified").await;

    // 3. Hand guiding with the virtual hand: hold the space bar, drag on the part.
    op.click(".tab[data-card=guide]").await;
    op.wait_for(
        "guiding preconditions",
        "[...document.querySelectorAll('#guide-pre li')].every(li => li.classList.contains('met'))",
        SECS(30),
    )
    .await;
    let before = tool_pose_mm(&op).await;
    space(&op, true).await;
    op.wait_for("guiding", &text_has("mode-v", "hand guiding"), SECS(10))
        .await;
    let part = op.js("const d = document.getElementById('scene').dataset; return [Number(d.partX), Number(d.partY)];").await;
    let (px, py) = (
        part[0].as_f64().unwrap_or(0.0),
        part[1].as_f64().unwrap_or(0.0),
    );
    op.pointer_down("#scene", px, py).await;
    op.pointer_move_by(140.0, 0.0, Duration::from_millis(400))
        .await;
    hold_until(&op, Hold::Space, "the part to move", &format!(
        "(() => {{ const v = [...document.querySelectorAll('#pose-row td')].slice(0,3).map(td => parseFloat(td.innerText)); const b = [{}, {}, {}]; return Math.hypot(v[0]-b[0], v[1]-b[1], v[2]-b[2]) > 20; }})()",
        before[0], before[1], before[2]
    ), SECS(20)).await;
    op.shot("guiding-virtual-hand").await;
    assert_fits(&op, "the tablet workflow, guiding").await;
    op.pointer_up().await;
    let after = tool_pose_mm(&op).await;
    eprintln!("tool moved from {before:?} to {after:?} mm");

    // 4. Trip Fmax with a hard push, then re-arm.
    op.slide_to("#hand-force", 60.0).await;
    op.pointer_down(".pad[data-push='+y']", 0.0, 0.0).await;
    hold_until(
        &op,
        Hold::Space,
        "the protective stop",
        &text_has("mode-v", "PROTECTIVE STOP"),
        SECS(15),
    )
    .await;
    op.pointer_up().await;
    space(&op, false).await;
    op.wait_for(
        "the trip reason",
        "!document.getElementById('guide-trip').hidden",
        SECS(5),
    )
    .await;
    op.shot("fmax-tripped").await;
    // The way out is on every card: re-armed from the status bar with the events card open.
    op.click(".tab[data-card=events]").await;
    op.wait_for(
        "RE-ARM in the status bar",
        "document.getElementById('stop-rearm').offsetParent !== null",
        SECS(5),
    )
    .await;
    op.click("#stop-rearm").await;
    op.wait_for(
        "re-armed",
        "!document.getElementById('mode-v').innerText.includes('STOP') && document.getElementById('stop-rearm').offsetParent === null",
        SECS(10),
    )
    .await;
    op.shot("re-armed").await;
    op.click(".tab[data-card=guide]").await;

    // 5. A supervisor watches from elsewhere and is offered no command but STOP.
    let mut sup = Browser::open(1600, 1000, &shots).await;
    sign_in(&sup, &url, "supervisor", "supervisor-demo").await;
    let hidden = sup.js("return ['cal-hold','guide-hold','lease-take','unload-hold','cal-accept','hand','sim-fasten','stop-rearm'].map(id => document.getElementById(id).offsetParent === null);").await;
    assert_eq!(
        hidden,
        serde_json::json!([true, true, true, true, true, true, true, true]),
        "a supervisor sees command controls"
    );
    // (That the server refuses a supervisor's command is the role matrix's to prove:
    // `cargo nextest run -p featherlift --test api api_roles::`; this test only clicks.)

    // 6. Seat the part: the structure stands 30 mm beyond the part's mating face where the
    // part is now; push it on with the pad along the face normal, fasten, confirm, unload.
    let base_from_payload = sim.truth().base_from_payload.expect("the part's pose");
    let load = &world.clamped_payload.as_ref().expect("a payload").load;
    sim.set_structure(StructureConfig::facing(load, &base_from_payload, 0.03))
        .expect("the structure placed");
    let normal = base_from_payload.rotation * Vector3::z();
    let axis = normal.iamax();
    assert!(
        normal[axis].abs() > 0.6,
        "the part's mating face is far from every base axis: {normal:?}"
    );
    let pad = format!(
        ".pad[data-push='{}{}']",
        if normal[axis] > 0.0 { "+" } else { "-" },
        ["x", "y", "z"][axis]
    );
    let handle = server.running.state.cell.handle.clone();
    // Insertion mode along the tool's z (the part's mating-face normal): the pad's push along
    // the nearest base axis moves the part only along the normal, onto the pins. A careful
    // technician presses gently and steadily, just past the dead band (Fmin 10 N): a few mm/s,
    // so the pins and the face are met softly.
    op.click("#guide-modes .mode[data-mode=insertion]").await;
    op.slide_to("#guide-speed", 20.0).await;
    space(&op, true).await;
    op.wait_for("guiding", &text_has("mode-v", "hand guiding"), SECS(10))
        .await;
    let seating = std::time::Instant::now();
    let approach = Approach {
        pad: pad.clone(),
        start: base_from_payload,
        normal,
        along: normal[axis].abs(),
    };
    seat(&op, &sim, &handle, &approach, SECS(90)).await;
    // Hands off first: the arm slows to a stop on its own (force inside the dead band), then
    // the enabling is let go at rest.
    op.pointer_up().await;
    let deadline = std::time::Instant::now() + SECS(10);
    while !handle.snapshot().supervisor.standstill {
        assert!(
            std::time::Instant::now() < deadline,
            "no standstill after letting go of the seated part"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    space(&op, false).await;
    op.wait_for(
        "End guiding offered",
        "!document.getElementById('guide-end').hidden",
        SECS(5),
    )
    .await;
    op.click("#guide-stop").await;
    op.wait_for(
        "guiding ended",
        &format!("!{}", text_has("mode-v", "hand guiding")),
        SECS(10),
    )
    .await;
    eprintln!(
        "seated in {:.1} s (push along {pad}, {:.2} of it along the face normal)",
        seating.elapsed().as_secs_f64(),
        normal[axis].abs()
    );
    op.shot("seated").await;
    assert_fits(&op, "the tablet workflow, seated").await;
    let mode = op.text("#mode-v").await;
    assert!(
        !mode.contains("STOP"),
        "seating tripped a protective stop: {}",
        op.text("#stop-v").await
    );
    op.click("#sim-fasten").await;
    op.wait_for(
        "the part fastened",
        &text_has("events-list", "part fastened"),
        SECS(10),
    )
    .await;
    until_truth(&sim, "the part fastened", SECS(10), |t| t.fastened).await;
    op.click(".tab[data-card=unload]").await;
    op.click("#unload-fastened").await;
    op.wait_for(
        "fastened confirmed",
        "document.querySelector('#unload-pre li:first-child').classList.contains('met')",
        SECS(10),
    )
    .await;
    op.type_into("#unload-duration", "6").await;
    op.wait_for(
        "unload ready",
        "!document.getElementById('unload-hold').disabled",
        SECS(10),
    )
    .await;
    // Hold to run: the first press starts the ramp, which runs only while it is held.
    let unloading = std::time::Instant::now();
    op.pointer_down("#unload-hold", 0.0, 0.0).await;
    op.wait_for("unloading", &text_has("mode-v", "unloading"), SECS(10))
        .await;
    hold_until(
        &op,
        Hold::Pointer("#unload-hold"),
        "the ramp under way",
        "parseFloat(document.getElementById('unload-pct').innerText) >= 30",
        SECS(30),
    )
    .await;
    op.shot("unload-ramp").await;
    sup.click(".tab[data-card=unload]").await;
    sup.wait_for(
        "the supervisor sees the unload live",
        &text_has("mode-v", "unloading"),
        SECS(10),
    )
    .await;
    sup.shot("supervisor-live").await;
    watch_unload(&op, &sim, &handle, SECS(60)).await;
    op.pointer_up().await;
    let truth = sim.truth();
    eprintln!(
        "unload complete in {:.1} s: the arm carries {:.1} N, the structure {:.1} N; page: {} · support {}",
        unloading.elapsed().as_secs_f64(),
        truth.weight_carried_by_arm_n,
        truth.weight_carried_by_structure_n,
        op.text("#unload-pct").await,
        op.text("#unload-force").await
    );
    let weight_n = world
        .clamped_payload
        .as_ref()
        .expect("a payload")
        .load
        .mass_kg
        * featherlift_core::STANDARD_GRAVITY_M_PER_S2;
    assert!(
        truth.weight_carried_by_structure_n > 0.9 * weight_n,
        "after the unload the structure carries only {:.1} N of the part's {weight_n:.1} N",
        truth.weight_carried_by_structure_n
    );
    op.js(
        "document.getElementById('unload-record').scrollIntoView({block: 'center'}); return true;",
    )
    .await;
    op.shot("unload-complete").await;
    assert_fits(&op, "the tablet workflow, unload complete").await;
    sup.click(".tab[data-card=events]").await;
    sup.wait_for(
        "the operator's name",
        &text_has("ev-operator", "operator"),
        SECS(5),
    )
    .await;
    sup.shot("supervisor-events").await;

    // Language: switch to Chinese at any time.
    op.click("#lang").await;
    op.wait_for("Chinese labels", "document.documentElement.lang === 'zh-CN' && document.querySelector('#estop .big').innerText === '停止'", SECS(5)).await;
    op.shot("zh-CN").await;

    // 7. The protective stop works from the supervisor's page and reaches the operator's as a
    // latched stop with its cause.
    sup.click("#estop").await;
    op.wait_for(
        "the supervisor's stop on the operator's page",
        "document.getElementById('mode-v').innerText.includes('保护性停止') && document.getElementById('stop-v').innerText.length > 1",
        SECS(10),
    )
    .await;
    op.shot("supervisor-stop").await;
    let errors = op.js("return window.hmiErrors;").await;
    assert_eq!(
        errors,
        serde_json::json!([]),
        "the operator's page logged errors"
    );

    sup.close().await;
    op.close().await;
    server.stop().await;
}
