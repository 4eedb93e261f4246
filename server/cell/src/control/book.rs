//! The calibration book: which fits are accepted, for which mounted loads, the pending fit, the
//! verified residual at rest and the re-tare correction; and the calibration gate built on it.
//!
//! The compensation model of the mounted loads comes from here every cycle. A fit belongs to
//! the loads that were mounted when it ran; declaring other loads makes the gate refuse until
//! a matching calibration is accepted and its residual at rest verified.

use super::fitting::FittedStage;
use super::refusal::Refused;
use super::snapshot::{CalibrationStage, MountedLoads};
use featherlift_core::{CompensationModel, LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Unit, Vector3};

/// The residual external wrench measured at rest by a verification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VerifiedResidual {
    pub(crate) loads: MountedLoads,
    pub(crate) wrench_in_tool: Wrench,
}

/// Accepted fits, the pending one, the verified residual.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CalibrationBook {
    pub(crate) mounted: MountedLoads,
    pub(crate) offset: Option<FittedStage>,
    pub(crate) fixture: Option<FittedStage>,
    pub(crate) payload: Option<FittedStage>,
    pub(crate) pending: Option<FittedStage>,
    pub(crate) residual: Option<VerifiedResidual>,
    /// Added to the fitted offset by re-tares since the last accept, sensor frame.
    pub(crate) offset_correction: Wrench,
}

impl CalibrationBook {
    /// The accepted stages that describe the mounted loads: (offset source, fixture, payload).
    fn stages(&self) -> Result<(FittedStage, Option<FittedStage>, Option<FittedStage>), Refused> {
        let m = self.mounted;
        let matches = |s: &Option<FittedStage>, loads: MountedLoads| s.filter(|f| f.loads == loads);
        match (m.fixture, m.payload) {
            (None, None) => matches(&self.offset, m)
                .map(|o| (o, None, None))
                .ok_or(Refused::CalibrationMissing),
            (Some(_), None) => {
                let fixture =
                    matches(&self.fixture, m).ok_or_else(|| self.missing_or_other(self.fixture))?;
                Ok((fixture, Some(fixture), None))
            }
            (_, Some(_)) => {
                let payload =
                    matches(&self.payload, m).ok_or_else(|| self.missing_or_other(self.payload))?;
                let fixture_loads = MountedLoads {
                    fixture: m.fixture,
                    payload: None,
                };
                let fixture = match m.fixture {
                    Some(_) => Some(
                        matches(&self.fixture, fixture_loads).ok_or(Refused::CalibrationMissing)?,
                    ),
                    None => None,
                };
                Ok((payload, fixture, Some(payload)))
            }
        }
    }

    fn missing_or_other(&self, slot: Option<FittedStage>) -> Refused {
        if slot.is_some() {
            Refused::CalibrationForOtherLoads
        } else {
            Refused::CalibrationMissing
        }
    }

    /// The compensation model of the mounted loads (offset, fixture + payload), if calibrated.
    pub(crate) fn model(
        &self,
        down_in_base: &Unit<Vector3<f64>>,
        sensor_from_tool: &Isometry3<f64>,
    ) -> Option<CompensationModel> {
        let (offset_source, fixture, payload) = self.stages().ok()?;
        let fixture_load = fixture.map_or(LoadParameters::NONE, |f| f.load);
        let load = payload.map_or(fixture_load, |p| fixture_load.combined(&p.load));
        Some(CompensationModel {
            offset_in_sensor: offset_source.offset_in_sensor + self.offset_correction,
            load,
            down_in_base: *down_in_base,
            sensor_from_tool: *sensor_from_tool,
        })
    }

    /// The model of the fixture alone with the current offset (gravity unload measures the
    /// payload's support against it).
    pub(crate) fn fixture_model(
        &self,
        down_in_base: &Unit<Vector3<f64>>,
        sensor_from_tool: &Isometry3<f64>,
    ) -> Option<CompensationModel> {
        let (offset_source, fixture, _) = self.stages().ok()?;
        Some(CompensationModel {
            offset_in_sensor: offset_source.offset_in_sensor + self.offset_correction,
            load: fixture.map_or(LoadParameters::NONE, |f| f.load),
            down_in_base: *down_in_base,
            sensor_from_tool: *sensor_from_tool,
        })
    }

    /// The accepted payload's weight, N.
    pub(crate) fn payload_weight_n(&self) -> Option<f64> {
        self.stages()
            .ok()
            .and_then(|(_, _, p)| p)
            .map(|p| p.load.weight_n())
    }

    /// True when the mounted loads have accepted fits that pass the validity rule.
    pub(crate) fn valid_for_mounted(&self) -> bool {
        self.stages().is_ok()
    }

    /// The calibration gate of guiding: a valid fit for the mounted loads, verified at rest with a
    /// residual below Fmin and Mmin. Validity is re-judged with the current thresholds.
    pub(crate) fn gate(&self, t: &Thresholds) -> Result<(), Refused> {
        self.fits_valid(t)?;
        let residual = self
            .residual
            .filter(|r| r.loads == self.mounted)
            .ok_or(Refused::ResidualNotVerified)?;
        let force_n = residual.wrench_in_tool.force.norm();
        let torque_nm = residual.wrench_in_tool.torque.norm();
        if !(force_n < t.force_min_n && torque_nm < t.torque_min_nm) {
            return Err(Refused::ResidualTooHigh {
                force_n,
                limit_n: t.force_min_n,
                torque_nm,
                limit_nm: t.torque_min_nm,
            });
        }
        Ok(())
    }

    /// The fits for the mounted loads exist and pass R ≥ R_min, sigma ≤ k·Fmin (k·Mmin).
    pub(crate) fn fits_valid(&self, t: &Thresholds) -> Result<(), Refused> {
        let (offset_source, fixture, payload) = self.stages()?;
        for stage in [Some(offset_source), fixture, payload]
            .into_iter()
            .flatten()
        {
            let s = stage.summary;
            let valid = if s.stage == CalibrationStage::Offset {
                s.offset_in_sensor.is_finite()
            } else {
                s.r >= t.fit_min_correlation
                    && s.sigma_n <= t.fit_sigma_factor_k * t.force_min_n
                    && s.sigma_nm <= t.fit_sigma_factor_k * t.torque_min_nm
            };
            if !valid {
                return Err(Refused::CalibrationNotValid {
                    r: s.r,
                    sigma_n: s.sigma_n,
                });
            }
        }
        Ok(())
    }

    /// Makes the pending fit active for its stage. A new fixture fit invalidates the payload fit
    /// (it was relative to the old one); every accept clears the verified residual and re-tare.
    pub(crate) fn accept_pending(&mut self) -> Result<(), Refused> {
        let pending = self.pending.take().ok_or(Refused::NothingPending)?;
        match pending.summary.stage {
            CalibrationStage::Offset => self.offset = Some(pending),
            CalibrationStage::Fixture => {
                self.fixture = Some(pending);
                self.payload = None;
            }
            CalibrationStage::Payload => self.payload = Some(pending),
        }
        self.residual = None;
        self.offset_correction = Wrench::ZERO;
        Ok(())
    }

    /// Declares other mounted loads: the verified residual no longer applies.
    pub(crate) fn set_mounted(&mut self, mounted: MountedLoads) {
        if mounted != self.mounted {
            self.residual = None;
        }
        self.mounted = mounted;
    }
}
