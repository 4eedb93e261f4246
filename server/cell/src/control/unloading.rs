//! Gravity unload (FT-4): its commands (start, pause, resume, abort) and its cycle. The support
//! force ramps down from the payload's weight to zero over the chosen time while the arm moves
//! along gravity to keep the measured support on the ramp, and yields across gravity to keep the
//! force across it where it was when the unload began (a mating face that is not level turns
//! the arm's descent into a sideways load on the pins: 77 N at 60 % of the ramp on a face tilted
//! 28°, without this); a contact across gravity or a support off the ramp latches a protective
//! stop; abort ramps back up to full support.
//!
//! A collision is sudden; the hand-over is slow. Beside the absolute limits (80 N across
//! gravity, the support 150 N off the ramp for 25 cycles), the payload force the ramp does not
//! account for (measured force minus the commanded support along gravity) may change by at most
//! Fmax within [`STEP_WINDOW_CYCLES`]: a larger change latches a contact stop from the first
//! cycle it shows. The reference is the measurement itself a moment earlier plus the ramp's own
//! commanded change; nothing is fitted, so a collision is never explained away. The ramp's
//! tracking lag (a few N over the window, the steepest allowed ramp: 5 s for the panel) stays
//! well inside it.
//!
//! ```text
//!  command ─▶ UnloadRun (in Mode::Unloading) ─▶ each cycle: ramp target ─▶ measured support
//!     and force across gravity ─▶ contact / tracking limits
//!     ─▶ desired twist: along gravity (support error) + across it (force change) ─▶ motion stage
//! ```

use super::controller::{Controller, Mode};
use super::events::ExitCause;
use super::refusal::Refused;
use super::ring::Ring;
use super::sequences::Desired;
use super::snapshot::{StopCause, UnloadPhase};
use featherlift_core::Twist;
use featherlift_core::unload::{UnloadMonitor, UnloadProfile, measured_support_n};
use nalgebra::Vector3;

/// Consecutive cycles the unload support may stay outside its tolerance before a stop.
const UNLOAD_DEVIATION_CYCLES: u32 = 25;

/// The window over which a sudden change of the unaccounted payload force is judged, cycles
/// (100 ms at the robot's 4 ms cycle).
pub(crate) const STEP_WINDOW_CYCLES: usize = 25;

/// Gravity unload in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct UnloadRun {
    pub(crate) profile: UnloadProfile,
    pub(crate) monitor: UnloadMonitor,
    pub(crate) elapsed_s: f64,
    pub(crate) phase: UnloadPhase,
    pub(crate) target_n: f64,
    pub(crate) measured_n: Option<f64>,
    /// The payload's force across gravity when the unload began (base frame), N: the arm yields
    /// to keep it there.
    pub(crate) across_start_in_base: Option<Vector3<f64>>,
    /// The payload force the ramp does not account for, over the last fresh cycles (base
    /// frame, N), for the sudden-change check.
    pub(crate) recent: Ring<Vector3<f64>, STEP_WINDOW_CYCLES>,
    /// The ramp clock's rate: 1 ramping, -1 aborting, 0 held; slewed between them.
    pub(crate) clock_rate: f64,
    /// The unaccounted force's change over the window this cycle, and its largest, N.
    pub(crate) change_n: f64,
    pub(crate) change_peak_n: f64,
}

/// Time the ramp's clock takes from still to full rate and back (pause, resume, abort), s: the
/// support setpoint never changes its rate in a step, so the arm's tracking of it does not jolt
/// the structure (and stays far inside the sudden-change check) on any of them.
const CLOCK_SLEW_S: f64 = 1.0;

