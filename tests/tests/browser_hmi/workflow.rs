//! The technician's whole job on the default cell, from the page alone, on a tablet (1024×768):
//! sensor offset with nothing mounted, the fixture stage, the part stage (an engineer accepting
//! each fit at their station), the verification, the virtual hand and an Fmax trip, guiding the
//! part to the structure's face and onto its pins by the seating readout, fastening, the gravity
//! unload held to completion, and the release: clamps open, the fixture alone declared, the arm
//! guided clear of the part. A supervisor watches and stops the cell at the end.

use crate::guide_steps::{
    align_over_the_pins, guide_clear, guide_to_the_face, push_onto_the_pins, settle,
};
use crate::holding::{Hold, hold_until, lapses};
use crate::workflow_steps::{Engineer, calibration_stage, select_loads, watch_unload};
use crate::{
    ONE_AT_A_TIME, SECS, assert_fits, shots_dir, sign_in, space, start_up, text_has, tool_pose_mm,
};
use featherlift_tests::browser::{Browser, require_bundle};
use featherlift_tests::sim_server::TestServer;
use std::time::Duration;

/// The most times the page may ask for a new press of an enabling in one run (each lapse or
/// hold the page let go by itself: a starved page on a loaded machine).
const MAX_LAPSES: u64 = 2;

/// Clicks one of the simulation's buttons for the technician's hands and waits for its event.
async fn act(b: &Browser, id: &str, event: &str) {
    b.click(&format!("#{id}")).await;
    b.wait_for(event, &text_has("events-list", event), SECS(10))
        .await;
}

/// Holds the space bar to guide, in `mode`, and waits for the guiding.
async fn start_guiding(b: &Browser, mode: &str) {
    b.click(&format!("#guide-modes .mode[data-mode={mode}]"))
        .await;
    space(b, true).await;
    b.wait_for("guiding", &text_has("mode-v", "hand guiding"), SECS(10))
        .await;
}

/// Lets go of the space bar with the arm at rest and ends the guiding.
async fn end_guiding(b: &Browser) {
    space(b, false).await;
    b.wait_for(
        "End guiding offered",
        "!document.getElementById('guide-end').hidden",
        SECS(5),
    )
    .await;
    b.click("#guide-stop").await;
    b.wait_for(
        "guiding ended",
        &format!("!{}", text_has("mode-v", "hand guiding")),
        SECS(10),
    )
    .await;
}

/// At rest, with guiding ended: verify the calibration and re-tare from the calibration card.
async fn retare_at_rest(b: &mut Browser) {
    b.click(".tab[data-card=cal]").await;
    b.wait_for(
        "Verify at rest offered",
        "!document.getElementById('cal-verify').hidden",
        SECS(5),
    )
    .await;
    b.click("#cal-verify-start").await;
    b.wait_for("verifying", &text_has("mode-v", "verif"), SECS(10))
        .await;
    b.wait_for(
        "the verification's residual at rest",
        &text_has("mode-v", "idle"),
        SECS(30),
    )
    .await;
    b.click("#cal-retare").await;
    b.wait_for(
        "the re-tare",
        "document.getElementById('events-list').innerText.split('\\n')[0].includes('re-tared')",
        SECS(10),
    )
    .await;
    b.shot("re-tared").await;
}

