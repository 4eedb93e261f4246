//! The operator HMI in headless Chromium against the real server on the simulated cell: sign in,
//! calibrate to an accepted fit, guide the part with the virtual hand, trip Fmax and re-arm, run
//! gravity unload to completion, and watch it all from a supervisor's page that cannot command.
//!
//! Needs the HMI bundle (`static/pkg/`, built by `build_web`) and Chromium + chromedriver
//! (`ensure_chromium`); `scripts/test.sh` provides both. A screenshot of every step is saved in
//! `$CARGO_TARGET_TMPDIR/browser/`.

#![allow(clippy::expect_used)]

mod guide_steps;
mod holding;
mod workflow;
mod workflow_steps;

use fantoccini::actions::{InputSource, KeyAction, KeyActions};

use featherlift_tests::browser::{Browser, require_bundle};
use featherlift_tests::sim_server::TestServer;
use std::path::PathBuf;
use std::time::Duration;

pub(crate) const SECS: fn(u64) -> Duration = Duration::from_secs;

pub(crate) fn shots_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser")
}

pub(crate) async fn sign_in(b: &Browser, url: &str, user: &str, password: &str) {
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
pub(crate) fn text_has(id: &str, needle: &str) -> String {
    format!("document.getElementById('{id}').innerText.includes('{needle}')")
}

/// Waits for the first 3D frame and prints start-up's milestones (ms after navigation start):
/// the page shell shown, the wasm received, the wasm running, the renderer made, the first frame
/// drawn; with the
/// wasm's bytes on the wire and unpacked. Checks that the shell showed before the wasm ran, that
/// the wasm came compressed, and that the frame drew something. The goal (first frame within
/// 1.0 s on a quiet machine) is printed, not asserted: wall time on a shared machine is not a
/// test's to judge.
pub(crate) async fn start_up(b: &Browser) {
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
pub(crate) async fn assert_fits(b: &Browser, what: &str) {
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

pub(crate) async fn tool_pose_mm(b: &Browser) -> [f64; 3] {
    let v = b.js("return [...document.querySelectorAll('#pose-row td')].slice(0,3).map(td => parseFloat(td.innerText));").await;
    let n = |i: usize| v[i].as_f64().unwrap_or(f64::NAN);
    [n(0), n(1), n(2)]
}

pub(crate) async fn space(b: &Browser, down: bool) {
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
pub(crate) static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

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
