//! The handle through which tests and the server (any thread) act on the simulated cell and read
//! its ground truth, without ever blocking the cycle for long.
//!
//! Data flow: [`SimControl`] methods write requests into a small shared block behind an
//! uncontended mutex; once per robot cycle the simulation takes the requests and publishes a
//! [`SimTruth`] snapshot into the same block (a copy of a few hundred bytes, no allocation).
//! Requests therefore take effect at the start of the next cycle.

use super::load::MountedLoad;
use featherlift_core::{JointPositions, Wrench};
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// What the virtual hand does. Points are in the frame of the load the hand holds (the payload
/// if it is on the arm, else the fixture); directions are in the robot base frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum HandAction {
    /// Hands off.
    #[default]
    LetGo,
    /// A constant force at a point plus a free torque.
    Wrench {
        /// Where the force acts, load frame, m.
        point_in_load_m: Vector3<f64>,
        /// The force, base frame, N.
        force_in_base_n: Vector3<f64>,
        /// A pure torque, base frame, N·m.
        torque_in_base_n_m: Vector3<f64>,
    },
    /// A force of constant size at a point, always directed at a target point, fading to zero
    /// within `stop_within_m` of it (a technician pushing the part into place).
    PushTowards {
        /// Where the force acts, load frame, m.
        point_in_load_m: Vector3<f64>,
        /// Where that point should go, base frame, m.
        target_in_base_m: Point3<f64>,
        /// Force magnitude, N.
        force_n: f64,
        /// Distance below which the force fades linearly to zero, m.
        stop_within_m: f64,
    },
}

/// Which carrier slot a load sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadSlot {
    /// Between sensor and payload.
    Fixture,
    /// The part.
    Payload,
}

/// Ground truth of the simulated cell at the end of the last cycle. Frames and units in names;
/// wrenches "on_part" act on the carried loads (fixture + payload), torque about the base origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimTruth {
    /// Simulated time, ns.
    pub time_ns: u64,
    /// Cycles simulated so far.
    pub cycle: u64,
    /// Joint positions, rad.
    pub joints_rad: JointPositions,
    /// Joint velocities, rad/s.
    pub joint_velocities_rad_per_s: JointPositions,
    /// The joint target being followed, rad.
    pub target_joints_rad: JointPositions,
    /// Flange pose.
    pub base_from_flange: Isometry3<f64>,
    /// Sensor pose.
    pub base_from_sensor: Isometry3<f64>,
    /// Payload pose, if there is a payload (on the arm or held by the structure).
    pub base_from_payload: Option<Isometry3<f64>>,
    /// The sensor's true offset now (drift included), sensor frame.
    pub sensor_offset: Wrench,
    /// What the sensor would read without offset, noise and quantisation, sensor frame.
    pub true_wrench_in_sensor: Wrench,
    /// Gravity of the loads on the arm, sensor frame (about the sensor origin).
    pub gravity_in_sensor: Wrench,
    /// Contact (face + pins) on the payload, base frame.
    pub contact_on_part_in_base: Wrench,
    /// Fastening joint on the payload, base frame.
    pub fastening_on_part_in_base: Wrench,
    /// The virtual hand on the part, base frame.
    pub hand_on_part_in_base: Wrench,
    /// Weight of every load in the cell (fixture + payload), N.
    pub total_weight_n: f64,
    /// Weight carried through the sensor by the arm (upward force it exerts), N.
    pub weight_carried_by_arm_n: f64,
    /// Weight carried by the structure (contact + fastening), N.
    pub weight_carried_by_structure_n: f64,
    /// Weight carried by the hand, N.
    pub weight_carried_by_hand_n: f64,
    /// The payload is on the arm (gripped by the fixture).
    pub payload_on_arm: bool,
    /// The payload is fastened to the structure.
    pub fastened: bool,
    /// Every locating pin is inside its hole.
    pub pins_engaged: bool,
    /// The part is in place for fastening: all pins engaged, or (a structure without pins) the
    /// mating face touches.
    pub seated: bool,
    /// Some contact point or pin touches.
    pub in_contact: bool,
    /// The structure is in the cell (see [`SimControl::set_structure_present`]).
    pub structure_present: bool,
    /// The sensor saturated during the last cycle.
    pub saturated: bool,
    /// A Stop command was received; motion commands are ignored until [`SimControl::resume`].
    pub stopped: bool,
    /// Joint targets outside the limits received so far (clamped to the limits).
    pub clamped_targets: u64,
}

