//! The safety supervisor's bookkeeping: the enabling hold-to-run, data freshness and the latch.
//!
//! Each cycle the controller feeds it the robot state's time and the newest sensor sample; it
//! answers which motion conditions hold ([`Conditions`]) and whether something must latch a
//! protective stop. It never moves anything itself: the controller zeroes the motion unless
//! [`Conditions::all_hold`] is true (when the enabling alone ends mid-motion, through a
//! controlled stop, [`super::braking`]), and latches clear only through an explicit re-arm
//! (`ResetStop`), never by themselves.

use super::config::TimingLimits;
use super::snapshot::StopCause;
use crate::driver::WrenchSample;

/// The hold-to-run enabling: who holds it and when their last heartbeat came.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Enabling {
    pub(crate) holder_id: u64,
    pub(crate) last_beat_ns: u64,
}

/// What a heartbeat or acquire attempt found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum EnablingError {
    HeldByOther { holder_id: u64 },
    Expired { ago_ns: u64 },
    NotHeld,
}

/// Enabling state machine: Released → Held (beats ≤ timeout apart) → Lapsed or Released. A lapsed
/// enabling is never revived by a late heartbeat: the holder must acquire it again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EnablingGuard {
    current: Option<Enabling>,
    lapsed: Option<Enabling>,
    timeout_ns: u64,
}

impl EnablingGuard {
    pub(crate) fn new(timing: &TimingLimits) -> Self {
        Self {
            current: None,
            lapsed: None,
            timeout_ns: ms_to_ns(timing.enabling_timeout_ms),
        }
    }

    /// Ends an enabling whose heartbeat is overdue at `now_ns`.
    pub(crate) fn expire(&mut self, now_ns: u64) {
        if let Some(e) = self.current
            && now_ns.saturating_sub(e.last_beat_ns) > self.timeout_ns
        {
            self.lapsed = Some(e);
            self.current = None;
        }
    }

    pub(crate) fn acquire(&mut self, holder_id: u64, now_ns: u64) -> Result<(), EnablingError> {
        self.expire(now_ns);
        match self.current {
            Some(e) if e.holder_id != holder_id => Err(EnablingError::HeldByOther {
                holder_id: e.holder_id,
            }),
            _ => {
                self.current = Some(Enabling {
                    holder_id,
                    last_beat_ns: now_ns,
                });
                self.lapsed = None;
                Ok(())
            }
        }
    }

    pub(crate) fn heartbeat(&mut self, holder_id: u64, now_ns: u64) -> Result<(), EnablingError> {
        self.expire(now_ns);
        match (self.current.as_mut(), self.lapsed) {
            (Some(e), _) if e.holder_id == holder_id => {
                e.last_beat_ns = now_ns;
                Ok(())
            }
            (Some(e), _) => Err(EnablingError::HeldByOther {
                holder_id: e.holder_id,
            }),
            (None, Some(l)) if l.holder_id == holder_id => Err(EnablingError::Expired {
                ago_ns: now_ns.saturating_sub(l.last_beat_ns),
            }),
            (None, _) => Err(EnablingError::NotHeld),
        }
    }

    /// Releases the holder's enabling; one already overdue at `now_ns` has lapsed and is not
    /// held any more (as for `acquire` and `heartbeat`).
    pub(crate) fn release(&mut self, holder_id: u64, now_ns: u64) -> Result<(), EnablingError> {
        self.expire(now_ns);
        match self.current {
            Some(e) if e.holder_id == holder_id => {
                self.current = None;
                Ok(())
            }
            Some(e) => Err(EnablingError::HeldByOther {
                holder_id: e.holder_id,
            }),
            None => Err(EnablingError::NotHeld),
        }
    }

    /// Drops any enabling (after a protective stop: re-enabling needs a new acquire).
    pub(crate) fn revoke(&mut self) {
        if let Some(e) = self.current.take() {
            self.lapsed = Some(e);
        }
    }

    /// True when an enabling is held and its heartbeat is within the timeout at `now_ns`.
    pub(crate) fn active(&self, now_ns: u64) -> bool {
        self.current
            .is_some_and(|e| now_ns.saturating_sub(e.last_beat_ns) <= self.timeout_ns)
    }

    pub(crate) fn holder(&self) -> Option<u64> {
        self.current.map(|e| e.holder_id)
    }
}

