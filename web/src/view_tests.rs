//! Tests of the panel rules against hand-built telemetry frames.

use super::*;
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::telemetry::{Cause, CellCounters, SupervisorFlags, WireTwist};

fn frame() -> TelemetryFrame {
    TelemetryFrame {
        frame: 1,
        robot_sequence: 10,
        server_time_unix_ms: 0,
        simulated: true,
        mode: Mode::Idle,
        last_stop: None,
        joints_deg: Some([0.0; 6]),
        tool_pose_in_base: None,
        flange_pose_in_base: None,
        raw_wrench_in_sensor: None,
        external_wrench_in_tool: None,
        filtered_wrench_in_tool: None,
        commanded_twist_in_base: WireTwist {
            linear_mm_per_s: [0.0; 3],
            angular_deg_per_s: [0.0; 3],
        },
        supervisor: SupervisorFlags {
            robot_fresh: true,
            sensor_fresh: true,
            no_latch: true,
            within_limits: true,
            standstill: true,
            ..SupervisorFlags::default()
        },
        lease_holder: None,
        settings_checksum: String::new(),
        calibration_progress: None,
        offset_calibration: None,
        fixture_calibration: None,
        payload_calibration: None,
        pending_calibration: None,
        pending_calibration_id: None,
        calibration_failure: None,
        mounted: MountedLoads::default(),
        residual_at_rest_in_tool: None,
        unload: None,
        fastened: false,
        open_assembly_id: None,
        counters: CellCounters::default(),
        cycle_last_us: 0.0,
        cycle_max_us: 0.0,
        sim: None,
        last_exit: None,
        motion_limit: None,
        approach_speed_cap_mm_per_s: None,
    }
}

const ME: Me<'static> = Me {
    username: "op",
    holds_lease: true,
    observer: false,
};
const NOT_ME: Me<'static> = Me {
    username: "op",
    holds_lease: false,
    observer: false,
};
const SUPERVISOR: Me<'static> = Me {
    username: "sup",
    holds_lease: false,
    observer: true,
};

fn stopped(code: &str, message: &str) -> Mode {
    Mode::ProtectiveStop {
        cause: Cause::new(code, message, Default::default()),
    }
}

#[test]
fn a_latched_stop_shows_its_cause_and_blocks_every_step() {
    let mut f = frame();
    f.mode = stopped("force_limit", "external force 41.2 N above Fmax 30.0 N");
    assert_eq!(
        stop_cause(Lang::En, &f).as_deref(),
        Some("external force 41.2 N above Fmax 30.0 N")
    );
    assert_eq!(
        latched_cause(&f).map(|c| c.code.as_str()),
        Some("force_limit")
    );
    let zh = stop_cause(Lang::ZhCn, &f).unwrap_or_default();
    assert!(zh.contains("41.2 N") && zh.contains("Fmax 30.0 N"), "{zh}");
    for pre in [
        calibration_preconditions(Lang::En, &f, &ME),
        guiding_preconditions(Lang::En, &f, &ME, 10.0),
        unload_preconditions(Lang::En, &f, &ME),
    ] {
        let latch = pre
            .iter()
            .find(|p| p.label == tr(Lang::En, T::PreNoLatch))
            .unwrap();
        assert!(!latch.met);
        assert!(latch.why.contains("41.2 N"));
    }
    let next = next_action(Lang::En, Card::Guiding, &f, &[], &ME);
    assert!(next.contains("RE-ARM"), "{next}");
}

#[test]
fn the_last_stop_stays_visible_after_reset() {
    let mut f = frame();
    f.last_stop = Some(Cause::new(
        "requested",
        "stop requested by sup",
        Default::default(),
    ));
    assert_eq!(
        stop_cause(Lang::En, &f).as_deref(),
        Some("a protective stop was requested")
    );
    assert!(!latched(&f));
    assert_eq!(
        latched_cause(&f),
        None,
        "a re-armed stop is no longer the stop"
    );
}

