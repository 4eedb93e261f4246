//! Answering commands: each one is checked against the current mode and conditions, then either
//! takes effect at once (this cycle) or is refused with a reason and changes nothing.
//!
//! Called by the cell loop between reading the sensor and stepping the controller, so a command
//! sees the same state the cycle's motion will. No allocation: the reasons are plain data.

use super::api::{CommandAck, FixedCommand, PosePlan};
use super::controller::{Controller, Mode};
use super::events::ExitCause;
use super::plausibility::DeclaredMass;
use super::refusal::Refused;
use super::sequences::{CalibrationRun, VerificationRun};
use super::snapshot::{
    CalibrationPhase, CalibrationStage, GuidingSubMode, MountedLoads, StopCause, UnloadPhase,
};
use super::supervisor::EnablingError;
use featherlift_core::filter::{DeadBand, DeadBandSettings, LowPass};
use featherlift_core::follow::{AxisLocks, FollowLaw, MotionLimits, TwistLimiter};
use featherlift_core::{Thresholds, Wrench};

impl Controller {
    /// Applies one validated command.
    pub(crate) fn handle(&mut self, command: FixedCommand) -> Result<CommandAck, Refused> {
        self.counters.commands += 1;
        let result = self.dispatch(command);
        if result.is_err() {
            self.counters.refusals += 1;
        }
        result.map(|()| CommandAck { mode: self.mode() })
    }

    fn dispatch(&mut self, command: FixedCommand) -> Result<(), Refused> {
        use FixedCommand as F;
        match command {
            F::ProtectiveStop => {
                self.request_stop();
                Ok(())
            }
            F::ResetStop => self.reset_stop(),
            F::AcquireEnable { holder_id } => {
                self.not_latched()?;
                self.pose_agrees()?;
                self.enabling
                    .acquire(holder_id, self.now_ns)
                    .map_err(enabling_refusal)
            }
            F::EnablingHeartbeat { holder_id } => self
                .enabling
                .heartbeat(holder_id, self.now_ns)
                .map_err(enabling_refusal),
            F::ReleaseEnable { holder_id } => self
                .enabling
                .release(holder_id, self.now_ns)
                .map_err(enabling_refusal),
            F::StartCalibration { stage, plan } => self.start_calibration(stage, plan),
            F::AcceptCalibration => self.decide_calibration(true),
            F::RejectCalibration => self.decide_calibration(false),
            F::StartVerification => {
                self.idle_and_fresh("start_verification")?;
                self.book.fits_valid(&self.thresholds)?;
                self.check_load_plausibility()?;
                self.mode = Mode::Verifying(VerificationRun {
                    sum_in_tool: Wrench::ZERO,
                    count: 0,
                });
                Ok(())
            }
            F::StartGuiding {
                sub_mode,
                speed_scale,
            } => self.start_guiding(sub_mode, speed_scale),
            F::StopGuiding => match self.mode {
                Mode::Guiding { .. } => {
                    self.leave(
                        Mode::Idle,
                        ExitCause::Commanded {
                            command: "stop_guiding",
                        },
                    );
                    Ok(())
                }
                _ => Err(self.wrong_mode("stop_guiding", "HandGuiding")),
            },
            F::StartUnload { duration_s } => self.start_unload(duration_s),
            F::PauseUnload => {
                self.unload_phase("pause_unload", UnloadPhase::Ramping, UnloadPhase::Paused)
            }
            F::ResumeUnload => {
                self.unload_phase("resume_unload", UnloadPhase::Paused, UnloadPhase::Ramping)
            }
            F::AbortUnload => self.abort_unload(),
            F::Retare => self.retare(),
            F::SetThresholds(thresholds) => self.set_thresholds(thresholds),
            F::SetLoads { fixture, payload } => self.set_loads(
                MountedLoads {
                    fixture: fixture.map(|l| l.id),
                    payload: payload.map(|l| l.id),
                },
                DeclaredMass {
                    fixture_kg: fixture.map_or(0.0, |l| l.mass_kg),
                    payload_kg: payload.map_or(0.0, |l| l.mass_kg),
                },
            ),
            F::SetCarriedShapes(shapes) => self.set_carried_shapes(shapes),
            F::SetLoadInertia {
                inertia_at_com_in_sensor,
            } => {
                if self.mode.is_active() {
                    return Err(self.wrong_mode(
                        "set_load_inertia",
                        "Idle, ProtectiveStop, Fault or Disconnected",
                    ));
                }
                self.load_inertia_at_com_in_sensor = inertia_at_com_in_sensor;
                Ok(())
            }
            F::ConfirmFastened => {
                self.idle_and_fresh("confirm_fastened")?;
                if self.book.mounted.payload.is_none() {
                    return Err(Refused::NoPayloadWeight);
                }
                self.fastened = true;
                Ok(())
            }
        }
    }

