//! What the panels say about the cell, derived from one telemetry frame: the mode's label, the
//! faults, the stop cause, and each guided step's preconditions (met or not, and why) and next
//! action.
//!
//! Pure functions of a [`TelemetryFrame`] and of who is signed in, so every rule a technician
//! reads on screen is unit-tested natively. The server enforces the same conditions; these only
//! explain them before the operator tries.

use crate::format::{Unit, quantity};
use crate::i18n::{Lang, T, tr, tr_args};
use featherlift_protocol::WireWrench;
use featherlift_protocol::calibration::Stage;
use featherlift_protocol::loads::MountedLoads;
use featherlift_protocol::telemetry::{Cause, Mode, TelemetryFrame, UnloadPhase};

/// One precondition line of a card.
#[derive(Debug, Clone, PartialEq)]
pub struct Precondition {
    /// What must hold.
    pub label: String,
    /// Whether it holds now.
    pub met: bool,
    /// Why not (or a detail when met); may be empty.
    pub why: String,
}

/// The label key of a mode.
pub fn mode_key(mode: &Mode) -> T {
    match mode {
        Mode::Disconnected => T::ModeDisconnected,
        Mode::Idle => T::ModeIdle,
        Mode::Calibrating { .. } => T::ModeCalibrating,
        Mode::Verifying => T::ModeVerifying,
        Mode::HandGuiding { .. } => T::ModeHandGuiding,
        Mode::Unloading { .. } => T::ModeUnloading,
        Mode::ProtectiveStop { .. } => T::ModeProtectiveStop,
        Mode::Fault { .. } => T::ModeFault,
    }
}

/// The latched stop or fault, if one is latched now.
pub fn latched_cause(frame: &TelemetryFrame) -> Option<&Cause> {
    match &frame.mode {
        Mode::ProtectiveStop { cause } | Mode::Fault { cause } => Some(cause),
        _ => None,
    }
}

/// The latched stop or fault in `lang`, else the last stop's (kept after a reset, for the
/// trip history; the status bar shows only a latched one).
pub fn stop_cause(lang: Lang, frame: &TelemetryFrame) -> Option<String> {
    latched_cause(frame)
        .or(frame.last_stop.as_ref())
        .map(|c| crate::causes::text(lang, c))
}

/// The banner over a latched stop's cause: a requested stop, a sensor fault, a limit tripped
/// or another stop; a fault as a fault.
pub fn trip_label(frame: &TelemetryFrame) -> T {
    let Some(cause) = latched_cause(frame) else {
        return T::StopTrip;
    };
    if matches!(frame.mode, Mode::Fault { .. }) {
        return if cause.code.starts_with("sensor_") {
            T::SensorFaultTrip
        } else {
            T::FaultTrip
        };
    }
    match cause.code.as_str() {
        "requested" => T::StopRequestedTrip,
        "force_limit"
        | "torque_limit"
        | "contact_limit"
        | "calibration_collision"
        | "unload_deviation" => T::LimitTripped,
        c if c.starts_with("sensor_") => T::SensorFaultTrip,
        _ => T::StopTrip,
    }
}

/// A latched stop caused by the sensor itself (its status, an overload, a restart, a loss).
fn sensor_stop(frame: &TelemetryFrame) -> Option<&Cause> {
    latched_cause(frame).filter(|c| c.code.starts_with("sensor_") && c.code != "sensor_stale")
}

/// True when a stop or fault is latched.
pub fn latched(frame: &TelemetryFrame) -> bool {
    matches!(frame.mode, Mode::ProtectiveStop { .. } | Mode::Fault { .. })
}

/// The active faults, most important first.
pub fn faults(lang: Lang, frame: &TelemetryFrame) -> Vec<String> {
    let mut out = Vec::new();
    if let Mode::Fault { cause } = &frame.mode {
        out.push(crate::causes::text(lang, cause));
    }
    let s = &frame.supervisor;
    if let Some(cause) = sensor_stop(frame) {
        // The sensor's own report says why its data is not healthy; "stale" would mislead.
        out.push(crate::causes::text(lang, cause));
        if !s.robot_fresh {
            out.push(links_why(lang, frame));
        }
    } else if !s.robot_fresh || !s.sensor_fresh {
        out.push(links_why(lang, frame));
    }
    if s.drift_warning {
        out.push(tr(lang, T::PreResidual).to_string());
    }
    out
}

