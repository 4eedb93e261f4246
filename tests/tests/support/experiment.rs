//! One acceptance run of a paper experiment through the scenario runner, judged against the
//! simulation's ground truth (shared by `acceptance.rs`, in process, and `acceptance_wire.rs`,
//! over the wire).

use featherlift::scenario::{Launched, launch};
use featherlift_core::{STANDARD_GRAVITY_M_PER_S2, rotation_from_abc_deg};
use featherlift_protocol::assembly::AssemblyResult;
use featherlift_protocol::calibration::{CalibrationResult, Stage};
use featherlift_scenario::{HttpTechnician, Report, ScenarioName, Technician};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use std::path::{Path, PathBuf};

/// Enabling lapses a run may have (each a heartbeat more than 200 ms late, then a fresh press).
pub const MAX_ENABLING_LAPSES: u32 = 2;

/// Commands a run may send again after `no_answer` or `data_not_fresh`, each cause.
pub const MAX_RESENDS: u32 = 5;

/// The robot's cycle, s (RSI IPO_FAST; the simulated cell's tick).
const CYCLE_S: f64 = 0.004;

/// Holds for late robot states a run may have (each stops the cell's motion for a cycle).
pub const MAX_LATE_HOLDS: u64 = 5;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The centre of mass of a mounted load in the tool frame, mm (ground truth).
fn com_in_tool_mm(
    launched: &Launched,
    mounted: &featherlift_cell::sim::MountedLoad,
) -> Vector3<f64> {
    let c = &launched.running.state.config.cell;
    let t = c.sensor_from_tool_mm;
    let (a, b, cc) = (
        c.sensor_from_tool_abc_deg[0],
        c.sensor_from_tool_abc_deg[1],
        c.sensor_from_tool_abc_deg[2],
    );
    let sensor_from_tool = Isometry3::from_parts(
        Translation3::new(t[0] / 1000.0, t[1] / 1000.0, t[2] / 1000.0),
        rotation_from_abc_deg(a, b, cc),
    );
    let com_in_sensor = mounted.sensor_from_load * Point3::from(mounted.load.com_in_load_m);
    (sensor_from_tool.inverse() * com_in_sensor).coords * 1000.0
}

fn check_fit(fit: &CalibrationResult, mass_kg: f64, com_mm: Vector3<f64>, report: &Report) {
    let settings = &report.record.settings;
    assert!(
        (fit.mass_kg - mass_kg).abs() <= 0.005 * mass_kg,
        "{:?} mass {} kg, truth {mass_kg} kg",
        fit.stage,
        fit.mass_kg
    );
    let error_mm = (Vector3::from(fit.com_in_tool_mm) - com_mm).norm();
    assert!(
        error_mm < 2.0,
        "{:?} centre of mass {:?} mm, truth {com_mm:?} mm ({error_mm:.2} mm off)",
        fit.stage,
        fit.com_in_tool_mm
    );
    assert!(
        fit.r >= 0.95 && fit.r >= settings.fit_min_correlation,
        "{:?} R {}",
        fit.stage,
        fit.r
    );
    let limit_n = settings.fit_sigma_factor_k * settings.force_min_n;
    assert!(
        settings.fit_sigma_factor_k < 1.0 && fit.sigma_n <= limit_n,
        "{:?} sigma {} N > k*Fmin {limit_n} N",
        fit.stage,
        fit.sigma_n
    );
}