/// Conditions for motion, each evaluated every cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Conditions {
    pub(crate) enabling: bool,
    pub(crate) robot_fresh: bool,
    pub(crate) sensor_fresh: bool,
    pub(crate) no_latch: bool,
}

impl Conditions {
    pub(crate) fn all_hold(&self) -> bool {
        self.enabling && self.robot_fresh && self.sensor_fresh && self.no_latch
    }
}

/// Freshness of one sensor sample at the robot state's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum SampleVerdict {
    /// Young enough and healthy: may drive motion.
    Fresh,
    /// Older than the hold age (or none yet): standstill.
    Stale { age_ns: Option<u64> },
    /// Older than the stop age: protective stop (in motion modes).
    Expired { age_ns: Option<u64> },
}

/// Rules of data freshness, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Freshness {
    pub(crate) sensor_hold_ns: u64,
    pub(crate) sensor_stop_ns: u64,
    pub(crate) robot_hold_ns: u64,
    pub(crate) robot_stop_ns: u64,
}

/// Jitter allowed on top of whole cycles before data counts as late, ns.
const JITTER_NS: u64 = 500_000;

impl Freshness {
    pub(crate) fn new(timing: &TimingLimits, cycle_ns: u64) -> Self {
        Self {
            sensor_hold_ns: cycle_ns * u64::from(timing.sensor_hold_age_cycles) + JITTER_NS,
            sensor_stop_ns: ms_to_ns(timing.sensor_stop_age_ms),
            robot_hold_ns: cycle_ns * u64::from(timing.robot_hold_gap_cycles) + JITTER_NS,
            robot_stop_ns: ms_to_ns(timing.robot_stop_gap_ms),
        }
    }

    /// Judges the newest sample at `now_ns` (health is judged separately, on every sample).
    pub(crate) fn sample(&self, newest: Option<&WrenchSample>, now_ns: u64) -> SampleVerdict {
        let age_ns = newest.map(|s| now_ns.saturating_sub(s.timestamp_ns));
        match age_ns {
            Some(age) if age <= self.sensor_hold_ns => SampleVerdict::Fresh,
            Some(age) if age <= self.sensor_stop_ns => SampleVerdict::Stale { age_ns },
            Some(_) => SampleVerdict::Expired { age_ns },
            None => SampleVerdict::Stale { age_ns: None },
        }
    }

    /// Judges the gap between two robot states: (fresh, stop cause if the gap is too long).
    pub(crate) fn robot_gap(&self, gap_ns: u64) -> (bool, Option<StopCause>) {
        let fresh = gap_ns <= self.robot_hold_ns;
        let stop = (gap_ns > self.robot_stop_ns).then_some(StopCause::RobotGap {
            gap_ms: gap_ns as f64 * 1e-6,
        });
        (fresh, stop)
    }
}

/// The health of one sample: `Some(cause)` when it must latch a protective stop. A saturated
/// sample names the axis nearest its full scale in `range` (Fx..Tz).
pub(crate) fn sample_health(sample: &WrenchSample, range: &[f64; 6]) -> Option<StopCause> {
    if sample.status & WrenchSample::STATUS_SATURATION != 0 {
        let w = &sample.wrench_in_sensor;
        let values = [
            w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
        ];
        let fraction = |i: usize| (values[i] / range[i]).abs();
        let axis = (0..6)
            .filter(|&i| fraction(i).is_finite())
            .max_by(|&a, &b| fraction(a).total_cmp(&fraction(b)))
            .unwrap_or(0);
        Some(StopCause::SensorOverload {
            status: sample.status,
            axis: axis as u8,
            value: values[axis],
            range: range[axis],
        })
    } else if sample.status != 0 {
        Some(StopCause::SensorStatus {
            status: sample.status,
        })
    } else if !sample.wrench_in_sensor.is_finite() {
        Some(StopCause::SensorNonFinite)
    } else {
        None
    }
}

