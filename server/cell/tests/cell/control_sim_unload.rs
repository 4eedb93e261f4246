//! Gravity unload on the simulated cell (FT-4, paper §1): the 100 kg panel is guided down onto
//! the structure's locating pins along an insertion axis, fastened, and its weight is handed to
//! the structure along the ramp: paused, resumed, completed within 1 % of the weight, then
//! aborted back to full support.

use crate::control_support::{
    HOLDER, SimRig, calibrate, declare_inertia, declared, tool_origin_in_payload,
};
use featherlift_cell::control::{CellCommand, CellMode, GuidingSubMode, RefusalCode, UnloadPhase};
use featherlift_cell::sim::{FasteningConfig, HandAction};
use featherlift_core::STANDARD_GRAVITY_M_PER_S2;
use nalgebra::{Point3, Vector3};
use std::time::Duration;

/// The 100 kg panel calibrated, guided straight down onto the structure's locating pins (1.5 mm
/// of clearance on each: the simulated pins have no lead-in chamfer), fastened with the joint
/// `fastening` (the simulation's default without), and `ConfirmFastened` sent: ready to unload
/// (an unload before the fastening is refused on the way). Also returns its weight, N.
pub(crate) fn seated_and_fastened(seed: u64, fastening: Option<FasteningConfig>) -> (SimRig, f64) {
    let standoff_m = 0.6;
    let mut sim = SimRig::new(Some("cabin_panel_100kg.toml"), standoff_m, false, seed).config;
    let structure = sim.structure.as_mut().unwrap();
    // The insertion axis locks lateral motion, so any misalignment would load the pins.
    for pin in &mut structure.pins {
        pin.radius_m -= 1.5e-3;
    }
    if let Some(fastening) = fastening {
        structure.fastening = fastening;
    }
    let rig = SimRig::from_sim(sim, seed, crate::control_support::fast_settings);
    let mut rig = calibrate(rig);
    declare_inertia(&mut rig);
    let weight_n = rig.config.payload.as_ref().unwrap().load.mass_kg * STANDARD_GRAVITY_M_PER_S2;
    // Unload before fastening is refused.
    assert_eq!(rig.send(CellCommand::ConfirmFastened).map(|_| ()), Ok(()));
    assert_eq!(
        rig.send(CellCommand::StartGuiding {
            sub_mode: GuidingSubMode::Free,
            speed_scale: 1.0
        })
        .unwrap_err()
        .code,
        RefusalCode::WrongMode
    );
    rig.send(CellCommand::SetLoads {
        fixture: declared(&rig.config.fixture, 1),
        payload: declared(&rig.config.payload, 2),
    })
    .unwrap();
    assert_eq!(
        rig.send(CellCommand::StartUnload { duration_s: 8.0 })
            .unwrap_err()
            .code,
        RefusalCode::NotFastened
    );

    // Guide the panel straight down onto the pins (insertion along gravity, in tool axes).
    crate::control_support::start_insertion_down(&mut rig);
    let point = tool_origin_in_payload(&rig);
    let at = rig.sim.truth().base_from_payload.unwrap() * Point3::from(point);
    // First the long way down with a steady push (about 40 mm/s: the 140 kg coast about 2 cm
    // after the push fades) that fades out a few cm above the face...
    let contact_at = at - Vector3::z() * standoff_m;
    let push = HandAction::PushTowards {
        point_in_load_m: point,
        target_in_base_m: contact_at,
        force_n: 16.0,
        stop_within_m: 0.08,
    };
    rig.sim
        .set_hand(push, Some(Duration::from_secs(40)))
        .unwrap();
    let sim = rig.sim.clone();
    rig.run_enabled(HOLDER, 5_000, |s| {
        let z = sim.truth().base_from_payload.unwrap().translation.z;
        (s.commanded_twist_in_base.is_zero() && z < at.z - 0.4)
            || matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    // ...then a gentle push just above the dead band until the pins are in their holes; let go
    // before the face (the fastening then holds the part where the pins located it).
    let gentle = HandAction::Wrench {
        point_in_load_m: point,
        force_in_base_n: -Vector3::z() * 11.8,
        torque_in_base_n_m: Vector3::zeros(),
    };
    rig.sim
        .set_hand(gentle, Some(Duration::from_secs(40)))
        .unwrap();
    let cycles = rig.run_enabled(HOLDER, 8_000, |s| {
        sim.truth().pins_engaged || matches!(s.mode, CellMode::ProtectiveStop { .. })
    });
    rig.sim.let_go();
    rig.run_enabled(HOLDER, 500, |s| s.commanded_twist_in_base.is_zero());
    let s = rig.snapshot();
    assert!(
        rig.sim.truth().pins_engaged,
        "pins not engaged after {cycles} cycles: {:?}",
        s.mode
    );
    assert!(
        matches!(s.mode, CellMode::HandGuiding { .. }),
        "{:?}",
        s.mode
    );
    rig.sim.let_go();
    rig.send(CellCommand::StopGuiding).unwrap();
    rig.sim.fasten().unwrap();
    rig.run(10);
    rig.send(CellCommand::ConfirmFastened).unwrap();

    (rig, weight_n)
}

#[test]
fn the_panel_is_seated_fastened_and_its_weight_handed_to_the_structure() {
    let (mut rig, weight_n) = seated_and_fastened(21, None);
    // Ramp down; pause half way.
    rig.send(CellCommand::AcquireEnable { holder_id: HOLDER })
        .unwrap();
    rig.send(CellCommand::StartUnload { duration_s: 8.0 })
        .unwrap();
    rig.run_enabled(HOLDER, 4_000, |s| {
        s.unload
            .is_some_and(|u| u.target_support_n < 0.5 * u.weight_n)
    });
    rig.send(CellCommand::PauseUnload).unwrap();
    // The ramp's clock comes to rest within a second (250 cycles), then the target holds.
    let pausing = rig.snapshot().unload.unwrap().target_support_n;
    rig.run_enabled(HOLDER, 255, |_| false);
    let frozen = rig.snapshot().unload.unwrap().target_support_n;
    assert!(
        frozen < pausing && pausing - frozen < 0.2 * weight_n,
        "the target went from {pausing} N to {frozen} N while the ramp came to rest"
    );
    rig.run_enabled(HOLDER, 250, |_| false);
    let paused = rig.snapshot().unload.unwrap();
    assert_eq!(paused.target_support_n, frozen);
    assert!(
        (paused.measured_support_n.unwrap() - frozen).abs() < 0.05 * weight_n,
        "{paused:?}"
    );
    rig.send(CellCommand::ResumeUnload).unwrap();
    let cycles = rig.run_enabled(HOLDER, 6_000, |s| {
        matches!(
            s.mode,
            CellMode::Unloading {
                phase: UnloadPhase::Complete
            } | CellMode::ProtectiveStop { .. }
        )
    });
    let s = rig.snapshot();
    assert_eq!(
        s.mode,
        CellMode::Unloading {
            phase: UnloadPhase::Complete
        },
        "after {cycles} cycles, {:?}",
        s.last_stop
    );
    let t = rig.sim.truth();
    assert!(s.unload.unwrap().measured_support_n.unwrap().abs() <= 0.01 * weight_n);
    assert!(
        (t.weight_carried_by_structure_n - weight_n).abs() <= 0.01 * weight_n,
        "structure carries {} N of {weight_n} N (arm {} N)",
        t.weight_carried_by_structure_n,
        t.weight_carried_by_arm_n
    );

    // Abort from complete: back to full support, then Idle.
    rig.send(CellCommand::AbortUnload).unwrap();
    let cycles = rig.run_enabled(HOLDER, 6_000, |s| {
        matches!(s.mode, CellMode::Idle | CellMode::ProtectiveStop { .. })
    });
    assert_eq!(
        rig.snapshot().mode,
        CellMode::Idle,
        "after {cycles} cycles, {:?}",
        rig.snapshot().last_stop
    );
    let t = rig.sim.truth();
    assert!(
        t.weight_carried_by_structure_n.abs() <= 0.02 * weight_n,
        "structure still carries {} N",
        t.weight_carried_by_structure_n
    );
}
