//! Model-based property test of the safety supervisor (TST-4, HG-2, HG-3, HG-7, RT-3, RT-4, FT-3).
//!
//! Random sequences of events (enabling acquire / heartbeat / release from two holders,
//! protective stop and reset requests, a calibration start, RSI gaps and timeouts, fresh, late,
//! missing, unhealthy and non-finite sensor samples) drive the real cell loop on a scripted robot
//! that follows every joint target. A reference model, written independently from the rules
//! (200 ms enabling, 2 cycles / 20 ms freshness, latches), predicts every answer and the latch.
//! Invariants checked after every cycle:
//! - the arm moves only when every condition of the model holds, and moves when they all do,
//!   except for a controlled stop (HG-6 category 1): when a condition is lost while the arm
//!   moves (the enabling, fresh robot data: a gap beyond 2 cycles, or fresh sensor data), it may go on moving only as a stop: each channel's (TCP speed,
//!   rotation rate) speed rises at most by what the acceleration under way adds while it ramps
//!   out at the jerk limit (`a0²/2j` within `a0/j`), then never rises, and the arm is at rest
//!   within `a0/j + (v + a0²/2j)/a + a/j` plus a few cycles; a new press of the enabling during
//!   the stop does not end it; a latch (a requested stop, a robot gap past 20 ms, an unhealthy or
//!   expired sample) holds at once;
//!   after the stop, no motion until every condition holds again, and then from rest;
//! - the cell shows a protective stop exactly when the model has latched one: latches clear only
//!   through an accepted reset, never by themselves;
//! - each command is accepted or refused exactly as the model says;
//! - every emitted step respects the TCP speed and acceleration limits.

use crate::control_support::ScriptedRig;
use featherlift_cell::control::{
    CalibrationStage, CellCommand, CellMode, CellSnapshot, DeclaredLoad,
};
use featherlift_cell::driver::RobotCommand;
use featherlift_core::{JointPositions, Kinematics, Wrench};
use nalgebra::Vector3;
use proptest::prelude::*;

const START: JointPositions = [0.0, -1.3963, 1.7453, 0.0, 1.2217, 0.0];
const MS: u64 = 1_000_000;

#[derive(Debug, Clone, Copy)]
enum Cmd {
    Nothing,
    Acquire(u64),
    Heartbeat(u64),
    Release(u64),
    Stop,
    Reset,
    StartCalibration,
}

#[derive(Debug, Clone, Copy)]
enum RobotEvent {
    Normal,
    Skip(u32),
    Timeout,
}

#[derive(Debug, Clone, Copy)]
enum SensorEvent {
    Fresh,
    Nothing,
    Old(u64),
    Status(u32),
    NotFinite,
}

fn cmd() -> impl Strategy<Value = Cmd> {
    prop_oneof![
        60 => Just(Cmd::Nothing),
        2 => (1u64..=2).prop_map(Cmd::Heartbeat),
        6 => (1u64..=2).prop_map(Cmd::Acquire),
        1 => (1u64..=2).prop_map(Cmd::Release),
        1 => Just(Cmd::Stop),
        6 => Just(Cmd::Reset),
        6 => Just(Cmd::StartCalibration),
    ]
}

fn robot_event() -> impl Strategy<Value = RobotEvent> {
    prop_oneof![80 => Just(RobotEvent::Normal), 2 => (1u32..8).prop_map(RobotEvent::Skip), 1 => Just(RobotEvent::Timeout)]
}

fn sensor_event() -> impl Strategy<Value = SensorEvent> {
    prop_oneof![
        120 => Just(SensorEvent::Fresh),
        4 => Just(SensorEvent::Nothing),
        2 => (0u64..30).prop_map(SensorEvent::Old),
        1 => prop_oneof![Just(0x8002_0000u32), Just(0x8001_0000), Just(0x0000_4000), Just(1)].prop_map(SensorEvent::Status),
        1 => Just(SensorEvent::NotFinite),
    ]
}

/// The reference model: what the rules say, nothing of the implementation.
#[derive(Debug, Default)]
struct Model {
    now_ns: u64,
    enabling: Option<(u64, u64)>,
    latched: bool,
    active: bool,
    newest_sample_ns: Option<u64>,
    sensor_fresh_prev: bool,
    last_state_ns: u64,
}