impl UnloadRun {
    /// Advances the ramp's clock by one cycle: forward while ramping, back while aborting, its
    /// rate slewed (see [`CLOCK_SLEW_S`]); held at once while a condition of motion fails (the
    /// arm stops then too).
    fn advance_clock(&mut self, dt: f64, running: bool) {
        if !running {
            self.clock_rate = 0.0;
            return;
        }
        let wanted = match self.phase {
            UnloadPhase::Ramping => 1.0,
            UnloadPhase::Aborting => -1.0,
            UnloadPhase::Paused | UnloadPhase::Complete => 0.0,
        };
        let step = dt / CLOCK_SLEW_S;
        self.clock_rate += (wanted - self.clock_rate).clamp(-step, step);
        self.elapsed_s =
            (self.elapsed_s + self.clock_rate * dt).clamp(0.0, self.profile.duration_s());
    }
}

impl Controller {
    pub(crate) fn start_unload(&mut self, duration_s: f64) -> Result<(), Refused> {
        self.idle_and_fresh("start_unload")?;
        if !self.fastened {
            return Err(Refused::NotFastened);
        }
        self.book.gate(&self.thresholds)?;
        self.check_load_plausibility()?;
        let weight_n = self
            .book
            .payload_weight_n()
            .ok_or(Refused::NoPayloadWeight)?;
        let profile =
            UnloadProfile::new(weight_n, duration_s).map_err(|_| Refused::NoPayloadWeight)?;
        let tolerance = self.supervision.unload_tracking_tolerance_n;
        let monitor = UnloadMonitor::new(tolerance, UNLOAD_DEVIATION_CYCLES)
            .map_err(|_| Refused::NoPayloadWeight)?;
        self.mode = Mode::Unloading(UnloadRun {
            profile,
            monitor,
            elapsed_s: 0.0,
            phase: UnloadPhase::Ramping,
            target_n: weight_n,
            measured_n: None,
            across_start_in_base: None,
            recent: Ring::default(),
            clock_rate: 0.0,
            change_n: 0.0,
            change_peak_n: 0.0,
        });
        Ok(())
    }

    pub(crate) fn unload_phase(
        &mut self,
        command: &'static str,
        from: UnloadPhase,
        to: UnloadPhase,
    ) -> Result<(), Refused> {
        match self.mode {
            Mode::Unloading(mut run) if run.phase == from => {
                run.phase = to;
                self.mode = Mode::Unloading(run);
                Ok(())
            }
            _ => Err(self.wrong_mode(
                command,
                if from == UnloadPhase::Ramping {
                    "Unloading (ramping)"
                } else {
                    "Unloading (paused)"
                },
            )),
        }
    }

    pub(crate) fn abort_unload(&mut self) -> Result<(), Refused> {
        match self.mode {
            Mode::Unloading(mut run) if run.phase != UnloadPhase::Aborting => {
                if run.phase == UnloadPhase::Complete {
                    run.elapsed_s = run.profile.duration_s();
                }
                run.phase = UnloadPhase::Aborting;
                self.mode = Mode::Unloading(run);
                Ok(())
            }
            _ => Err(self.wrong_mode("abort_unload", "Unloading")),
        }
    }
}

