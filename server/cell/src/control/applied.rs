//! What the robot actually applied: the cell's model of the correction the robot controller
//! holds, so that every step is capped against the robot and never against a command the robot
//! never took.
//!
//! ```text
//!  state k (late-reply count d_k, measured joints) ─▶ was the reply to the last state on time?
//!     yes ─▶ the robot holds the joints last sent      (confirmed)
//!     no  ─▶ it still holds the last on-time ones      (HOLDON: a late reply is dropped)
//!     no count reported / nothing sent yet ─▶ the measured joints (AIPos), trusted only
//!                                             beyond 5 cycles of lead (servo lag)
//!  ─▶ the commanded target is moved back onto what the robot holds when they differ, so the
//!     next command is one limited step from the robot, not from the cell's integrator
//! ```
//! Without this, after n late replies the next on-time reply would make the arm catch up n steps
//! in one cycle (2 mm in 4 ms = 0.5 m/s with a 0.25 m/s limit).
//!
//! The reply to the state `elapsed` robot cycles ago was on time iff the late count rose by at
//! most the `elapsed - 1` cycles that got no reply at all (states lost on the way). This holds
//! for both ways a controller counts (cumulative, or consecutive and reset by an on-time reply).
//! Robot cycles are counted from the state's sequence (IPOC, or the simulation's tick), whose
//! step per cycle is learnt as the smallest positive increment seen.

use super::controller::{Controller, Target};
use crate::driver::RobotState;

/// How the cell knows what the robot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AppliedSource {
    /// From the late-reply count: exactly the joints of the last on-time reply.
    Confirmed,
    /// From the measured joints (no late-reply count, or nothing sent yet).
    Measured,
}

/// The model (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct AppliedModel {
    /// The target last sent to the robot, if any.
    sent: Option<Target>,
    /// The target the robot holds now, and how that is known.
    applied: Option<(Target, AppliedSource)>,
    /// The previous state's (sequence, late-reply count).
    previous: Option<(u64, Option<u64>)>,
    /// The smallest positive sequence step seen (one robot cycle).
    sequence_step: Option<u64>,
    /// Cycles the robot held since the previous state (the late-reply count's rise).
    held: u64,
    /// Robot cycles since the previous state (from the sequence; 1 when unknown).
    elapsed: u64,
}

impl AppliedModel {
    /// Records the target just sent.
    pub(crate) fn sent(&mut self, target: Option<Target>) {
        self.sent = target;
    }

    /// Updates the model with a new state; `measured` is its measured joints and tool pose.
    pub(crate) fn on_state(&mut self, state: &RobotState, measured: Target) {
        self.elapsed = 1;
        let on_time = self.previous.and_then(|(prev_sequence, prev_delay)| {
            let step = state
                .sequence
                .checked_sub(prev_sequence)
                .filter(|s| *s > 0)?;
            let cycle = *self
                .sequence_step
                .insert(self.sequence_step.map_or(step, |s| s.min(step)));
            let elapsed = step / cycle.max(1);
            self.elapsed = elapsed.max(1);
            let (prev, now) = (prev_delay?, state.late_reply_count?);
            Some(now.saturating_sub(prev) < elapsed.max(1))
        });
        // Every cycle without an on-time reply (late, or lost on either way) adds one to the
        // count and is a cycle the robot held its last target.
        self.held = match (self.previous, state.late_reply_count) {
            (Some((_, Some(prev))), Some(now)) if self.sent.is_some() => now.saturating_sub(prev),
            _ => 0,
        };
        self.previous = Some((state.sequence, state.late_reply_count));
        self.applied = match (on_time, self.sent, self.applied) {
            (Some(true), Some(sent), _) => Some((sent, AppliedSource::Confirmed)),
            (Some(false), _, Some(held @ (_, AppliedSource::Confirmed))) => Some(held),
            _ => Some((measured, AppliedSource::Measured)),
        };
    }

    /// The cycles the robot held since the previous state (no on-time reply: late, or lost on
    /// either way), during which its reference stood still.
    pub(crate) fn held_cycles(&self) -> u64 {
        self.held
    }

    /// The robot cycles since the previous state (1 when the sequence does not tell).
    pub(crate) fn elapsed_cycles(&self) -> u64 {
        self.elapsed.max(1)
    }