/// Runs scenario `name` on a fresh server (configuration overrides `extra`, e.g. over the wire)
/// with the in-process technician, or the HTTP-only one if `over_http`, and checks everything
/// against the simulation's ground truth, with at most [`MAX_ENABLING_LAPSES`] lapses of the
/// enabling, [`MAX_RESENDS`] resends of each cause and [`MAX_LATE_HOLDS`] holds for late robot
/// states. Returns the SCHED_FIFO priority the cell thread ran at (what `/api/health` reports
/// as `cell_fifo_priority`).
pub async fn experiment(
    name: ScenarioName,
    over_http: bool,
    extra: &[(String, String)],
) -> Option<u8> {
    let wall = std::time::Instant::now();
    // FEATHERLIFT_ACCEPTANCE_RESULTS=<dir>: the results are written to <dir>/<scenario> and
    // kept; otherwise to a temporary folder, removed when the run passes.
    let keep = std::env::var_os("FEATHERLIFT_ACCEPTANCE_RESULTS").map(PathBuf::from);
    let results = keep.as_ref().map_or_else(
        || {
            std::env::temp_dir().join(format!(
                "featherlift-acceptance-{}-{}",
                name.slug(),
                std::process::id()
            ))
        },
        |dir| dir.join(name.slug()),
    );
    let _ = std::fs::remove_dir_all(&results);
    let config = root().join("config/default.toml");
    let launched = launch(name, &config, &root(), &results, extra)
        .await
        .expect("the server starts on the simulated cell");
    let sim = launched.running.state.cell.sim.clone().expect("simulated");
    let [fixture_truth, _] = sim.loads();
    let fixture_truth = fixture_truth.expect("a fixture");
    let payload_truth = launched.technician.truth();
    let payload_mounted = launched
        .running
        .state
        .cell
        .sim_world
        .as_ref()
        .and_then(|w| w.clamped_payload.clone())
        .expect("a payload");
    assert!(payload_truth.payload_on_arm);
    let technician: &dyn Technician = if over_http {
        &HttpTechnician
    } else {
        &launched.technician
    };
    let outcome = featherlift_scenario::run(name, &launched.options, technician).await;
    let truth = sim.truth();
    let snapshot = launched.running.state.cell.handle.snapshot();
    let last_stop = snapshot.last_stop;
    let cell_fifo_priority = launched
        .running
        .state
        .cell
        .handle
        .realtime()
        .and_then(|r| r.fifo_priority);
    eprintln!("{}: cell counters {:?}", name.slug(), snapshot.counters);
    let (fixture_com, payload_com) = (
        com_in_tool_mm(&launched, &fixture_truth),
        com_in_tool_mm(&launched, &payload_mounted),
    );
    let run_file = launched
        .running
        .state
        .recorder
        .as_ref()
        .map(|r| r.path().to_owned());
    launched.stop().await;
    replay_the_recording(name, run_file, snapshot.counters.cycles);
    let report = outcome.unwrap_or_else(|e| {
        panic!(
            "{}: {e} (last stop {last_stop:?}; report in {})",
            name.slug(),
            results.display()
        )
    });
    eprint!("{}", report.summary());
    let cell_s = snapshot.counters.cycles as f64 * CYCLE_S;
    let wall_s = wall.elapsed().as_secs_f64();
    eprintln!(
        "{}: simulated {cell_s:.1} s of cell time in {wall_s:.1} s wall (ratio {:.2}; server \
         start to stop)",
        name.slug(),
        cell_s / wall_s
    );

    // The technician's patience is bounded: lapses, resends and late holds are counted.
    assert!(
        report.enabling_lapses <= MAX_ENABLING_LAPSES,
        "{}: the enabling lapsed {} times (at most {MAX_ENABLING_LAPSES})",
        name.slug(),
        report.enabling_lapses
    );
    let resends = report.resends;
    assert!(
        resends.no_answer <= MAX_RESENDS && resends.data_not_fresh <= MAX_RESENDS,
        "{}: commands sent again {resends:?} (at most {MAX_RESENDS} each)",
        name.slug()
    );
    assert!(
        snapshot.counters.robot_late_holds <= MAX_LATE_HOLDS,
        "{}: {} holds for late robot states (at most {MAX_LATE_HOLDS})",
        name.slug(),
        snapshot.counters.robot_late_holds
    );

    // Paper §2.1: both loads recovered, each fit valid by the paper's rule.
    let [fixture, payload] = &report.calibrations[..] else {
        panic!("two calibrations: {:?}", report.calibrations)
    };
    assert_eq!(
        (fixture.stage, payload.stage),
        (Stage::Fixture, Stage::Payload)
    );
    check_fit(fixture, fixture_truth.load.mass_kg, fixture_com, &report);
    check_fit(payload, payload_mounted.load.mass_kg, payload_com, &report);
    assert!((payload_mounted.load.mass_kg - name.mass_kg()).abs() < 1e-9);

    // Guided below the stop limit all the way; no protective stop.
    assert!(
        report.peak_guiding_force_n < report.record.settings.force_max_n,
        "peak guiding force {} N",
        report.peak_guiding_force_n
    );
    assert!(last_stop.is_none(), "no protective stop: {last_stop:?}");

    // Located on the pins, fastened, the clamps open: the structure holds the part.
    assert!(
        truth.fastened && truth.pins_engaged && !truth.payload_on_arm,
        "fastened on its pins, off the arm: {truth:?}"
    );

    // Paper §1: the unload hands exactly the part's weight to the structure, without a jump.
    let part_weight_n = name.mass_kg() * STANDARD_GRAVITY_M_PER_S2;
    let unload = report
        .unload
        .expect("the unload seen in the simulation's truth");
    assert!(
        (unload.final_structure_support_n - part_weight_n).abs() <= 0.01 * part_weight_n,
        "the structure carries {} N of {part_weight_n} N at the end of the unload",
        unload.final_structure_support_n
    );
    assert!(
        unload.max_support_rate_n_per_s <= 3.0 * unload.mean_ramp_rate_n_per_s
            && unload.max_support_step_n <= 0.05 * part_weight_n,
        "the support changed in a jump: {unload:?}"
    );

    // The assembly record: completed, with the calibration used, the steps, the unload curve.
    let record = &report.record;
    assert_eq!(record.result, Some(AssemblyResult::Completed));
    assert_eq!(record.part_number, name.slug());
    assert!(
        record.calibration_id.is_some(),
        "the calibration in force (calibrated before the session) is named"
    );
    // Every step after the session opened is in the record (the calibration before it is in
    // the report's log only), the session's opening and its end besides.
    let recorded = report.steps.iter().filter(|s| s.recorded).count();
    assert!(
        recorded >= 8 && record.events.len() >= recorded + 2,
        "{} events for {recorded} recorded steps",
        record.events.len(),
    );

    // Seated: pressed onto the pins and the face below the stop limit, ending on the face.
    let seating = report.seating.expect("a seating");
    assert!(
        seating.completed
            && seating.pins_in_t_s.is_some()
            && seating.peak_force_n < report.record.settings.force_max_n,
        "seating: {seating:?}"
    );
    let curve = &record.unload_curve;
    assert!(curve.len() >= 10, "unload curve of {} points", curve.len());
    let first = curve.first().map_or(f64::NAN, |p| p.target_n);
    let last = curve.last().map_or(f64::NAN, |p| p.target_n);
    assert!(
        first > 0.9 * part_weight_n && last.abs() < 0.05 * part_weight_n,
        "unload target from {first} N to {last} N"
    );

    // The results folder: the report with its plots and the record beside it.
    assert_eq!(report.html_path, results.join("report.html"));
    let html = std::fs::read_to_string(&report.html_path).expect("report.html");
    assert!(
        html.matches("<svg").count() >= 12,
        "wrench (2), sensor, position, speed, seating (force, torque, speed, distance), \
         calibration fit, unload curve, load path plots"
    );
    assert!(
        !html.contains("No unload took place") && !html.contains("FAILED"),
        "a completed run's report"
    );
    assert!(
        !html.contains("<script") && !html.contains("src=\"http"),
        "self-contained"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(results.join("record.json")).expect("record.json"))
            .expect("record.json is JSON");
    assert_eq!(json["report"]["record"]["id"], record.id);
    assert!(
        report.sample_count > 1000,
        "{} telemetry frames",
        report.sample_count
    );
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&results);
    }
    cell_fifo_priority
}

/// The experiment's recording is its golden trace: fed through a fresh controller built from
/// the recording, every decision (the command to the robot each cycle, the mode, each command's
/// acceptance) is the recorded one.
fn replay_the_recording(name: ScenarioName, run_file: Option<PathBuf>, cycles: u64) {
    let run_file = run_file.expect("the default configuration records the run");
    let report = featherlift::replay::replay_file(&run_file).expect("the recording replays");
    eprintln!(
        "{}: replay of {} ({} bytes): {}",
        name.slug(),
        run_file.display(),
        std::fs::metadata(&run_file).map_or(0, |m| m.len()),
        report.summary()
    );
    assert!(report.complete, "the shutdown completes the run file");
    assert!(report.stopped.is_none(), "{:?}", report.stopped);
    assert_eq!(report.differences, 0, "{:?}", report.listed);
    assert!(
        report.cycles >= cycles,
        "{} cycles replayed, {cycles} answered before the stop",
        report.cycles
    );
    assert_eq!(report.fits, 2, "the fixture's and the payload's fits");
    assert_eq!(report.sessions.len(), 1, "one assembly session");
}
