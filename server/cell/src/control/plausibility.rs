//! Load plausibility: does the sensor carry what the operator declared?
//!
//! - Before any motion (calibration starts, verification, guiding, unload), at rest: the measured
//!   weight `|force(reading − offset)|` against the declared loads' weight (fixture + part, from
//!   `SetLoads`). A difference beyond the tolerance, `max(5 % of the declared weight, Fmin)`,
//!   refuses with `load_mismatch`, naming both masses.
//! - While calibrating, every cycle: the reading's force against the declared loads' gravity at
//!   this pose less the force their declared mass takes to follow the commanded acceleration,
//!   `offset + m·g·down_in_sensor − m·a_commanded`. The acceleration is a feed-forward from the
//!   command (the motion commanded the middle of the lag range ago), never from the reading: on
//!   the default cell it takes the payload stage's largest deviation from about 62 N to 17 N.
//!   A deviation beyond the tolerance plus Fmax for 3 cycles latches
//!   [`StopCause::CalibrationCollision`].
//!
//! The collision monitor is on by default (`[cell] calibration_collision_monitor`): on the
//! simulated cell it holds a stage's reading within a few newtons of the declared gravity and
//! latches a 120 N contact within 3 cycles; over the wire (the emulators on the wall clock) it
//! holds through both calibration stages of the panel experiment on a quiet host, with the
//! whole process stopped for 100 ms every 2 s, and on a host loaded with six busy processes on
//! two cores (where stale sensor data stops the stage first). Its deviation this cycle, its
//! peak over the stage and its limit are in the snapshot's calibration progress.
//!
//! The offset is the sensor's calibrated zero: the one of the mounted loads' model, else that of
//! the accepted fixture fit (the payload stage), else that of the offset stage (bare sensor).
//! Before any calibration there is none ("declared" is then the library masses alone, nothing
//! measured): the raw reading is weighed with the tolerance widened by
//! `supervision.uncalibrated_offset_bound_n` (an undeclared 100 kg panel is refused, a few
//! kilograms are not), and a calibration stage takes its zero from its first reading and the
//! declared loads (so the monitor still catches a contact, and a mass error shows as soon as the
//! pose turns the load).
//!
//! Only force is used: the loads' gravity force in the sensor frame depends on their mass and the
//! pose alone, not on the centre of mass (which is unknown before the fit).

use super::controller::{Controller, Mode};
use super::refusal::Refused;
use super::snapshot::{MountedLoads, StopCause};
use featherlift_core::STANDARD_GRAVITY_M_PER_S2 as G;
use nalgebra::Vector3;

/// Cycles the collision monitor stays quiet after the robot link held or lagged: a held cycle
/// stops the load abruptly and its inertia jolts the sensor for a few cycles
/// ([`super::holdon`]); a longer gap latches `RobotGap` by itself.
const QUIET_CYCLES_AFTER_HOLD: u64 = 10;

/// Consecutive cycles beyond the limit that latch: a contact persists, the jolt of a late or held
/// robot cycle decays within them (a contact during a calibration stage latches within 3
/// cycles).
const COLLISION_CYCLES: u32 = 3;

/// Share of the declared weight allowed as a mismatch (with Fmin as the floor).
const MASS_TOLERANCE_FRACTION: f64 = 0.05;

/// The declared masses of the mounted loads, kg (0 for an empty slot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct DeclaredMass {
    pub(crate) fixture_kg: f64,
    pub(crate) payload_kg: f64,
}

impl DeclaredMass {
    pub(crate) fn weight_n(&self) -> f64 {
        (self.fixture_kg + self.payload_kg) * G
    }
}

/// The collision monitor of one calibration stage: the zero and the expected weight it uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CalibrationGuard {
    pub(crate) offset_force_in_sensor: Vector3<f64>,
    pub(crate) weight_n: f64,
    pub(crate) limit_n: f64,
    /// The monitor is quiet until this time (after a held or late robot cycle), ns.
    pub(crate) quiet_until_ns: u64,
    /// Consecutive cycles beyond the limit so far.
    pub(crate) beyond_cycles: u32,
    /// The deviation this cycle, N (0 while quiet).
    pub(crate) deviation_n: f64,
    /// The largest deviation this stage, N.
    pub(crate) peak_n: f64,
}

impl Controller {
    /// The tolerance on the declared weight, N.
    fn weight_tolerance_n(&self) -> f64 {
        (MASS_TOLERANCE_FRACTION * self.declared_mass.weight_n()).max(self.thresholds.force_min_n)
    }

    /// The sensor's calibrated zero force for the mounted loads, if any calibration gives one.
    fn calibrated_offset_force(&self) -> Option<Vector3<f64>> {
        if let Some(model) = self.book.model(&self.down_in_base, &self.sensor_from_tool) {
            return Some(model.offset_in_sensor.force);
        }
        let fixture_only = MountedLoads {
            fixture: self.book.mounted.fixture,
            payload: None,
        };
        let fixture = self.book.fixture.filter(|f| {
            self.book.mounted.fixture.is_some() && f.loads == fixture_only && f.summary.valid
        });
        let bare = self
            .book
            .offset
            .filter(|o| o.loads == MountedLoads::default());
        fixture.or(bare).map(|s| s.offset_in_sensor.force)
    }

    /// The sensor's orientation in the base frame at the measured pose.
    fn base_from_sensor(&self) -> Option<nalgebra::UnitQuaternion<f64>> {
        let tool = self.measured_tool?;
        Some(tool.rotation * self.sensor_from_tool.inverse().rotation)
    }