impl Model {
    fn expire(&mut self) {
        if let Some((_, last)) = self.enabling
            && self.now_ns - last > 200 * MS
        {
            self.enabling = None;
        }
    }
    fn enabled(&self) -> bool {
        self.enabling
            .is_some_and(|(_, last)| self.now_ns - last <= 200 * MS)
    }
    fn sensor_fresh(&self) -> bool {
        self.newest_sample_ns
            .is_some_and(|t| self.now_ns.saturating_sub(t) <= 8 * MS + MS / 2)
    }
    fn sensor_expired(&self) -> bool {
        self.newest_sample_ns
            .is_none_or(|t| self.now_ns.saturating_sub(t) > 20 * MS)
    }
    fn latch(&mut self) {
        self.latched = true;
        self.active = false;
        self.enabling = None;
    }
    /// Whether `cmd` must be accepted now; updates the model as the rule says.
    /// Whether `cmd` must be accepted now; updates the model as the rule says.
    fn command(&mut self, cmd: Cmd, robot_fresh_now: bool) -> Option<bool> {
        self.expire();
        let accepted = match cmd {
            Cmd::Nothing => return None,
            Cmd::Acquire(h) => {
                let ok = !self.latched && self.enabling.is_none_or(|(holder, _)| holder == h);
                if ok {
                    self.enabling = Some((h, self.now_ns));
                }
                ok
            }
            Cmd::Heartbeat(h) => match self.enabling {
                Some((holder, _)) if holder == h => {
                    self.enabling = Some((h, self.now_ns));
                    true
                }
                _ => false,
            },
            Cmd::Release(h) => {
                let ok = self.enabling.is_some_and(|(holder, _)| holder == h);
                if ok {
                    self.enabling = None;
                }
                ok
            }
            Cmd::Stop => {
                self.latch();
                true
            }
            Cmd::Reset => {
                let ok = self.latched && robot_fresh_now && self.sensor_fresh_prev;
                if ok {
                    self.latched = false;
                }
                ok
            }
            Cmd::StartCalibration => {
                let ok = !self.latched && !self.active && robot_fresh_now && self.sensor_fresh_prev;
                if ok {
                    self.active = true;
                }
                ok
            }
        };
        Some(accepted)
    }
}

fn to_command(cmd: Cmd, poses: &[JointPositions]) -> Option<CellCommand> {
    Some(match cmd {
        Cmd::Nothing => return None,
        Cmd::Acquire(holder_id) => CellCommand::AcquireEnable { holder_id },
        Cmd::Heartbeat(holder_id) => CellCommand::EnablingHeartbeat { holder_id },
        Cmd::Release(holder_id) => CellCommand::ReleaseEnable { holder_id },
        Cmd::Stop => CellCommand::ProtectiveStop,
        Cmd::Reset => CellCommand::ResetStop,
        Cmd::StartCalibration => CellCommand::StartCalibration {
            stage: CalibrationStage::Fixture,
            poses: poses.to_vec(),
        },
    })
}

fn latched(s: &CellSnapshot) -> bool {
    matches!(
        s.mode,
        CellMode::ProtectiveStop { .. } | CellMode::Fault { .. }
    )
}

const CYCLE_S: f64 = 0.004;

/// One channel (TCP speed or rotation rate) of a controlled stop as the model sees it.
#[derive(Debug, Clone, Copy)]
struct StopChannel {
    /// Speed when the stop began and the most it may reach while the acceleration ramps out.
    start: f64,
    ceiling: f64,
    /// Cycles after which the speed never rises again.
    ramp_out_cycles: u32,
    bound_cycles: u32,
    previous: f64,
}

impl StopChannel {
    /// From the last two steps' velocities (m/s or rad/s) and the channel's limits.
    fn new(velocity: Vector3<f64>, before: Option<Vector3<f64>>, accel: f64, jerk: f64) -> Self {
        let speed = velocity.norm();
        let a0 = match before {
            Some(b) if speed > 0.0 => ((velocity - b).dot(&velocity) / speed / CYCLE_S).max(0.0),
            // Unknown: the most the limiter can have.
            _ => accel,
        };
        let rise = a0 * a0 / (2.0 * jerk);
        let bound_s = a0 / jerk + (speed + rise) / accel + accel / jerk;
        StopChannel {
            start: speed,
            ceiling: speed + rise + 1e-7,
            ramp_out_cycles: (a0 / jerk / CYCLE_S).ceil() as u32 + 1,
            bound_cycles: (bound_s / CYCLE_S).ceil() as u32 + 4,
            previous: speed,
        }
    }