fn links_why(lang: Lang, frame: &TelemetryFrame) -> String {
    let word = |ok: bool| tr(lang, if ok { T::Fresh } else { T::Stale });
    tr_args(
        lang,
        T::PreLinksWhy,
        &[
            word(frame.supervisor.robot_fresh),
            word(frame.supervisor.sensor_fresh),
        ],
    )
}

/// |F| of a wrench, N, if every number is finite.
pub fn force_magnitude(w: Option<&WireWrench>) -> Option<f64> {
    let w = w?;
    let n = w.force_n.iter().map(|c| c * c).sum::<f64>().sqrt();
    n.is_finite().then_some(n)
}

/// |M| of a wrench, N·m, if every number is finite.
pub fn torque_magnitude(w: Option<&WireWrench>) -> Option<f64> {
    let w = w?;
    let n = w.torque_nm.iter().map(|c| c * c).sum::<f64>().sqrt();
    n.is_finite().then_some(n)
}

/// Who is signed in here, as far as the preconditions care.
#[derive(Debug, Clone, PartialEq)]
pub struct Me<'a> {
    /// The user name.
    pub username: &'a str,
    /// True when the signed-in user holds the lease.
    pub holds_lease: bool,
    /// A supervisor: watches, never holds control (sees who operates instead).
    pub observer: bool,
}

fn lease_pre(lang: Lang, frame: &TelemetryFrame, me: &Me<'_>) -> Precondition {
    if me.observer {
        return Precondition {
            label: tr(lang, T::PreLeaseHolder).to_string(),
            met: frame.lease_holder.is_some(),
            why: match &frame.lease_holder {
                Some(who) => tr_args(lang, T::PreLeaseHolderWho, &[who]),
                None => tr(lang, T::PreLeaseHolderNobody).to_string(),
            },
        };
    }
    let why = match (&frame.lease_holder, me.holds_lease) {
        (_, true) => String::new(),
        (Some(other), false) => tr_args(lang, T::PreLeaseOther, &[other]),
        (None, false) => tr(lang, T::PreLeaseNobody).to_string(),
    };
    Precondition {
        label: tr(lang, T::PreLease).to_string(),
        met: me.holds_lease,
        why,
    }
}

fn latch_pre(lang: Lang, frame: &TelemetryFrame) -> Precondition {
    Precondition {
        label: tr(lang, T::PreNoLatch).to_string(),
        met: !latched(frame),
        why: if latched(frame) {
            stop_cause(lang, frame).unwrap_or_default()
        } else {
            String::new()
        },
    }
}

fn links_pre(lang: Lang, frame: &TelemetryFrame) -> Precondition {
    let met = frame.supervisor.robot_fresh && frame.supervisor.sensor_fresh;
    Precondition {
        label: tr(lang, T::PreLinks).to_string(),
        met,
        why: if met {
            String::new()
        } else {
            links_why(lang, frame)
        },
    }
}

/// The stage the declared loads call for: nothing → offset, the fixture alone → fixture, a
/// part (with or without the fixture) → payload.
pub fn stage_for(mounted: &MountedLoads) -> Stage {
    match (mounted.fixture, mounted.payload) {
        (_, Some(_)) => Stage::Payload,
        (Some(_), None) => Stage::Fixture,
        (None, None) => Stage::Offset,
    }
}

/// Calibration: lease, no latch, fresh links, and for a part on a fixture an accepted fixture fit.
pub fn calibration_preconditions(
    lang: Lang,
    frame: &TelemetryFrame,
    me: &Me<'_>,
) -> Vec<Precondition> {
    let mut pre = vec![
        lease_pre(lang, frame, me),
        latch_pre(lang, frame),
        links_pre(lang, frame),
    ];
    let m = &frame.mounted;
    if m.fixture.is_some() && m.payload.is_some() {
        let met = frame.fixture_calibration.as_ref().is_some_and(|f| f.valid);
        pre.push(Precondition {
            label: tr(lang, T::PreFixtureFirst).to_string(),
            met,
            why: if met {
                String::new()
            } else {
                tr(lang, T::PreFixtureFirstWhy).to_string()
            },
        });
    }
    pre
}