#[test]
fn a_supervisor_sees_who_operates_not_a_lease_of_their_own() {
    let mut f = frame();
    f.lease_holder = Some("operator".into());
    let lease = |pre: &[Precondition]| {
        pre.iter()
            .find(|p| p.label == tr(Lang::En, T::PreLeaseHolder))
            .cloned()
    };
    let pre = unload_preconditions(Lang::En, &f, &SUPERVISOR);
    let line = lease(&pre).expect("the operator line");
    assert!(line.met && line.why.contains("operator"), "{line:?}");
    assert!(!pre.iter().any(|p| p.label == tr(Lang::En, T::PreLease)));
    f.lease_holder = None;
    let line = lease(&guiding_preconditions(Lang::En, &f, &SUPERVISOR, 10.0)).expect("line");
    assert!(!line.met, "{line:?}");
    let op = calibration_preconditions(Lang::En, &f, &NOT_ME);
    assert!(op.iter().any(|p| p.label == tr(Lang::En, T::PreLease)));
}

#[test]
fn guiding_needs_calibration_and_a_small_residual() {
    let mut f = frame();
    let pre = guiding_preconditions(Lang::En, &f, &ME, 10.0);
    assert!(!pre[0].met && !pre[1].met);
    assert!(pre[1].why.contains("not measured"));
    f.supervisor.calibration_valid = true;
    f.residual_at_rest_in_tool = Some(WireWrench {
        force_n: [3.0, 4.0, 0.0],
        torque_nm: [0.0; 3],
    });
    let pre = guiding_preconditions(Lang::En, &f, &ME, 10.0);
    assert!(pre.iter().all(|p| p.met), "{pre:?}");
    assert!(pre[1].why.contains("5.0"));
    f.residual_at_rest_in_tool = Some(WireWrench {
        force_n: [12.0, 0.0, 0.0],
        torque_nm: [0.0; 3],
    });
    assert!(!guiding_preconditions(Lang::En, &f, &ME, 10.0)[1].met);
    assert!(next_action(Lang::En, Card::Guiding, &frame(), &[], &ME).contains("HOLD TO GUIDE"));
}

#[test]
fn the_lease_line_says_who_holds_it() {
    let mut f = frame();
    let pre = calibration_preconditions(Lang::En, &f, &NOT_ME);
    assert!(!pre[0].met && pre[0].why.contains("Take control"));
    f.lease_holder = Some("alice".into());
    let pre = calibration_preconditions(Lang::ZhCn, &f, &NOT_ME);
    assert!(pre[0].why.contains("alice"));
    assert!(next_action(Lang::En, Card::Calibration, &f, &pre, &NOT_ME).contains("take control"));
}

#[test]
fn unload_waits_for_the_fastening_confirmation() {
    let mut f = frame();
    f.supervisor.calibration_valid = true;
    let pre = unload_preconditions(Lang::En, &f, &ME);
    assert!(!pre[0].met);
    assert!(next_action(Lang::En, Card::Unload, &f, &pre, &ME).contains("fasten"));
    f.fastened = true;
    let pre = unload_preconditions(Lang::En, &f, &ME);
    assert!(pre.iter().all(|p| p.met));
    f.mode = Mode::Unloading {
        phase: UnloadPhase::Complete,
    };
    assert!(next_action(Lang::En, Card::Unload, &f, &pre, &ME).contains("complete"));
}

#[test]
fn stale_links_are_faults() {
    let mut f = frame();
    assert!(faults(Lang::En, &f).is_empty());
    f.supervisor.sensor_fresh = false;
    let fl = faults(Lang::En, &f);
    assert_eq!(fl.len(), 1);
    assert!(fl[0].contains("sensor STALE"), "{fl:?}");
    f.mode = Mode::Fault {
        cause: Cause::new(
            "sensor_stale",
            "no sensor data for 12 ms",
            Default::default(),
        ),
    };
    assert_eq!(faults(Lang::En, &f)[0], "no sensor data for 12 ms");
    assert_eq!(mode_key(&f.mode), T::ModeFault);
}