pub(crate) fn ms_to_ns(ms: f64) -> u64 {
    if ms.is_finite() && ms > 0.0 {
        (ms * 1e6) as u64
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn enabling_lapses_after_200_ms_and_is_not_revived_by_a_late_beat() {
        let mut g = EnablingGuard::new(&TimingLimits::default());
        assert_eq!(g.acquire(7, 0), Ok(()));
        assert!(g.active(200 * MS));
        assert_eq!(g.heartbeat(7, 150 * MS), Ok(()));
        assert!(g.active(350 * MS));
        assert!(!g.active(351 * MS));
        assert_eq!(
            g.heartbeat(7, 400 * MS),
            Err(EnablingError::Expired { ago_ns: 250 * MS })
        );
        assert!(!g.active(400 * MS));
        assert_eq!(g.acquire(7, 410 * MS), Ok(()));
        assert!(g.active(410 * MS));
    }

    #[test]
    fn one_holder_at_a_time() {
        let mut g = EnablingGuard::new(&TimingLimits::default());
        assert_eq!(g.acquire(1, 0), Ok(()));
        assert_eq!(
            g.acquire(2, MS),
            Err(EnablingError::HeldByOther { holder_id: 1 })
        );
        assert_eq!(
            g.heartbeat(2, MS),
            Err(EnablingError::HeldByOther { holder_id: 1 })
        );
        assert_eq!(
            g.release(2, MS),
            Err(EnablingError::HeldByOther { holder_id: 1 })
        );
        assert_eq!(g.release(1, MS), Ok(()));
        assert_eq!(g.acquire(2, 2 * MS), Ok(()));
    }

    #[test]
    fn an_overdue_enabling_cannot_be_released_it_has_lapsed() {
        let mut g = EnablingGuard::new(&TimingLimits::default());
        assert_eq!(g.acquire(1, 0), Ok(()));
        assert_eq!(g.release(1, 201 * MS), Err(EnablingError::NotHeld));
        assert_eq!(
            g.heartbeat(1, 202 * MS),
            Err(EnablingError::Expired { ago_ns: 202 * MS })
        );
    }

    #[test]
    fn sample_age_rules_at_a_4_ms_cycle() {
        let f = Freshness::new(&TimingLimits::default(), 4 * MS);
        let s = |t: u64| WrenchSample {
            sequence: 1,
            timestamp_ns: t,
            wrench_in_sensor: Default::default(),
            status: 0,
        };
        let now = 100 * MS;
        assert_eq!(f.sample(Some(&s(now - 8 * MS)), now), SampleVerdict::Fresh);
        assert!(matches!(
            f.sample(Some(&s(now - 9 * MS)), now),
            SampleVerdict::Stale { .. }
        ));
        assert!(matches!(
            f.sample(Some(&s(now - 20 * MS)), now),
            SampleVerdict::Stale { .. }
        ));
        assert!(matches!(
            f.sample(Some(&s(now - 21 * MS)), now),
            SampleVerdict::Expired { .. }
        ));
        assert_eq!(f.sample(None, now), SampleVerdict::Stale { age_ns: None });
    }

    #[test]
    fn any_non_zero_status_or_non_finite_value_is_a_stop() {
        let mut s = WrenchSample {
            sequence: 1,
            timestamp_ns: 0,
            wrench_in_sensor: Default::default(),
            status: 0,
        };
        let range = [7200.0, 7200.0, 18_000.0, 1400.0, 1400.0, 1400.0];
        assert_eq!(sample_health(&s, &range), None);
        s.status = 0x8001_0000;
        assert_eq!(
            sample_health(&s, &range),
            Some(StopCause::SensorStatus {
                status: 0x8001_0000
            })
        );
        s.status = 0;
        s.wrench_in_sensor.force.x = f64::NAN;
        assert_eq!(sample_health(&s, &range), Some(StopCause::SensorNonFinite));
    }

    #[test]
    fn a_saturated_sample_names_the_axis_nearest_its_full_scale() {
        let mut s = WrenchSample {
            sequence: 1,
            timestamp_ns: 0,
            wrench_in_sensor: Default::default(),
            status: 0x8002_0000,
        };
        let range = [7200.0, 7200.0, 18_000.0, 1400.0, 1400.0, 1400.0];
        // Fz reads more newtons, but Tx is nearer its own full scale.
        s.wrench_in_sensor.force.z = -9000.0;
        s.wrench_in_sensor.torque.x = 1399.0;
        assert_eq!(
            sample_health(&s, &range),
            Some(StopCause::SensorOverload {
                status: 0x8002_0000,
                axis: 3,
                value: 1399.0,
                range: 1400.0,
            })
        );
        s.wrench_in_sensor.torque.x = 0.0;
        s.wrench_in_sensor.force.z = -18_000.0;
        assert_eq!(
            sample_health(&s, &range),
            Some(StopCause::SensorOverload {
                status: 0x8002_0000,
                axis: 2,
                value: -18_000.0,
                range: 18_000.0,
            })
        );
    }
}