    /// Checks the speed of the stop's `cycle`-th step.
    fn check(&mut self, speed: f64, cycle: u32, what: &str) -> Result<(), TestCaseError> {
        prop_assert!(
            speed <= self.ceiling,
            "stop cycle {}: {} {} above {} (from {})",
            cycle,
            what,
            speed,
            self.ceiling,
            self.start
        );
        prop_assert!(
            cycle <= self.ramp_out_cycles || speed <= self.previous + 1e-7,
            "stop cycle {}: {} rose from {} to {}",
            cycle,
            what,
            self.previous,
            speed
        );
        prop_assert!(
            cycle <= self.bound_cycles || speed <= 1e-7,
            "stop cycle {}: {} still {} past the bound of {} cycles",
            cycle,
            what,
            speed,
            self.bound_cycles
        );
        self.previous = speed;
        Ok(())
    }
}

/// A controlled stop in progress in the model.
#[derive(Debug, Clone, Copy)]
struct ModelStop {
    cycles: u32,
    linear: StopChannel,
    angular: StopChannel,
}

/// The TCP velocity (m/s) and rotation rate (rad/s) of one step between joint targets.
fn step_velocity(
    model: &featherlift_core::kinematics::RobotModel,
    from: &JointPositions,
    to: &JointPositions,
) -> (Vector3<f64>, Vector3<f64>) {
    let (a, b) = (model.base_from_flange(from), model.base_from_flange(to));
    let linear = (b.translation.vector - a.translation.vector) / CYCLE_S;
    let angular = (b.rotation * a.rotation.inverse()).scaled_axis() / CYCLE_S;
    (linear, angular)
}

/// What a sequence exercised.
#[derive(Debug, Default)]
struct Coverage {
    stops: u32,
    stop_cycles: u32,
    /// Stop cycles with the enabling held again (a new press during the stop).
    re_pressed_cycles: u32,
}

impl Coverage {
    fn check(&self) -> Result<(), TestCaseError> {
        prop_assert!(self.re_pressed_cycles <= self.stop_cycles);
        Ok(())
    }
}