    fn request_stop(&mut self) {
        if let Mode::Disconnected = self.mode {
            // Nothing moves yet; latch anyway so the first state finds the stop.
            self.mode = Mode::Stopped(StopCause::Requested);
            self.last_stop = Some(StopCause::Requested);
            self.counters.protective_stops += 1;
            self.enabling.revoke();
        } else {
            self.latch(StopCause::Requested);
        }
    }

    /// Re-arm only: the stop clears to Idle, the target restarts at the measured position, and
    /// nothing moves until a new sequence is started under a new enabling.
    fn reset_stop(&mut self) -> Result<(), Refused> {
        match self.mode {
            Mode::Stopped(_) | Mode::Faulted(_) => {}
            _ => return Err(Refused::NothingLatched),
        }
        if self.robot.is_none() || !self.robot_fresh {
            return Err(Refused::DataNotFresh { what: "robot" });
        }
        if !self.sensor_fresh {
            return Err(Refused::DataNotFresh {
                what: "force/torque sensor",
            });
        }
        self.pose_agrees()?;
        self.activate();
        self.deadband.reset();
        self.lowpass.reset();
        Ok(())
    }

    fn not_latched(&self) -> Result<(), Refused> {
        match self.mode {
            Mode::Stopped(cause) => Err(Refused::StopLatched { cause }),
            Mode::Faulted(cause) => Err(Refused::FaultLatched { cause }),
            _ => Ok(()),
        }
    }

    pub(crate) fn wrong_mode(&self, command: &'static str, allowed: &'static str) -> Refused {
        match self.not_latched() {
            Err(latched) => latched,
            Ok(()) => Refused::WrongMode {
                command,
                allowed,
                mode: self.mode(),
            },
        }
    }

    pub(crate) fn idle_and_fresh(&self, command: &'static str) -> Result<(), Refused> {
        if self.mode != Mode::Idle {
            return Err(self.wrong_mode(command, "Idle"));
        }
        if !self.robot_fresh {
            return Err(Refused::DataNotFresh { what: "robot" });
        }
        if !self.sensor_fresh {
            return Err(Refused::DataNotFresh {
                what: "force/torque sensor",
            });
        }
        Ok(())
    }

    fn start_calibration(
        &mut self,
        stage: CalibrationStage,
        plan: PosePlan,
    ) -> Result<(), Refused> {
        self.idle_and_fresh("start_calibration")?;
        let m = self.book.mounted;
        match stage {
            CalibrationStage::Offset if m.fixture.is_some() || m.payload.is_some() => {
                return Err(Refused::StageOrder {
                    needed: "bare sensor (no loads declared)",
                });
            }
            CalibrationStage::Fixture if m.fixture.is_none() || m.payload.is_some() => {
                return Err(Refused::StageOrder {
                    needed: "fixture only declared",
                });
            }
            CalibrationStage::Payload if m.payload.is_none() => {
                return Err(Refused::StageOrder {
                    needed: "payload declared",
                });
            }
            CalibrationStage::Payload if m.fixture.is_some() && !self.fixture_accepted() => {
                return Err(Refused::StageOrder { needed: "fixture" });
            }
            _ => {}
        }
        for index in 0..plan.count {
            self.admissible(&plan.joints[index], index)?;
        }
        self.check_load_plausibility()?;
        self.calibration_guard = self.new_calibration_guard();
        self.calibration_failure = None;
        self.book.pending = None;
        self.mode = Mode::Calibrating(CalibrationRun::new(stage, plan, self.now_ns));
        Ok(())
    }

    fn fixture_accepted(&self) -> bool {
        let fixture_only = MountedLoads {
            fixture: self.book.mounted.fixture,
            payload: None,
        };
        self.book.fixture.is_some_and(|f| f.loads == fixture_only)
    }

    fn decide_calibration(&mut self, accept: bool) -> Result<(), Refused> {
        let command = if accept {
            "accept_calibration"
        } else {
            "reject_calibration"
        };
        let Mode::Calibrating(run) = self.mode else {
            return Err(self.wrong_mode(command, "Calibrating (awaiting decision)"));
        };
        if run.phase != CalibrationPhase::AwaitingDecision {
            return Err(self.wrong_mode(command, "Calibrating (awaiting decision)"));
        }
        let pending = self.book.pending.ok_or(Refused::NothingPending)?;
        if accept {
            if !pending.summary.valid {
                return Err(Refused::CalibrationNotValid {
                    r: pending.summary.r,
                    sigma_n: pending.summary.sigma_n,
                });
            }
            self.book.accept_pending()?;
        } else {
            self.book.pending = None;
        }
        self.leave(Mode::Idle, ExitCause::Commanded { command });
        Ok(())
    }