/// Why a control request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimControlError {
    /// Fastening needs the part seated on the pins (or on the face).
    #[error("cannot fasten: the payload is not seated (locating pins not engaged)")]
    NotSeated,
    /// The structure cannot leave while the part is fastened to it.
    #[error("the payload is fastened to the structure: unfasten it first")]
    Fastened,
    /// A replacement structure has an invalid value.
    #[error("invalid structure: {reason}")]
    InvalidStructure {
        /// What is wrong.
        reason: String,
    },
    /// There is no payload.
    #[error("there is no payload in the cell")]
    NoPayload,
    /// A hand action had a non-finite number.
    #[error("hand action has a non-finite value: {what}")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
}

/// Requests waiting for the next cycle.
#[derive(Debug, Default)]
pub(crate) struct Requests {
    pub hand: Option<(HandAction, Option<Duration>)>,
    pub mount: [Option<MountedLoad>; 2],
    pub unmount: [bool; 2],
    pub fasten: Option<bool>,
    pub release_payload: bool,
    pub grip_payload: bool,
    pub structure_present: Option<bool>,
    pub structure: Option<super::config::StructureConfig>,
    pub resume: bool,
    pub offset_creep: Option<Wrench>,
}

#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub requests: Requests,
    pub truth: SimTruth,
    /// The loads in the cell (fixture, payload), republished only when they change.
    pub loads: [Option<MountedLoad>; 2],
    /// Commands still to arrive too late (see [`SimControl::delay_next_commands`]).
    pub late_commands: u32,
    /// Robot states still to lose (see [`SimControl::lose_next_states`]).
    pub lost_states: u32,
}

/// Clone it freely; every clone talks to the same simulated cell.
#[derive(Debug, Clone)]
pub struct SimControl {
    pub(crate) shared: Arc<Mutex<Shared>>,
}

impl SimControl {
    pub(crate) fn lock(&self) -> MutexGuard<'_, Shared> {
        // A poisoned lock only means another thread panicked while copying plain data.
        self.shared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// The ground truth at the end of the last cycle.
    pub fn truth(&self) -> SimTruth {
        self.lock().truth
    }

    /// The loads in the cell now, ground truth: `[fixture, payload]` with mass properties and
    /// where they sit on the sensor (a payload held by the structure is still listed; see
    /// [`SimTruth::payload_on_arm`]). Clones: call it when needed, not every cycle.
    pub fn loads(&self) -> [Option<MountedLoad>; 2] {
        self.lock().loads.clone()
    }

    /// The next `count` commands arrive too late for their cycle, as an RSI reply after the
    /// controller's deadline: the arm keeps following the last target (HOLDON) and the state
    /// after counts each one in its late-reply count. For proving what a held cycle does to a
    /// moving load.
    pub fn delay_next_commands(&self, count: u32) {
        self.lock().late_commands += count;
    }

    /// The next `count` robot states never reach the cell (lost datagrams, or a cell thread
    /// descheduled for that long): the arm runs those cycles unanswered, holding the last target
    /// (HOLDON), and the state after arrives `count` cycles late with each of them in its
    /// late-reply count. For proving what a gap does to a moving load.
    pub fn lose_next_states(&self, count: u32) {
        self.lock().lost_states += count;
    }

    /// Sets the virtual hand, for `duration` (None: until changed).
    pub fn set_hand(
        &self,
        action: HandAction,
        duration: Option<Duration>,
    ) -> Result<(), SimControlError> {
        check_hand(&action)?;
        self.lock().requests.hand = Some((action, duration));
        Ok(())
    }

    /// Pushes `point_in_load_m` towards `target_in_base_m` with `force_n` for `duration`, fading
    /// out within 1 mm of the target.
    pub fn push_towards(
        &self,
        point_in_load_m: Vector3<f64>,
        target_in_base_m: Point3<f64>,
        force_n: f64,
        duration: Duration,
    ) -> Result<(), SimControlError> {
        let action = HandAction::PushTowards {
            point_in_load_m,
            target_in_base_m,
            force_n,
            stop_within_m: 1e-3,
        };
        self.set_hand(action, Some(duration))
    }

    /// Twists the part with a pure torque (base frame) for `duration`.
    pub fn twist(
        &self,
        torque_in_base_n_m: Vector3<f64>,
        duration: Duration,
    ) -> Result<(), SimControlError> {
        let action = HandAction::Wrench {
            point_in_load_m: Vector3::zeros(),
            force_in_base_n: Vector3::zeros(),
            torque_in_base_n_m,
        };
        self.set_hand(action, Some(duration))
    }