/// Runs one sequence; holder 1 sends a heartbeat every `beat_every` steps (the operator's
/// hold-to-run, at a period around the 200 ms limit) instead of that step's command.
fn run_sequence(
    beat_every: usize,
    steps: &[(Cmd, RobotEvent, SensorEvent)],
) -> Result<Coverage, TestCaseError> {
    let mut coverage = Coverage::default();
    let mut rig = ScriptedRig::new(START, |_| {});
    let poses = [
        [0.6, -1.2, 1.6, 0.7, 0.9, 0.8],
        [-0.6, -1.5, 1.9, -0.7, 1.4, -0.8],
        [0.3, -1.3, 1.7, 0.5, 1.0, 1.2],
    ];
    let handle = rig.handle.clone();
    let reading = Wrench::new(Vector3::new(3.0, -2.0, -250.0), Vector3::new(1.0, 0.5, 0.0));
    let mut model = Model::default();
    // Warm-up: connected, fresh data, the fixture declared.
    for i in 0..3 {
        let now = rig.next_state_ns();
        rig.sensor.lock().unwrap().push(now, 0, reading, 0);
        let pending = (i == 0).then(|| {
            handle
                .submit(CellCommand::SetLoads {
                    fixture: Some(DeclaredLoad {
                        id: 1,
                        mass_kg: 18.0,
                    }),
                    payload: None,
                })
                .unwrap()
        });
        rig.cell.cycle();
        model.now_ns = now;
        model.last_state_ns = now;
        model.newest_sample_ns = Some(now);
        model.sensor_fresh_prev = true;
        if let Some(p) = pending {
            prop_assert!(p.try_answer().unwrap().is_ok());
        }
    }
    let mut last_target = match rig.robot.lock().unwrap().last_command {
        Some(RobotCommand::JointTarget(q)) => q,
        other => return Err(TestCaseError::fail(format!("warm-up command {other:?}"))),
    };
    // The last two steps' (TCP velocity, rotation rate); None: no motion in that cycle.
    let mut last_velocity: Option<(Vector3<f64>, Vector3<f64>)> = None;
    let mut before_velocity: Option<(Vector3<f64>, Vector3<f64>)> = None;
    let mut stop: Option<ModelStop> = None;
    let limits = featherlift_core::Thresholds::default();
    let auto = featherlift_cell::control::SupervisionLimits::default().automatic_speed_scale;
    for (index, &(c, robot, sensor)) in steps.iter().enumerate() {
        let c = if index % beat_every == 0 {
            Cmd::Heartbeat(1)
        } else {
            c
        };
        let pending = to_command(c, &poses).map(|command| handle.submit(command).unwrap());
        let state_ns = rig.next_state_ns()
            + match robot {
                RobotEvent::Skip(k) => u64::from(k) * 4 * MS,
                _ => 0,
            };
        {
            let mut r = rig.robot.lock().unwrap();
            match robot {
                RobotEvent::Normal => {}
                RobotEvent::Skip(k) => r.skip_cycles = k,
                RobotEvent::Timeout => r.time_out = true,
            }
        }
        if let RobotEvent::Timeout = robot {
            rig.cell.cycle();
            model.now_ns += 8 * MS;
            if model.active && model.now_ns - model.last_state_ns > 20 * MS {
                model.latch();
            }
            let expected = model.command(c, false);
            if let (Some(expected), Some(p)) = (expected, pending) {
                let got = p.try_answer().expect("answered in the same cycle");
                prop_assert_eq!(
                    got.is_ok(),
                    expected,
                    "step {}: {:?} answered {:?}",
                    index,
                    c,
                    got
                );
            }
            prop_assert_eq!(
                latched(&handle.snapshot()),
                model.latched,
                "step {} (timeout)",
                index
            );
            // No state, no command: a stop under way goes on at the next state.
            continue;
        }
        let gap_ns = state_ns - model.last_state_ns;
        model.now_ns = state_ns;
        model.last_state_ns = state_ns;
        let robot_fresh = gap_ns <= 8 * MS + MS / 2;
        let mut unhealthy = false;
        {
            let mut s = rig.sensor.lock().unwrap();
            match sensor {
                SensorEvent::Fresh => {
                    s.push(state_ns, 0, reading, 0);
                    model.newest_sample_ns = Some(state_ns);
                }
                SensorEvent::Nothing => {}
                SensorEvent::Old(ms) => {
                    s.push(state_ns, ms * MS, reading, 0);
                    model.newest_sample_ns = Some(state_ns - ms * MS);
                }
                SensorEvent::Status(status) => {
                    s.push(state_ns, 0, reading, status);
                    unhealthy = true;
                }
                SensorEvent::NotFinite => {
                    s.push(
                        state_ns,
                        0,
                        Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()),
                        0,
                    );
                    unhealthy = true;
                }
            }
        }
        rig.cell.cycle();
        // Commands are answered after the samples are read, before the cycle's checks.
        let expected = model.command(c, robot_fresh);
        model.expire();
        if unhealthy {
            model.latch();
        }
        if model.active && gap_ns > 20 * MS {
            model.latch();
        }
        if model.active && model.sensor_expired() {
            model.latch();
        }
        model.sensor_fresh_prev = model.sensor_fresh();
        if let (Some(expected), Some(p)) = (expected, pending) {
            let got = p.try_answer().expect("answered in the same cycle");
            prop_assert_eq!(
                got.is_ok(),
                expected,
                "step {}: {:?} answered {:?}",
                index,
                c,
                got
            );
        }
        let snapshot = handle.snapshot();
        prop_assert_eq!(
            latched(&snapshot),
            model.latched,
            "step {}: mode {:?}",
            index,
            snapshot.mode
        );
        let target = match rig.robot.lock().unwrap().last_command {
            Some(RobotCommand::JointTarget(q)) => q,
            other => {
                return Err(TestCaseError::fail(format!(
                    "step {index}: command {other:?}"
                )));
            }
        };
        let moved = target != last_target;
        let others_hold = robot_fresh && model.sensor_fresh() && !model.latched && model.active;
        let all_hold = model.enabled() && others_hold;
        // A controlled stop begins when a condition is lost while moving and nothing is latched.
        if stop.is_none()
            && !all_hold
            && !model.latched
            && let Some((linear, angular)) = last_velocity
        {
            let before = |k: usize| before_velocity.map(|b| if k == 0 { b.0 } else { b.1 });
            coverage.stops += 1;
            stop = Some(ModelStop {
                cycles: 0,
                linear: StopChannel::new(
                    linear,
                    before(0),
                    limits.linear_accel_max_m_per_s2,
                    limits.linear_jerk_max_m_per_s3,
                ),
                angular: StopChannel::new(
                    angular,
                    before(1),
                    limits.angular_accel_max_rad_per_s2,
                    limits.angular_jerk_max_rad_per_s3,
                ),
            });
        }
        let (linear, angular) = step_velocity(&rig.model, &last_target, &target);
        match stop.as_mut() {
            // The stop goes on to rest, stale data included; a new press does not end it.
            Some(st) if !model.latched && moved => {
                st.cycles += 1;
                coverage.stop_cycles += 1;
                coverage.re_pressed_cycles += u32::from(model.enabled());
                st.linear.check(linear.norm(), st.cycles, "TCP speed")?;
                st.angular
                    .check(angular.norm(), st.cycles, "rotation rate")?;
            }
            // At rest, a refused braking step or a latch: the stop is over.
            Some(_) => {
                prop_assert!(
                    !moved,
                    "step {}: moved after a latch during a stop: {:?}",
                    index,
                    model
                );
                stop = None;
            }
            None => {
                prop_assert_eq!(
                    moved,
                    all_hold,
                    "step {}: moved {} but conditions {:?} fresh robot {}",
                    index,
                    moved,
                    model,
                    robot_fresh
                );
                if moved && last_velocity.is_none() {
                    prop_assert!(
                        linear.norm() <= limits.linear_accel_max_m_per_s2 * CYCLE_S + 1e-6,
                        "step {}: started at {} m/s, not from rest",
                        index,
                        linear.norm()
                    );
                }
            }
        }
        if moved {
            let v = linear;
            // The TCP is the flange here. Hard limit: the configured speed; automatic motion stays
            // at its reduced speed (the limiter may overshoot its target by well under 2 %).
            prop_assert!(
                v.norm() <= limits.linear_speed_max_m_per_s + 1e-6,
                "speed {}",
                v.norm()
            );
            prop_assert!(
                v.norm() <= limits.linear_speed_max_m_per_s * auto * 1.02,
                "automatic speed {}",
                v.norm()
            );
            if let Some((prev, _)) = last_velocity {
                let dv = (v - prev).norm();
                prop_assert!(
                    dv <= limits.linear_accel_max_m_per_s2 * CYCLE_S + 1e-6,
                    "step {}: accel {}",
                    index,
                    dv / CYCLE_S
                );
            }
            before_velocity = last_velocity;
            last_velocity = Some((linear, angular));
        } else {
            before_velocity = None;
            last_velocity = None;
            // A stop ends at rest (or on a refused step): any motion after it starts anew.
            stop = None;
        }
        last_target = target;
    }
    Ok(coverage)
}

