//! The technician's calibration and unload steps on the page: declaring the loads with the
//! selects, a calibration stage held to its fit and accepted at the engineer's station, the
//! unload held to its record.

use crate::holding::{Hold, hold_until, lapses, press_again_after_a_lapse};
use crate::{SECS, text_has};
use featherlift_cell::sim::SimControl;
use featherlift_tests::browser::Browser;
use std::time::Duration;

/// Declares the loads mounted with the card's two selects (the first option is "none", the
/// last the configured load) and Declare, as the technician does.
pub(crate) async fn select_loads(b: &Browser, fixture: bool, payload: bool) {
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

/// One calibration stage through the wizard: the pose count typed (not for the offset stage,
/// which reads the sensor where the arm stands), hold to run until the fit is shown, check the
/// verdict, and have the engineer accept it at their station. The engineer's page is opened for
/// the decision and closed after it (their station is another computer: on the test's two cores
/// a second software-rendered 3D view left open stalls the technician's page).
pub(crate) async fn calibration_stage(op: &mut Browser, engineer: &Engineer<'_>, stage: &str) {
    op.wait_for(
        &format!("the {stage} stage"),
        &format!("document.querySelector('#cal-stages li.current')?.dataset.stage === '{stage}' && [...document.querySelectorAll('#cal-pre li')].every(li => li.classList.contains('met'))"),
        SECS(15),
    )
    .await;
    let moves = stage != "offset";
    if moves {
        op.type_into("#cal-pose-count", "4").await;
    }
    op.shot(&format!("calibration-{stage}-ready")).await;
    op.pointer_down("#cal-hold", 0.0, 0.0).await;
    if moves {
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
    }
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
    let mut eng = Browser::open(800, 600, engineer.shots).await;
    crate::sign_in(&eng, engineer.url, "engineer", "engineer-demo").await;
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
    eng.close().await;
}

/// Where the engineer's station signs in, and where its screenshots go.
pub(crate) struct Engineer<'a> {
    pub url: &'a str,
    pub shots: &'a std::path::Path,
}

/// Holds HOLD TO UNLOAD (pressed already) until the page shows the unload record, pressing again
/// after a lapse of the enabling. Every 2 s (and on a stop) it prints the page's ramp and, for
/// diagnosis only, who carries the weight in the simulation, so a ramp that stalls or trips says
/// where. Decides only from the page.
pub(crate) async fn watch_unload(op: &Browser, sim: &SimControl, timeout: Duration) {
    let hold = Hold::Pointer("#unload-hold");
    let begun = std::time::Instant::now();
    let mut report = begun;
    let mut seen = lapses(op).await;
    let record = "!document.getElementById('unload-record').hidden";
    let done = format!("return {record};");
    loop {
        let stopped = op
            .js("return document.getElementById('mode-v').innerText.includes('STOP') || document.getElementById('mode-v').innerText.toLowerCase().includes('fault');")
            .await
            == serde_json::Value::Bool(true);
        if stopped || report.elapsed() >= SECS(2) || begun.elapsed() > timeout {
            report = std::time::Instant::now();
            let t = sim.truth();
            let c = t.contact_on_part_in_base.force;
            eprintln!(
                "unload {:.1} s: page {} · support {} {}; sim: arm {:.1} N, structure {:.1} N, contact on part [{:.1}, {:.1}, {:.1}] N, pins {}, fastened {}",
                begun.elapsed().as_secs_f64(),
                op.text("#unload-pct").await,
                op.text("#unload-force").await,
                op.text("#unload-target").await,
                t.weight_carried_by_arm_n,
                t.weight_carried_by_structure_n,
                c.x,
                c.y,
                c.z,
                t.pins_engaged,
                t.fastened,
            );
        }
        if stopped || begun.elapsed() > timeout {
            op.wait_for("the unload complete", record, Duration::ZERO)
                .await;
        }
        if op.js(&done).await == serde_json::Value::Bool(true) {
            return;
        }
        press_again_after_a_lapse(op, hold, &mut seen).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}