    fn start_guiding(&mut self, sub_mode: GuidingSubMode, speed_scale: f64) -> Result<(), Refused> {
        match self.mode {
            Mode::Idle => self.idle_and_fresh("start_guiding")?,
            Mode::Guiding { .. } => {}
            _ => return Err(self.wrong_mode("start_guiding", "Idle or HandGuiding")),
        }
        if self.fastened {
            return Err(Refused::Fastened);
        }
        self.book.gate(&self.thresholds)?;
        if self.mode == Mode::Idle {
            self.check_load_plausibility()?;
        }
        let mut locks = self.thresholds.locks;
        if let GuidingSubMode::Locks(extra) = sub_mode {
            locks = combine_locks(locks, extra);
        }
        self.follow.set_locks(locks);
        if !matches!(self.mode, Mode::Guiding { .. }) {
            self.deadband.reset();
        }
        self.mode = Mode::Guiding {
            sub_mode,
            speed_scale,
        };
        Ok(())
    }

    /// Bumpless re-tare at verified standstill: the slow residual at rest goes into the offset.
    fn retare(&mut self) -> Result<(), Refused> {
        self.idle_and_fresh("retare")?;
        if !self.still_for(0.5) {
            return Err(Refused::NotAtStandstill {
                speed_m_per_s: self.twist.linear.norm(),
            });
        }
        let rest = self
            .estimates
            .rest_in_sensor
            .ok_or(Refused::ResidualNotVerified)?;
        let (force_n, torque_nm) = (rest.force.norm(), rest.torque.norm());
        let t = &self.thresholds;
        if !(force_n < t.force_min_n && torque_nm < t.torque_min_nm) {
            return Err(Refused::ResidualTooHigh {
                force_n,
                limit_n: t.force_min_n,
                torque_nm,
                limit_nm: t.torque_min_nm,
            });
        }
        self.book.offset_correction = self.book.offset_correction + rest;
        if let Some(residual) = self.book.residual.as_mut() {
            residual.wrench_in_tool =
                residual.wrench_in_tool - rest.transformed(&self.sensor_from_tool.inverse());
        }
        self.estimates.rest_in_sensor = None;
        self.lowpass.reset();
        Ok(())
    }

    fn set_thresholds(&mut self, thresholds: Thresholds) -> Result<(), Refused> {
        if self.mode.is_active() {
            return Err(self.wrong_mode(
                "set_thresholds",
                "Idle, ProtectiveStop, Fault or Disconnected",
            ));
        }
        // Validated by the handle already; keep the old filter if the cutoff were refused anyway.
        if let Ok(lowpass) = LowPass::new(thresholds.filter_cutoff_hz) {
            self.lowpass = lowpass;
        }
        self.thresholds = thresholds;
        self.follow = FollowLaw::new(&thresholds);
        self.limiter = TwistLimiter::new(MotionLimits::from(&thresholds));
        self.deadband = DeadBand::new(DeadBandSettings::from(&thresholds));
        self.twist = featherlift_core::Twist::ZERO;
        Ok(())
    }

    fn set_loads(&mut self, loads: MountedLoads, mass: DeclaredMass) -> Result<(), Refused> {
        match self.mode {
            Mode::Idle | Mode::Disconnected | Mode::Stopped(_) | Mode::Faulted(_) => {}
            Mode::Unloading(run) if run.phase == UnloadPhase::Complete => self.leave(
                Mode::Idle,
                ExitCause::Commanded {
                    command: "set_loads",
                },
            ),
            _ => return Err(self.wrong_mode("set_loads", "Idle (or unload complete)")),
        }
        self.book.set_mounted(loads);
        self.declared_mass = mass;
        self.fastened = false;
        self.load_inertia_at_com_in_sensor = nalgebra::Matrix3::zeros();
        Ok(())
    }
}

fn enabling_refusal(e: EnablingError) -> Refused {
    match e {
        EnablingError::HeldByOther { holder_id } => Refused::EnablingHeldByOther { holder_id },
        EnablingError::Expired { ago_ns } => Refused::EnablingExpired {
            ago_ms: ago_ns as f64 * 1e-6,
        },
        EnablingError::NotHeld => Refused::NotEnabled,
    }
}

fn combine_locks(base: AxisLocks, extra: AxisLocks) -> AxisLocks {
    // The sub-mode's locks replace the frame; the configured locks stay locked too.
    let or = |a: [bool; 3], b: [bool; 3]| [a[0] || b[0], a[1] || b[1], a[2] || b[2]];
    if base.frame == extra.frame {
        AxisLocks {
            frame: extra.frame,
            linear: or(base.linear, extra.linear),
            angular: or(base.angular, extra.angular),
        }
    } else {
        extra
    }
}