/// A calibration move under the enabling: the heartbeats stop (a lapse mid-acceleration), the
/// operator presses again during the stop, the motion resumes after it, then the enabling is
/// released mid-motion.
#[test]
fn a_lapse_and_a_release_mid_motion_are_controlled_stops_a_new_press_waits_for_rest() {
    let fresh = |c: Cmd| (c, RobotEvent::Normal, SensorEvent::Fresh);
    let mut steps = vec![fresh(Cmd::Nothing); 260];
    steps[1] = fresh(Cmd::Acquire(1));
    steps[2] = fresh(Cmd::StartCalibration);
    steps[62] = fresh(Cmd::Acquire(1));
    steps[230] = fresh(Cmd::Release(1));
    // Heartbeats every 60 steps: the one at step 60 comes after the 200 ms lapse at step 51.
    let coverage = run_sequence(60, &steps).unwrap();
    eprintln!("{coverage:?}");
    assert_eq!(coverage.stops, 2, "{coverage:?}");
    assert!(coverage.stop_cycles > 30, "{coverage:?}");
    assert!(coverage.re_pressed_cycles > 0, "{coverage:?}");
}

/// A calibration move: a robot gap (12 ms, beyond the hold gap) mid-motion, then, after motion
/// took up again, no sensor samples for three cycles (stale): both brake to rest as controlled
/// stops, and motion takes up again from rest once the data is fresh.
#[test]
fn a_robot_gap_and_stale_samples_mid_motion_are_controlled_stops() {
    let fresh = |c: Cmd| (c, RobotEvent::Normal, SensorEvent::Fresh);
    let mut steps = vec![fresh(Cmd::Nothing); 200];
    steps[1] = fresh(Cmd::Acquire(1));
    steps[2] = fresh(Cmd::StartCalibration);
    steps[60] = (Cmd::Nothing, RobotEvent::Skip(2), SensorEvent::Fresh);
    for step in &mut steps[125..128] {
        *step = (Cmd::Nothing, RobotEvent::Normal, SensorEvent::Nothing);
    }
    let coverage = run_sequence(20, &steps).unwrap();
    eprintln!("{coverage:?}");
    assert_eq!(coverage.stops, 2, "{coverage:?}");
    assert!(coverage.stop_cycles > 20, "{coverage:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn motion_only_when_every_condition_holds_and_latches_need_a_reset(
        beat_every in 2usize..70,
        steps in prop::collection::vec((cmd(), robot_event(), sensor_event()), 20..300)
    ) {
        let coverage = run_sequence(beat_every, &steps)?;
        coverage.check()?;
    }
}