/// Hand guiding: calibration valid for the mounted loads, residual at rest below Fmin, lease,
/// no latch, fresh links.
pub fn guiding_preconditions(
    lang: Lang,
    frame: &TelemetryFrame,
    me: &Me<'_>,
    fmin_n: f64,
) -> Vec<Precondition> {
    let cal = frame.supervisor.calibration_valid;
    let residual = force_magnitude(frame.residual_at_rest_in_tool.as_ref());
    let residual_pre = match residual {
        Some(r) => Precondition {
            label: tr(lang, T::PreResidual).to_string(),
            met: r < fmin_n,
            why: tr_args(
                lang,
                T::PreResidualWhy,
                &[
                    &quantity(Some(r), Unit::N),
                    &quantity(Some(fmin_n), Unit::N),
                ],
            ),
        },
        None => Precondition {
            label: tr(lang, T::PreResidual).to_string(),
            met: false,
            why: tr(lang, T::PreResidualUnknown).to_string(),
        },
    };
    vec![
        Precondition {
            label: tr(lang, T::PreCalValid).to_string(),
            met: cal,
            why: if cal {
                String::new()
            } else {
                tr(lang, T::PreCalValidWhy).to_string()
            },
        },
        residual_pre,
        lease_pre(lang, frame, me),
        latch_pre(lang, frame),
        links_pre(lang, frame),
    ]
}

/// Gravity unload: fastened (confirmed), payload calibrated, not guiding, lease, no latch.
pub fn unload_preconditions(lang: Lang, frame: &TelemetryFrame, me: &Me<'_>) -> Vec<Precondition> {
    let busy = matches!(
        frame.mode,
        Mode::HandGuiding { .. } | Mode::Calibrating { .. } | Mode::Verifying
    );
    vec![
        Precondition {
            label: tr(lang, T::PreFastened).to_string(),
            met: frame.fastened,
            why: if frame.fastened {
                String::new()
            } else {
                tr(lang, T::PreFastenedWhy).to_string()
            },
        },
        Precondition {
            label: tr(lang, T::PrePayloadCal).to_string(),
            met: frame.supervisor.calibration_valid,
            why: if frame.supervisor.calibration_valid {
                String::new()
            } else {
                tr(lang, T::PreCalValidWhy).to_string()
            },
        },
        Precondition {
            label: tr(lang, T::PreNotGuiding).to_string(),
            met: !busy,
            why: if matches!(frame.mode, Mode::HandGuiding { .. }) {
                tr(lang, T::PreNotGuidingWhy).to_string()
            } else {
                String::new()
            },
        },
        lease_pre(lang, frame, me),
        latch_pre(lang, frame),
    ]
}

/// The next action of a card: the first unmet precondition decides, then the step's own state.
pub fn next_action(
    lang: Lang,
    card: Card,
    frame: &TelemetryFrame,
    pre: &[Precondition],
    me: &Me<'_>,
) -> String {
    let key = if latched(frame) {
        T::NextResolveStop
    } else if !me.holds_lease {
        T::NextTakeLease
    } else if pre.iter().any(|p| !p.met) {
        match card {
            Card::Unload if !frame.fastened => T::NextFasten,
            _ => T::NextCalFix,
        }
    } else {
        match (card, &frame.mode) {
            (Card::Calibration, _) if frame.pending_calibration.is_some() => T::NextDecide,
            (Card::Calibration, Mode::Verifying) => T::NextVerify,
            (Card::Calibration, _) if frame.supervisor.calibration_valid => T::NextCalDone,
            (Card::Calibration, _)
                if frame.mounted.payload.is_none()
                    && frame.mounted.fixture.is_some()
                    && frame.fixture_calibration.as_ref().is_some_and(|f| f.valid) =>
            {
                T::NextMountPart
            }
            (Card::Calibration, _)
                if stage_for(&frame.mounted) == Stage::Offset
                    && frame.offset_calibration.as_ref().is_some_and(|f| f.valid) =>
            {
                T::NextMountFixture
            }
            (Card::Calibration, _) if stage_for(&frame.mounted) == Stage::Offset => {
                T::NextRemoveFixture
            }
            (Card::Calibration, _) => T::NextRunStage,
            (Card::Guiding, _) => T::NextGuide,
            (
                Card::Unload,
                Mode::Unloading {
                    phase: UnloadPhase::Complete,
                },
            ) => T::NextUnloadDone,
            (Card::Unload, Mode::Unloading { .. }) => T::NextUnloadRunning,
            (Card::Unload, _) => T::NextStartUnload,
        }
    };
    tr_args(lang, T::NextAction, &[tr(lang, key)])
}

/// The guided-step cards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Card {
    /// Step 1.
    Calibration,
    /// Step 2.
    Guiding,
    /// Step 3.
    Unload,
}

#[cfg(test)]
#[path = "view_tests.rs"]
mod tests;