    /// The gravity direction in the sensor frame at the measured pose.
    fn down_in_sensor(&self) -> Option<Vector3<f64>> {
        Some(self.base_from_sensor()?.inverse() * self.down_in_base.into_inner())
    }

    /// The load plausibility check before a motion starts: at rest, the measured weight against
    /// the declared loads (see the module doc for the uncalibrated sensor).
    pub(crate) fn check_load_plausibility(&self) -> Result<(), Refused> {
        let (offset, offset_bound_n) = match self.calibrated_offset_force() {
            Some(offset) => (offset, 0.0),
            None => (
                Vector3::zeros(),
                self.supervision.uncalibrated_offset_bound_n,
            ),
        };
        if self.standstill_since_ns.is_none() {
            return Err(Refused::NotAtStandstill {
                speed_m_per_s: self.twist.linear.norm(),
            });
        }
        let sample =
            self.sensor
                .newest
                .filter(|_| self.sensor_fresh)
                .ok_or(Refused::DataNotFresh {
                    what: "force/torque sensor",
                })?;
        let measured_n = (sample.wrench_in_sensor.force - offset).norm();
        let declared_n = self.declared_mass.weight_n();
        let tolerance_n = self.weight_tolerance_n() + offset_bound_n;
        if (measured_n - declared_n).abs() > tolerance_n {
            return Err(Refused::LoadMismatch {
                declared_kg: declared_n / G,
                measured_kg: measured_n / G,
                tolerance_kg: tolerance_n / G,
            });
        }
        Ok(())
    }

    /// The collision monitor's zero and limits for a calibration stage starting now (after
    /// [`Self::check_load_plausibility`] passed).
    pub(crate) fn new_calibration_guard(&self) -> Option<CalibrationGuard> {
        let weight_n = self.declared_mass.weight_n();
        if !self.supervision.calibration_collision_monitor {
            return None;
        }
        let offset = match self.calibrated_offset_force() {
            Some(offset) => offset,
            None => {
                let sample = self.sensor.newest.filter(|_| self.sensor_fresh)?;
                sample.wrench_in_sensor.force - self.down_in_sensor()? * weight_n
            }
        };
        Some(CalibrationGuard {
            offset_force_in_sensor: offset,
            weight_n,
            limit_n: self.weight_tolerance_n() + self.thresholds.force_max_n,
            quiet_until_ns: 0,
            beyond_cycles: 0,
            deviation_n: 0.0,
            peak_n: 0.0,
        })
    }

    /// While calibrating: latches [`StopCause::CalibrationCollision`] when the fresh reading
    /// leaves the declared loads' gravity at this pose by more than the guard's limit (quiet for
    /// a few cycles after the robot link held or lagged).
    pub(crate) fn check_calibration_collision(&mut self) {
        let (Mode::Calibrating(_), Some(mut guard)) = (&self.mode, self.calibration_guard) else {
            return;
        };
        if !self.robot_fresh || self.applied.held_cycles() > 0 {
            let cycle_ns = (self.cycle_s * 1e9) as u64;
            guard.quiet_until_ns = self.now_ns + QUIET_CYCLES_AFTER_HOLD * cycle_ns;
        }
        guard.deviation_n = self.collision_deviation_n(&guard).unwrap_or(0.0);
        guard.peak_n = guard.peak_n.max(guard.deviation_n);
        guard.beyond_cycles = self.collision_cycles(&guard);
        self.calibration_guard = Some(guard);
    }

    /// The reading's deviation from the declared loads' gravity at this pose, N; `None` while
    /// quiet or without a fresh reading and pose.
    fn collision_deviation_n(&self, guard: &CalibrationGuard) -> Option<f64> {
        if self.now_ns < guard.quiet_until_ns {
            return None;
        }
        let sample = self.sensor.newest.filter(|_| self.sensor_fresh)?;
        let sensor_from_base = self.base_from_sensor()?.inverse();
        let down = sensor_from_base * self.down_in_base.into_inner();
        let expected = guard.offset_force_in_sensor + down * guard.weight_n
            - self.commanded_acceleration_force_in_sensor(guard, &sensor_from_base)?;
        Some((sample.wrench_in_sensor.force - expected).norm())
    }

    /// The force that gives the declared mass the tool's commanded linear acceleration (the
    /// motion commanded the middle of the lag range ago, as the guiding's feed-forward uses),
    /// in sensor axes: feed-forward from the command, never from the reading. The rotation's
    /// share at the centre of mass is left out (a few newtons on the calibration's turns).
    fn commanded_acceleration_force_in_sensor(
        &self,
        guard: &CalibrationGuard,
        sensor_from_base: &nalgebra::UnitQuaternion<f64>,
    ) -> Option<Vector3<f64>> {
        let accel_in_base = self.feed_forward_motion().accel.linear;
        let force = sensor_from_base * accel_in_base * (guard.weight_n / G);
        force.iter().all(|v| v.is_finite()).then_some(force)
    }

    /// The guard's count of consecutive cycles beyond its limit after this cycle; latches at
    /// [`COLLISION_CYCLES`].
    fn collision_cycles(&mut self, guard: &CalibrationGuard) -> u32 {
        let deviation_n = guard.deviation_n;
        if deviation_n <= guard.limit_n {
            return 0;
        }
        let beyond = guard.beyond_cycles + 1;
        if beyond >= COLLISION_CYCLES {
            self.latch(StopCause::CalibrationCollision {
                deviation_n,
                limit_n: guard.limit_n,
            });
        }
        beyond
    }
}