    /// The target the robot holds now, if known.
    pub(crate) fn applied(&self) -> Option<(Target, AppliedSource)> {
        self.applied
    }
}

impl Controller {
    /// Moves the commanded target back onto what the robot holds when they differ (see the
    /// module doc). Exact for a confirmed hold; against the measured joints only when the
    /// target leads them by more than `MEASURED_LEAD_CYCLES` cycles at the joint speed limits:
    /// the measured joints lag the setpoint by the servo lag, and moving the target back onto
    /// them at every cycle would command the arm backwards.
    pub(crate) fn follow_applied(&mut self) {
        let (Some(target), Some((applied, source))) = (self.target, self.applied.applied()) else {
            return;
        };
        let differs = (0..6).any(|i| {
            let lead = (target.joints[i] - applied.joints[i]).abs();
            match source {
                AppliedSource::Confirmed => lead > APPLIED_TOLERANCE_RAD,
                AppliedSource::Measured => {
                    lead > self.space.joint_speed_max_rad_per_s[i]
                        * self.cycle_s
                        * MEASURED_LEAD_CYCLES
                }
            }
        });
        if differs {
            self.target = Some(applied);
            self.counters.late_reply_rebases += 1;
        }
    }
}

/// Without a late-reply count, a target this many cycles (at the joint speed limits) ahead of
/// the measured joints means the robot did not take the commands: step from where it is.
const MEASURED_LEAD_CYCLES: f64 = 5.0;

/// Joints closer than this to the confirmed hold count as equal, rad.
const APPLIED_TOLERANCE_RAD: f64 = 1e-9;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;

    fn target(q0: f64) -> Target {
        Target {
            joints: [q0, 0.0, 0.0, 0.0, 0.0, 0.0],
            base_from_tool: Isometry3::identity(),
        }
    }

    fn state(sequence: u64, delay: Option<u64>) -> RobotState {
        RobotState {
            sequence,
            timestamp_ns: sequence * 1_000_000,
            joints_rad: [0.0; 6],
            setpoint_joints_rad: None,
            base_from_flange: None,
            late_reply_count: delay,
        }
    }

    /// Runs states (sequence step 4, like IPOC at 4 ms) with the given counts, sending target
    /// i after state i; returns the applied joint 0 after each state.
    fn run(delays: &[Option<u64>], sequences: &[u64]) -> Vec<(f64, AppliedSource)> {
        let mut m = AppliedModel::default();
        let mut out = Vec::new();
        for (i, (&d, &s)) in delays.iter().zip(sequences).enumerate() {
            m.on_state(&state(s, d), target(-1.0));
            let (t, src) = m.applied().unwrap();
            out.push((t.joints[0], src));
            m.sent(Some(target(i as f64)));
        }
        out
    }

    #[test]
    fn cumulative_count_a_late_reply_keeps_the_last_on_time_target() {
        use AppliedSource::*;
        let seq = [4, 8, 12, 16, 20];
        let got = run(&[Some(0), Some(0), Some(1), Some(2), Some(2)], &seq);
        assert_eq!(
            got,
            vec![
                (-1.0, Measured),
                (0.0, Confirmed),
                (0.0, Confirmed),
                (0.0, Confirmed),
                (3.0, Confirmed)
            ]
        );
    }

    #[test]
    fn consecutive_count_resets_and_still_reads_right() {
        use AppliedSource::*;
        let seq = [4, 8, 12, 16, 20];
        let got = run(&[Some(0), Some(0), Some(1), Some(0), Some(1)], &seq);
        assert_eq!(got[2], (0.0, Confirmed), "reply 1 late");
        assert_eq!(got[3], (2.0, Confirmed), "reply 2 on time");
        assert_eq!(got[4], (2.0, Confirmed), "reply 3 late");
    }

    #[test]
    fn a_lost_state_is_no_late_reply_of_ours() {
        use AppliedSource::*;
        // State 12 never arrived: the robot counted that cycle late, our reply to 8 was on time.
        let got = run(&[Some(0), Some(0), Some(1)], &[4, 8, 16]);
        assert_eq!(got[2], (1.0, Confirmed));
    }

    #[test]
    fn without_a_count_the_measured_joints_stand() {
        let got = run(&[None, None, None], &[1, 2, 3]);
        assert!(got.iter().all(|g| *g == (-1.0, AppliedSource::Measured)));
    }
}
