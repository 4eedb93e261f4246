//! The technician's hands-on acts that are not software commands: taking the payload off the
//! fixture for the fixture calibration, clamping it back on, turning the bolts once the part is
//! seated, opening the clamps after the unload; and what the technician sees of the part.
//!
//! Two technicians of the simulated cell implement [`Technician`]:
//! - [`HttpTechnician`]: over the server's simulation-only endpoints (`POST /api/sim/payload/
//!   remove|clamp`, `/api/sim/fasten`, `/api/sim/clamps/open`, and the `sim` flags of
//!   `GET /api/state`), with the operator's session and lease: drives a separately started
//!   server, nothing but HTTP;
//! - [`SimTechnician`]: directly on the in-process [`SimControl`] (the server holds the same
//!   control), for runs inside the server's process.
//!
//! On a real cell a person does these; a technician that asks them at a terminal would implement
//! the same trait. Guiding the part is not here: the scenario does it through the virtual hand.

use crate::ScenarioError;
use crate::client::Api;
use featherlift_cell::sim::{LoadSlot, MountedLoad, SimControl, SimControlError, SimTruth};
use futures_util::future::BoxFuture;
use std::time::Duration;

/// What the technician sees of the part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PartView {
    /// The part sits on its locating pins, ready for the fasteners.
    pub seated: bool,
    /// The part is fastened to the structure.
    pub fastened: bool,
    /// The part is still clamped on the arm's fixture.
    pub on_arm: bool,
    /// The part touches the structure somewhere (its face, a pin's tip or side).
    pub touching: bool,
}

/// A technician's act or look: done through the operator's session `op` where it needs one.
pub type Act<'a, T = ()> = BoxFuture<'a, Result<T, ScenarioError>>;

/// Physical acts in the cell.
pub trait Technician: Send + Sync {
    /// Takes the payload off the fixture (out of the cell).
    fn remove_payload<'a>(&'a self, op: &'a Api) -> Act<'a>;
    /// Clamps the payload onto the fixture.
    fn mount_payload<'a>(&'a self, op: &'a Api) -> Act<'a>;
    /// Fastens the part to the structure. Refused unless the part is seated on its pins.
    fn fasten<'a>(&'a self, op: &'a Api) -> Act<'a>;
    /// Opens the fixture's clamps (the fastened part stays on the structure).
    fn release_clamps<'a>(&'a self, op: &'a Api) -> Act<'a>;
    /// Looks at the part.
    fn look<'a>(&'a self, op: &'a Api) -> Act<'a, PartView>;
}

/// The technician of a simulated cell served over HTTP.
#[derive(Debug, Clone, Copy, Default)]
pub struct HttpTechnician;

impl HttpTechnician {
    /// Does the act; waits (up to 5 s) while the server answers that the arm is not yet at
    /// standstill, as a technician waits for the arm to settle.
    async fn act(op: &Api, path: &str) -> Result<(), ScenarioError> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            match op.post(path, None).await {
                Ok(_) => return Ok(()),
                Err(ScenarioError::Api { code, .. })
                    if code == "unsafe_while_moving" && tokio::time::Instant::now() < deadline =>
                {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(ScenarioError::Api { code, message, .. }) if code == "conflict" => {
                    return Err(ScenarioError::Technician(message));
                }
                Err(other) => return Err(other),
            }
        }
    }
}

impl Technician for HttpTechnician {
    fn remove_payload<'a>(&'a self, op: &'a Api) -> Act<'a> {
        Box::pin(Self::act(op, "/api/sim/payload/remove"))
    }

    fn mount_payload<'a>(&'a self, op: &'a Api) -> Act<'a> {
        Box::pin(Self::act(op, "/api/sim/payload/clamp"))
    }

    fn fasten<'a>(&'a self, op: &'a Api) -> Act<'a> {
        Box::pin(Self::act(op, "/api/sim/fasten"))
    }

    fn release_clamps<'a>(&'a self, op: &'a Api) -> Act<'a> {
        Box::pin(Self::act(op, "/api/sim/clamps/open"))
    }

    fn look<'a>(&'a self, op: &'a Api) -> Act<'a, PartView> {
        Box::pin(async move {
            let frame = op.state().await?;
            let sim = frame.sim.ok_or_else(|| {
                ScenarioError::Unexpected(
                    "the server's telemetry has no `sim` flags: not a simulated cell".into(),
                )
            })?;
            Ok(PartView {
                seated: sim.seated,
                fastened: sim.fastened,
                on_arm: sim.payload_on_arm,
                touching: sim.in_contact,
            })
        })
    }
}

/// The technician of the simulated cell in this process.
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

    /// The ground truth now.
    pub fn truth(&self) -> SimTruth {
        self.sim.truth()
    }

    /// Waits (up to 2 s wall time) until the simulation shows `pred` of its ground truth.
    async fn settle(&self, what: &str, pred: fn(&SimTruth) -> bool) -> Result<(), ScenarioError> {
        let start = std::time::Instant::now();
        while !pred(&self.sim.truth()) {
            if start.elapsed() > Duration::from_secs(2) {
                return Err(ScenarioError::Technician(format!(
                    "the simulated cell did not show {what} within 2 s"
                )));
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        Ok(())
    }
}

fn refused(e: SimControlError) -> ScenarioError {
    ScenarioError::Technician(e.to_string())
}

impl Technician for SimTechnician {
    fn remove_payload<'a>(&'a self, _op: &'a Api) -> Act<'a> {
        Box::pin(async move {
            self.sim.unmount(LoadSlot::Payload);
            self.settle("the payload removed", |t| !t.payload_on_arm)
                .await
        })
    }

    fn mount_payload<'a>(&'a self, _op: &'a Api) -> Act<'a> {
        Box::pin(async move {
            self.sim.mount(LoadSlot::Payload, self.payload.clone());
            self.settle("the payload clamped on", |t| t.payload_on_arm)
                .await
        })
    }

    fn fasten<'a>(&'a self, _op: &'a Api) -> Act<'a> {
        Box::pin(async move {
            self.sim.fasten().map_err(refused)?;
            self.settle("the part fastened", |t| t.fastened).await
        })
    }

    fn release_clamps<'a>(&'a self, _op: &'a Api) -> Act<'a> {
        Box::pin(async move {
            self.sim.release_payload();
            self.settle("the clamps open", |t| !t.payload_on_arm).await
        })
    }

    fn look<'a>(&'a self, _op: &'a Api) -> Act<'a, PartView> {
        Box::pin(async move {
            let t = self.sim.truth();
            Ok(PartView {
                seated: t.seated,
                fastened: t.fastened,
                on_arm: t.payload_on_arm,
                touching: t.in_contact,
            })
        })
    }
}
