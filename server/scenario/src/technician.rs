//! The technician's hands-on acts that are not software commands: taking the payload off the
//! fixture for the fixture calibration, clamping it back on, turning the bolts once the part is
//! seated, opening the clamps after the unload.
//!
//! On the simulated cell these act on the simulated world through its [`SimControl`] (the
//! server holds the same control; in-process runs pass it here). On a real cell a person does
//! them, and a [`Technician`] that asks them at a terminal would implement the same trait.
//! Guiding the part is not here: the scenario does it through the API's virtual hand.

use crate::ScenarioError;
use featherlift_cell::sim::{LoadSlot, MountedLoad, SimControl, SimControlError};

/// Physical acts in the cell.
pub trait Technician: Send + Sync {
    /// Takes the payload off the fixture (out of the cell).
    fn remove_payload(&self) -> Result<(), ScenarioError>;
    /// Clamps the payload onto the fixture.
    fn mount_payload(&self) -> Result<(), ScenarioError>;
    /// Fastens the part to the structure. Refused unless the part is seated on its pins.
    fn fasten(&self) -> Result<(), ScenarioError>;
    /// Opens the fixture's clamps (the fastened part stays on the structure).
    fn release_clamps(&self) -> Result<(), ScenarioError>;
    /// The part sits on its locating pins, ready for the fasteners (as the technician sees it).
    fn part_seated(&self) -> bool;
    /// The part is fastened to the structure (as the technician sees it).
    fn part_fastened(&self) -> bool;
    /// The part is still on the arm.
    fn part_on_arm(&self) -> bool;
}

/// The technician of the simulated cell.
#[derive(Debug, Clone)]
pub struct SimTechnician {
    sim: SimControl,
    payload: MountedLoad,
}

impl SimTechnician {
    /// Acts on `sim`; `payload` is the part as it is clamped on the fixture.
    pub fn new(sim: SimControl, payload: MountedLoad) -> SimTechnician {
        SimTechnician { sim, payload }
    }

    /// Waits (up to 0.5 s wall time) until the simulation shows `pred` of its ground truth.
    fn settle(
        &self,
        what: &str,
        pred: impl Fn(&featherlift_cell::sim::SimTruth) -> bool,
    ) -> Result<(), ScenarioError> {
        let start = std::time::Instant::now();
        while !pred(&self.sim.truth()) {
            if start.elapsed() > std::time::Duration::from_millis(500) {
                return Err(ScenarioError::Technician(format!(
                    "the simulated cell did not show {what} within 0.5 s"
                )));
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        Ok(())
    }
}

fn refused(e: SimControlError) -> ScenarioError {
    ScenarioError::Technician(e.to_string())
}

impl Technician for SimTechnician {
    fn remove_payload(&self) -> Result<(), ScenarioError> {
        self.sim.unmount(LoadSlot::Payload);
        self.settle("the payload removed", |t| !t.payload_on_arm)
    }

    fn mount_payload(&self) -> Result<(), ScenarioError> {
        self.sim.mount(LoadSlot::Payload, self.payload.clone());
        self.settle("the payload clamped on", |t| t.payload_on_arm)
    }

    fn fasten(&self) -> Result<(), ScenarioError> {
        self.sim.fasten().map_err(refused)?;
        self.settle("the part fastened", |t| t.fastened)
    }

    fn release_clamps(&self) -> Result<(), ScenarioError> {
        self.sim.release_payload();
        self.settle("the clamps open", |t| !t.payload_on_arm)
    }

    fn part_seated(&self) -> bool {
        self.sim.truth().seated
    }

    fn part_fastened(&self) -> bool {
        self.sim.truth().fastened
    }

    fn part_on_arm(&self) -> bool {
        self.sim.truth().payload_on_arm
    }
}