/// The whole workflow of a technician (see the module's comment).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn technician_workflow_in_headless_chromium() {
    let _one = ONE_AT_A_TIME.lock().await;
    let static_dir = require_bundle();
    let server = TestServer::start(&static_dir, &[]).await;
    // Ground truth, printed while the unload runs to diagnose a stall; never decides anything.
    let sim = server
        .running
        .state
        .cell
        .sim
        .clone()
        .expect("a simulated cell");
    let url = server.url.clone();
    let shots = shots_dir().join("workflow");
    let _ = std::fs::remove_dir_all(&shots);
    let begun = std::time::Instant::now();
    let mut op = Browser::open(1024, 768, &shots).await;
    op.client.goto(&url).await.expect("open the HMI");
    start_up(&op).await;
    op.shot("sign-in").await;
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

    // 1. Calibration (paper §2.1), the structure where the configuration puts it: the sensor
    // offset with nothing mounted, the fixture alone, then the part clamped on.
    // The engineer's and the supervisor's stations are small windows: on two cores every
    // software-rendered 3D view slows the technician's page.
    let eng = Engineer {
        url: &url,
        shots: &shots,
    };
    act(&op, "sim-payload-remove", "part taken off").await;
    act(&op, "sim-fixture-remove", "fixture taken off").await;
    select_loads(&op, false, false).await;
    calibration_stage(&mut op, &eng, "offset").await;
    // Declared before it is mounted: the cell then expects the new weight.
    select_loads(&op, true, false).await;
    act(&op, "sim-fixture-mount", "fixture mounted").await;
    calibration_stage(&mut op, &eng, "fixture").await;
    select_loads(&op, true, true).await;
    act(&op, "sim-payload-clamp", "part clamped on").await;
    calibration_stage(&mut op, &eng, "payload").await;
    op.click("#cal-verify-start").await;
    op.wait_for(
        "calibration valid",
        "document.querySelector('#guide-pre li:first-child').classList.contains('met')",
        SECS(30),
    )
    .await;
    op.shot("calibration-verified").await;

    // 2. Hand guiding with the virtual hand: hold the space bar, drag on the part.
    op.click(".tab[data-card=guide]").await;
    op.wait_for(
        "guiding preconditions",
        "[...document.querySelectorAll('#guide-pre li')].every(li => li.classList.contains('met'))",
        SECS(30),
    )
    .await;
    let before = tool_pose_mm(&op).await;
    start_guiding(&op, "translation").await;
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
    eprintln!(
        "tool moved from {before:?} to {:?} mm",
        tool_pose_mm(&op).await
    );

    // 3. Trip Fmax with a hard push (the slider to its end), then re-arm.
    use fantoccini::key::Key;
    op.press_keys("#hand-force", &[Key::End]).await;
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
        "RE-ARM in the status bar, its label whole",
        "(b => b.offsetParent !== null && b.scrollWidth <= b.clientWidth + 1)(document.getElementById('stop-rearm'))",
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

    // A supervisor watches from elsewhere and is offered no command but STOP.
    let mut sup = Browser::open(800, 600, &shots).await;
    sign_in(&sup, &url, "supervisor", "supervisor-demo").await;
    let hidden = sup.js("return ['cal-hold','guide-hold','lease-take','unload-hold','cal-accept','hand','sim-fasten','sim-fixture-remove','stop-rearm'].map(id => document.getElementById(id).offsetParent === null);").await;
    assert_eq!(
        hidden,
        serde_json::json!([true, true, true, true, true, true, true, true, true]),
        "a supervisor sees command controls"
    );

    // 4. Guide to the face: the readout says how far the part is from its seated pose; across
    // and down with the pads (translation), then onto the pins along the face normal, gently,
    // still translating: the pins' lead-in cones centre the holes.
    op.wait_for(
        "the seating readout",
        "!document.getElementById('guide-seat').hidden && document.getElementById('seat-lines').innerText.includes('pin 1')",
        SECS(10),
    )
    .await;
    op.slide_to("#guide-speed", 50.0).await;
    start_guiding(&op, "translation").await;
    op.shot("guide-to-the-face").await;
    guide_to_the_face(&op).await;
    op.shot("above-the-pins").await;
    // Before the fine work a careful technician takes the sensor's drift since the
    // calibration out: at rest, verify and re-tare (the card's buttons), then guide on.
    end_guiding(&op).await;
    retare_at_rest(&mut op).await;
    op.click(".tab[data-card=guide]").await;
    start_guiding(&op, "translation").await;
    let over = align_over_the_pins(&op).await;
    op.shot("over-the-pins").await;
    assert!(
        op.text("#guide-next").await.contains("Translate only"),
        "over the pins, the card does not say to go onto them: {}",
        op.text("#guide-next").await
    );
    space(&op, false).await;
    let down = over.to_seat.expect("the move to the seated pose");
    let axis = (0..3)
        .max_by(|&a, &b| down[a].abs().total_cmp(&down[b].abs()))
        .unwrap_or(2);
    let pad = format!(
        ".pad[data-push='{}{}']",
        if down[axis] > 0.0 { "+" } else { "-" },
        ["x", "y", "z"][axis]
    );
    // Full speed scale: near the structure the cell slows the part to its contact speed itself.
    let speed = op.slide_to("#guide-speed", 100.0).await;
    assert_eq!(speed, 100.0, "the speed slider");
    start_guiding(&op, "translation").await;
    let seating = push_onto_the_pins(&op, &pad, SECS(90)).await;
    // Hands off first: the arm slows to a stop on its own, then the enabling is let go at rest.
    op.pointer_up().await;
    settle(&op, "the seated part").await;
    end_guiding(&op).await;
    eprintln!(
        "seated in {:.1} s (push along {pad})",
        seating.as_secs_f64()
    );
    op.shot("seated").await;
    assert_fits(&op, "the tablet workflow, seated").await;
    let mode = op.text("#mode-v").await;
    assert!(
        !mode.contains("STOP"),
        "seating tripped a protective stop: {}",
        op.text("#stop-v").await
    );

    // 5. Fasten, confirm, and hold the gravity unload to its end.
    act(&op, "sim-fasten", "part fastened").await;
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
    watch_unload(&op, &sim, SECS(60)).await;
    op.pointer_up().await;
    let record = op
        .js("return [...document.querySelectorAll('#unload-record-t td')].map(td => parseFloat(td.innerText));")
        .await;
    let (handed, support) = (
        record[0].as_f64().unwrap_or(f64::NAN),
        record[1].as_f64().unwrap_or(f64::NAN),
    );
    eprintln!(
        "unload complete in {:.1} s: the record shows {handed:.1} N handed over, final support {support:.1} N",
        unloading.elapsed().as_secs_f64()
    );
    // The record's final support is what the arm still holds of the part: about nothing.
    let structure_n = sim.truth().weight_carried_by_structure_n;
    assert!(
        support.abs() < 0.05 * handed && handed > 500.0 && structure_n > 0.9 * handed,
        "after the unload the arm still holds {support:.1} N of the part's {handed:.1} N (the \
         structure carries {structure_n:.1} N)"
    );
    op.js(
        "document.getElementById('unload-record').scrollIntoView({block: 'center'}); return true;",
    )
    .await;
    op.shot("unload-complete").await;
    assert_fits(&op, "the tablet workflow, unload complete").await;

    // 6. Release: the clamps open, the fixture alone declared (its fit still holds), the arm
    // guided clear of the part.
    act(&op, "sim-clamps-open", "clamps opened").await;
    op.click(".tab[data-card=cal]").await;
    select_loads(&op, true, false).await;
    // The loads changed: the card offers the check at rest again where it is needed.
    if op
        .js("return !document.getElementById('cal-verify').hidden;")
        .await
        == serde_json::json!(true)
    {
        op.click("#cal-verify-start").await;
    }
    op.click(".tab[data-card=guide]").await;
    op.wait_for(
        "guiding preconditions with the fixture alone",
        "[...document.querySelectorAll('#guide-pre li')].every(li => li.classList.contains('met')) && document.getElementById('seat-lines').innerText.includes('from the part')",
        SECS(30),
    )
    .await;
    op.shot("release-clamps-open").await;
    op.slide_to("#guide-speed", 50.0).await;
    start_guiding(&op, "translation").await;
    let clear = guide_clear(&op, SECS(60)).await;
    end_guiding(&op).await;
    eprintln!("released: {}", clear.text);
    assert!(
        op.text("#guide-next").await.contains("the job is done"),
        "the card does not show the job done: {}",
        op.text("#guide-next").await
    );
    op.shot("released-arm-clear").await;
    assert_fits(&op, "the tablet workflow, released").await;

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
    let asked_again = lapses(&op).await;
    eprintln!(
        "the page asked for a new press of an enabling {asked_again} time(s) (at most {MAX_LAPSES}); the whole job took {:.0} s",
        begun.elapsed().as_secs_f64()
    );
    assert!(
        asked_again <= MAX_LAPSES,
        "the enabling lapsed {asked_again} times in one run (at most {MAX_LAPSES})"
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