/// Advances the unload by one cycle and returns what it wants.
pub(crate) fn unloading(c: &mut Controller, run: &mut UnloadRun) -> Desired {
    run.advance_clock(c.cycle_s, c.conditions().all_hold());
    run.target_n = run.profile.supported_force_n(run.elapsed_s);
    let Some((measured_n, across_in_base)) = measure_support(c) else {
        run.measured_n = None;
        return Desired::STILL;
    };
    run.measured_n = Some(measured_n);
    let across_start = *run.across_start_in_base.get_or_insert(across_in_base);
    let unaccounted = c.down_in_base.into_inner() * (measured_n - run.target_n) + across_in_base;
    run.change_n = run
        .recent
        .oldest()
        .map_or(0.0, |oldest| (unaccounted - oldest).norm());
    run.recent.push(unaccounted);
    run.change_peak_n = run.change_peak_n.max(run.change_n);
    let step_limit_n = c.thresholds.force_max_n;
    if run.change_n > step_limit_n {
        c.latch(StopCause::ContactLimit {
            force_n: run.change_n,
            limit_n: step_limit_n,
        });
        return Desired::STILL;
    }
    if check_unload_limits(c, run, measured_n) {
        return Desired::STILL;
    }
    let weight = run.profile.weight_n();
    let done_band = c.supervision.unload_complete_fraction * weight;
    if run.phase == UnloadPhase::Ramping
        && run.elapsed_s >= run.profile.duration_s()
        && measured_n.abs() <= done_band
    {
        run.phase = UnloadPhase::Complete;
    }
    if run.phase == UnloadPhase::Aborting
        && run.elapsed_s <= 0.0
        && (measured_n - weight).abs() <= done_band
    {
        c.leave(Mode::Idle, ExitCause::Completed);
        return Desired::STILL;
    }
    if run.phase == UnloadPhase::Complete {
        return Desired::STILL;
    }
    // Along gravity, down while the arm carries more than the ramp wants; across it, along the
    // force the structure adds (the part's force on the sensor across gravity is the contact's).
    let gain = c.supervision.unload_gain_m_per_s_per_n;
    let velocity = c.down_in_base.into_inner() * gain * (measured_n - run.target_n)
        + (across_in_base - across_start) * gain;
    let cap = c.supervision.unload_speed_max_m_per_s;
    let velocity = if velocity.norm() > cap {
        velocity * (cap / velocity.norm())
    } else {
        velocity
    };
    let twist = Twist::new(velocity, Vector3::zeros());
    Desired {
        twist,
        speed_scale: c.supervision.automatic_speed_scale,
        needs_gate: false,
    }
}

/// The payload weight the arm carries now, N, and the payload's force across gravity in the
/// base frame, N (fresh sample only).
fn measure_support(c: &Controller) -> Option<(f64, Vector3<f64>)> {
    let sample = c.sensor.newest.filter(|_| c.sensor_fresh)?;
    let tool = c.measured_tool?;
    let model = c.book.fixture_model(&c.down_in_base, &c.sensor_from_tool)?;
    let base_from_sensor = model.base_from_sensor_rotation(&tool);
    let support_n = measured_support_n(&model, &base_from_sensor, &sample.wrench_in_sensor);
    let payload = sample.wrench_in_sensor - model.predicted_reading_in_sensor(&base_from_sensor);
    let force_in_base = base_from_sensor * payload.force;
    let down = model.down_in_base.into_inner();
    let across_in_base = force_in_base - down * force_in_base.dot(&down);
    Some((support_n, across_in_base))
        .filter(|(s, a)| s.is_finite() && a.iter().all(|v| v.is_finite()))
}

/// Contact and tracking limits of unload; true when a stop was latched.
fn check_unload_limits(c: &mut Controller, run: &mut UnloadRun, measured_n: f64) -> bool {
    if let (Some(sample), Some(tool), Some(model)) = (
        c.sensor.newest,
        c.measured_tool,
        c.book.fixture_model(&c.down_in_base, &c.sensor_from_tool),
    ) {
        let base_from_sensor = model.base_from_sensor_rotation(&tool);
        let down_in_sensor = base_from_sensor.inverse_transform_vector(&model.down_in_base);
        let payload =
            sample.wrench_in_sensor - model.predicted_reading_in_sensor(&base_from_sensor);
        let across = payload.force - down_in_sensor * payload.force.dot(&down_in_sensor);
        let limit_n = c.supervision.unload_contact_limit_n;
        if across.norm() > limit_n {
            c.latch(StopCause::ContactLimit {
                force_n: across.norm(),
                limit_n,
            });
            return true;
        }
    }
    if let featherlift_core::unload::UnloadCheck::Fault {
        measured_n,
        setpoint_n,
        ..
    } = run.monitor.check(run.target_n, measured_n)
    {
        c.latch(StopCause::UnloadDeviation {
            measured_n,
            target_n: setpoint_n,
        });
        return true;
    }
    false
}