    /// Takes the hand off the part.
    pub fn let_go(&self) {
        self.lock().requests.hand = Some((HandAction::LetGo, None));
    }

    /// Puts `load` in `slot` on the arm (replacing what was there).
    pub fn mount(&self, slot: LoadSlot, load: MountedLoad) {
        let mut shared = self.lock();
        shared.requests.mount[slot as usize] = Some(load);
        shared.requests.unmount[slot as usize] = false;
    }

    /// Takes the load in `slot` off the arm and out of the cell.
    pub fn unmount(&self, slot: LoadSlot) {
        let mut shared = self.lock();
        shared.requests.mount[slot as usize] = None;
        shared.requests.unmount[slot as usize] = true;
    }

    /// Fastens the payload to the structure where it is now. Refused unless it is seated (as of
    /// the last cycle).
    pub fn fasten(&self) -> Result<(), SimControlError> {
        let mut shared = self.lock();
        if shared.truth.base_from_payload.is_none() {
            return Err(SimControlError::NoPayload);
        }
        if !shared.truth.seated {
            return Err(SimControlError::NotSeated);
        }
        shared.requests.fasten = Some(true);
        Ok(())
    }

    /// Undoes the fastening.
    pub fn unfasten(&self) {
        self.lock().requests.fasten = Some(false);
    }

    /// Opens the fixture's clamps: a fastened payload stays on the structure, an unfastened one
    /// is taken out of the cell.
    pub fn release_payload(&self) {
        self.lock().requests.release_payload = true;
    }

    /// Closes the fixture's clamps on a payload held by the structure, where it is now (it is
    /// carried through the sensor again; fastening is unchanged). No effect otherwise.
    pub fn grip_payload(&self) {
        self.lock().requests.grip_payload = true;
    }

    /// Brings the satellite structure into the cell or takes it out (e.g. out during gravity
    /// calibration, where tilted poses would otherwise touch it). Refused while fastened.
    pub fn set_structure_present(&self, present: bool) -> Result<(), SimControlError> {
        let mut shared = self.lock();
        if !present && shared.truth.fastened {
            return Err(SimControlError::Fastened);
        }
        shared.requests.structure_present = Some(present);
        Ok(())
    }

    /// Replaces the satellite structure (e.g. one built with
    /// [`super::StructureConfig::facing`] for a payload mounted later). Refused while fastened.
    /// The structure is present afterwards.
    pub fn set_structure(
        &self,
        structure: super::config::StructureConfig,
    ) -> Result<(), SimControlError> {
        super::validate::validate_structure(&structure).map_err(|e| {
            SimControlError::InvalidStructure {
                reason: e.to_string(),
            }
        })?;
        let mut shared = self.lock();
        if shared.truth.fastened {
            return Err(SimControlError::Fastened);
        }
        shared.requests.structure = Some(structure);
        shared.requests.structure_present = Some(true);
        Ok(())
    }

    /// Makes the sensor offset creep linearly by `per_s` each second (sensor frame), on top of
    /// the configured temperature drift: a slow, deterministic drift for re-tare tests. Zero
    /// stops the creep (the offset keeps what it gained). Non-finite values are refused.
    pub fn set_offset_creep(&self, per_s: Wrench) -> Result<(), SimControlError> {
        if !per_s.is_finite() {
            return Err(SimControlError::NonFinite {
                what: "offset creep",
            });
        }
        self.lock().requests.offset_creep = Some(per_s);
        Ok(())
    }

    /// Accepts motion commands again after a Stop.
    pub fn resume(&self) {
        self.lock().requests.resume = true;
    }
}

fn check_hand(action: &HandAction) -> Result<(), SimControlError> {
    let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
    let ok = match action {
        HandAction::LetGo => true,
        HandAction::Wrench {
            point_in_load_m,
            force_in_base_n,
            torque_in_base_n_m,
        } => finite(point_in_load_m) && finite(force_in_base_n) && finite(torque_in_base_n_m),
        HandAction::PushTowards {
            point_in_load_m,
            target_in_base_m,
            force_n,
            stop_within_m,
        } => {
            finite(point_in_load_m)
                && finite(&target_in_base_m.coords)
                && force_n.is_finite()
                && stop_within_m.is_finite()
                && *stop_within_m >= 0.0
        }
    };
    if ok {
        Ok(())
    } else {
        Err(SimControlError::NonFinite {
            what: "hand action",
        })
    }
}