#[test]
fn magnitudes_reject_non_finite() {
    let w = WireWrench {
        force_n: [f64::NAN, 0.0, 0.0],
        torque_nm: [0.0, 3.0, 4.0],
    };
    assert_eq!(force_magnitude(Some(&w)), None);
    assert_eq!(torque_magnitude(Some(&w)), Some(5.0));
    assert_eq!(force_magnitude(None), None);
}

#[test]
fn the_declared_loads_pick_the_stage_and_a_fixture_must_come_first() {
    assert_eq!(
        stage_for(&MountedLoads {
            fixture: None,
            payload: None
        }),
        Stage::Offset
    );
    assert_eq!(
        stage_for(&MountedLoads {
            fixture: Some(1),
            payload: None
        }),
        Stage::Fixture
    );
    assert_eq!(
        stage_for(&MountedLoads {
            fixture: None,
            payload: Some(2)
        }),
        Stage::Payload
    );
    let mut f = frame();
    f.mounted = MountedLoads {
        fixture: Some(1),
        payload: Some(2),
    };
    let pre = calibration_preconditions(Lang::En, &f, &ME);
    assert!(!pre.last().unwrap().met);
    f.mounted.fixture = None;
    assert_eq!(calibration_preconditions(Lang::En, &f, &ME).len(), 3);
}

#[test]
fn the_calibration_card_leads_from_the_bare_sensor_to_the_fixture() {
    let mut f = frame();
    f.lease_holder = Some("op".into());
    let pre = calibration_preconditions(Lang::En, &f, &ME);
    let next = next_action(Lang::En, Card::Calibration, &f, &pre, &ME);
    assert!(
        next.contains("take the part and the fixture off") && next.contains("stays still"),
        "{next}"
    );
    f.offset_calibration = Some(featherlift_protocol::telemetry::FitSummary {
        stage: Stage::Offset,
        r: 1.0,
        sigma_n: 0.0,
        sigma_nm: 0.0,
        mass_kg: 0.0,
        com_in_tool_mm: [0.0; 3],
        offset_in_sensor: featherlift_protocol::WireWrench {
            force_n: [0.0; 3],
            torque_nm: [0.0; 3],
        },
        valid: true,
        pose_count: 1,
    });
    let next = next_action(Lang::En, Card::Calibration, &f, &pre, &ME);
    assert!(next.contains("mount the fixture"), "{next}");
}

#[test]
fn a_requested_stop_and_a_sensor_fault_are_not_both_a_limit_tripped() {
    use featherlift_protocol::Params;
    let mut f = frame();
    f.mode = stopped("requested", "a protective stop was requested");
    assert_eq!(trip_label(&f), T::StopRequestedTrip);
    f.mode = stopped("sensor_overload", "sensor overload");
    assert_eq!(trip_label(&f), T::SensorFaultTrip);
    f.mode = stopped("force_limit", "external force");
    assert_eq!(trip_label(&f), T::LimitTripped);
    f.mode = Mode::Fault {
        cause: Cause::new(
            "sensor_link_lost",
            "the sensor link closed",
            Params::default(),
        ),
    };
    assert_eq!(trip_label(&f), T::SensorFaultTrip);
}

#[test]
fn an_overload_is_shown_as_the_overload_not_as_stale_data() {
    use featherlift_protocol::Params;
    let mut f = frame();
    f.supervisor.sensor_fresh = false;
    let params = Params {
        axis: Some("Fz".into()),
        value: Some(18_000.0),
        min: Some(-18_000.0),
        max: Some(18_000.0),
        unit: Some("N".into()),
        status: Some(0x8002_0000),
        bits: vec!["error summary".into()],
        ..Params::default()
    };
    f.mode = Mode::ProtectiveStop {
        cause: Cause::new("sensor_overload", "x", params),
    };
    let shown = faults(Lang::En, &f);
    assert!(shown.iter().all(|s| !s.contains("STALE")), "{shown:?}");
    assert!(
        shown[0].starts_with("sensor overload: Fz at 18000 N"),
        "{shown:?}"
    );
}
