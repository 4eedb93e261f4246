//! The emulated controller's cycle, on its own thread.
//!
//! Every cycle (4 or 12 ms, deadline-scheduled): send `<Rob>` from the ephemeral socket (through
//! the fault knobs), then wait until the next cycle for a `<Sen>` whose IPOC matches. The cycle's
//! motion is computed as soon as the reply is taken, from its correction, or at the deadline from
//! the one held from the last on-time reply (HOLDON=1: a late cycle repeats it, which in relative
//! mode keeps adding the increment): check AXISCORRMON/POSCORRMON (break off), clamp like
//! AXISCORR/POSCORR (silently), move the plant. The next `<Rob>` reports where that left the arm;
//! a plant that produces force/torque samples along the way (the simulated cell) has them from
//! the start of the cycle, so the Net F/T box streams them as they happen instead of a cycle
//! late. No match in time is a late reply; `Timeout` late replies (consecutive by default) break
//! off with RSITimeout, like KSS29002. A `Stop` of 1 ends the session. The handle may swap the
//! fault knobs or order a loss burst while it runs; both take effect at the next cycle.

use super::config::RsiFaults;
use super::config::{KukaEmulatorConfig, LateCounting};
use super::plant::RobotPlant;
use super::stats::{BreakOff, KukaStats};
use crate::faults::{FaultDraws, PacketFate, fault_rng};
use crate::lockstep::Lockstep;
use featherlift_cell::drivers::rsi::codec::{RobStyle, SenLayout, decode_sen, encode_rob};
use featherlift_cell::drivers::rsi::{CorrectionMode, CorrectionSpace, RobFrame};
use featherlift_core::frames::KukaFrame;
use rand_chacha::ChaCha8Rng;
use std::io;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod lockstep_cycles;

/// State shared between the controller thread and its handle.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub(crate) stats: Mutex<KukaStats>,
    pub(crate) shutdown: AtomicBool,
    /// New fault knobs, taken at the start of the next cycle.
    pub(crate) faults: Mutex<Option<RsiFaults>>,
    /// `<Rob>` datagrams still to drop in a burst.
    pub(crate) lose_next: AtomicU64,
}

impl Shared {
    pub(crate) fn update(&self, f: impl FnOnce(&mut KukaStats)) {
        if let Ok(mut s) = self.stats.lock() {
            f(&mut s);
        }
    }
}

/// The running controller.
pub(crate) struct Controller {
    config: KukaEmulatorConfig,
    socket: UdpSocket,
    plant: Box<dyn RobotPlant>,
    shared: Arc<Shared>,
    rng: ChaCha8Rng,
    setpoint_deg: [f64; 6],
    setpoint_pose: Option<KukaFrame>,
    measured_deg: [f64; 6],
    held: [f64; 6],
    total: [f64; 6],
    ipoc: u64,
    last_fresh_ipoc: Option<u64>,
    last_stale_ipoc: Option<u64>,
    late_consecutive: u64,
    late_total: u64,
    send_buf: Vec<u8>,
    reorder_buf: Option<Vec<u8>>,
    recv_buf: Vec<u8>,
    /// Steps the cycles with the cell on one virtual clock ([`crate::lockstep`]) instead of the
    /// wall clock's deadlines.
    lockstep: Option<Arc<Lockstep>>,
}

/// A cycle's `<Rob>`, encoded in the send buffer, with what the fault knobs drew for it.
struct PreparedRob {
    len: usize,
    stale: bool,
    delay: Duration,
}

fn clamp6(v: &[f64; 6], lo: &[f64; 6], hi: &[f64; 6]) -> ([f64; 6], bool) {
    let out: [f64; 6] = std::array::from_fn(|i| v[i].clamp(lo[i], hi[i]));
    (out, out != *v)
}

impl Controller {
    pub(crate) fn new(
        config: KukaEmulatorConfig,
        socket: UdpSocket,
        plant: Box<dyn RobotPlant>,
        shared: Arc<Shared>,
        lockstep: Option<Arc<Lockstep>>,
    ) -> Self {
        let setpoint_deg = plant.setpoint_axes_deg();
        let setpoint_pose = plant.pose(&setpoint_deg);
        Self {
            rng: fault_rng(config.faults.packets.seed),
            ipoc: config.ipoc_start,
            last_fresh_ipoc: None,
            last_stale_ipoc: None,
            config,
            socket,
            plant,
            shared,
            setpoint_deg,
            setpoint_pose,
            measured_deg: setpoint_deg,
            held: [0.0; 6],
            total: [0.0; 6],
            late_consecutive: 0,
            late_total: 0,
            send_buf: vec![0u8; 4096],
            reorder_buf: None,
            recv_buf: vec![0u8; 65_536],
            lockstep,
        }
    }

    /// Runs until break-off, stop, `max_cycles` or shutdown.
    pub(crate) fn run(mut self) {
        let outcome = match self.lockstep.clone() {
            Some(lockstep) => self.cycles_in_lockstep(&lockstep),
            None => self.cycles(),
        };
        self.shared.update(|s| s.outcome = Some(outcome));
    }

    fn cycles(&mut self) -> BreakOff {
        if let Some(outcome) = self.open() {
            return outcome;
        }
        let cycle = Duration::from_millis(self.config.cycle_ms);
        let mut next = Instant::now();
        let mut count = 0u64;
        loop {
            if let Some(outcome) = self.before_cycle(count) {
                return outcome;
            }
            count += 1;
            let cycle_start = next;
            next += cycle;
            let sent_at = match self.send_cycle(cycle_start) {
                Ok((t, _)) => t,
                Err(e) => {
                    return BreakOff::Socket {
                        reason: e.to_string(),
                    };
                }
            };
            match self.await_reply(sent_at, next, cycle.as_secs_f64()) {
                Ok(Some(outcome)) => return outcome,
                Ok(None) => {}
                Err(e) => {
                    return BreakOff::Socket {
                        reason: e.to_string(),
                    };
                }
            }
            if let Some(outcome) = self.check_timeout() {
                return outcome;
            }
            self.ipoc += self.config.step();
            let now = Instant::now();
            self.note_overrun(now.saturating_duration_since(next.max(sent_at)));
            if now > next + cycle {
                next = now;
            }
        }
    }

    /// Readies the socket and sends the empty first frame if configured; `Some` if it broke.
    fn open(&mut self) -> Option<BreakOff> {
        let opened = self.socket.set_nonblocking(true).and_then(|()| {
            if self.config.empty_first_frame {
                self.socket
                    .send_to(b"<Rob Type=\"KUKA\"></Rob>", self.config.target)
                    .map(|_| ())
            } else {
                Ok(())
            }
        });
        opened.err().map(|e| BreakOff::Socket {
            reason: e.to_string(),
        })
    }

    /// Before cycle `count + 1`: shutdown or the last cycle end the session; new fault knobs
    /// take effect.
    fn before_cycle(&mut self, count: u64) -> Option<BreakOff> {
        if self.shared.shutdown.load(Ordering::Relaxed) {
            return Some(BreakOff::Shutdown);
        }
        if self.config.max_cycles.is_some_and(|m| count >= m) {
            return Some(BreakOff::Finished);
        }
        if let Some(faults) = self.shared.faults.lock().ok().and_then(|mut f| f.take()) {
            self.config.faults = faults;
        }
        None
    }

    /// Integrates the held correction, monitors, clamps and moves the plant.
    fn apply_correction(&mut self, dt_s: f64) -> Result<(), BreakOff> {
        let requested: [f64; 6] = match self.config.correction_mode {
            CorrectionMode::Absolute => self.held,
            CorrectionMode::Relative => std::array::from_fn(|i| self.total[i] + self.held[i]),
        };
        let (applied, clamped) = match self.config.correction_space {
            CorrectionSpace::Joint => {
                let c = &self.config;
                if let Some(axis) = (0..6).find(|&i| requested[i].abs() > c.axis_monitor_deg[i]) {
                    return Err(BreakOff::AxisCorrMon {
                        axis: axis + 1,
                        requested_deg: requested[axis],
                    });
                }
                clamp6(&requested, &c.axis_lower_deg, &c.axis_upper_deg)
            }
            CorrectionSpace::Cartesian => {
                let c = &self.config;
                let trans =
                    (requested[0].powi(2) + requested[1].powi(2) + requested[2].powi(2)).sqrt();
                let rot = requested[3..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if trans > c.pos_monitor[0] || rot > c.pos_monitor[1] {
                    return Err(BreakOff::PosCorrMon {
                        translation_mm: trans,
                        rotation_deg: rot,
                    });
                }
                let (p, r) = (c.pos_limit_mm, c.rot_limit_deg);
                clamp6(&requested, &[-p, -p, -p, -r, -r, -r], &[p, p, p, r, r, r])
            }
        };
        self.total = applied;
        let commanded: [f64; 6] = match self.config.correction_space {
            CorrectionSpace::Joint => std::array::from_fn(|i| self.setpoint_deg[i] + applied[i]),
            // The corrected RSol, reached through the axes (an unreachable one holds them).
            CorrectionSpace::Cartesian => self
                .setpoint_pose
                .and_then(|sol| {
                    let target = corrected_pose(&sol, &applied);
                    self.plant.axes_of(&target, &self.measured_deg)
                })
                .unwrap_or(self.measured_deg),
        };
        let measured = self.plant.step(&commanded, dt_s);
        self.measured_deg = measured;
        self.shared.update(|s| {
            s.cycles += 1;
            s.clamped_cycles += u64::from(clamped);
            s.applied_correction = applied;
            s.measured_axes_deg = measured;
        });
        Ok(())
    }

    fn frame(&self) -> RobFrame {
        let measured = self.measured_deg;
        // RIst is the pose of the measured axes, RSol the programmed one, in either space.
        let (measured_pose, setpoint_pose) = (self.plant.pose(&measured), self.setpoint_pose);
        let delay = match self.config.late_counting {
            LateCounting::Consecutive => self.late_consecutive,
            LateCounting::Cumulative => self.late_total,
        };
        RobFrame {
            ipoc: self.ipoc,
            measured_pose,
            setpoint_pose,
            measured_axes_deg: Some(measured),
            setpoint_axes_deg: Some(self.setpoint_deg),
            delay: Some(delay),
        }
    }

    /// Encodes and sends this cycle's `<Rob>` through the fault knobs, delayed from
    /// `cycle_start` as they say; returns when it was sent and whether it went out now with
    /// this cycle's IPOC (not lost, held back or stale).
    fn send_cycle(&mut self, cycle_start: Instant) -> io::Result<(Instant, bool)> {
        let prepared = self.prepare_cycle()?;
        let send_at = cycle_start + prepared.delay;
        if let Some(wait) = send_at.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let sent = self.transmit_cycle(&prepared)?;
        self.note_overrun(sent.0.saturating_duration_since(send_at));
        Ok(sent)
    }

    /// Encodes this cycle's `<Rob>` (a stale IPOC if the knobs draw one) and draws its delay.
    fn prepare_cycle(&mut self) -> io::Result<PreparedRob> {
        let faults = self.config.faults;
        let mut frame = self.frame();
        // A stale IPOC is older than every fresh one sent so far (none on the first cycle).
        let stale = self.rng.hit(faults.stale_ipoc_percent) && self.last_fresh_ipoc.is_some();
        match self.last_fresh_ipoc {
            Some(last) if stale => {
                frame.ipoc = last.saturating_sub(self.config.step());
                self.last_stale_ipoc = Some(frame.ipoc);
            }
            _ => self.last_fresh_ipoc = Some(frame.ipoc),
        }
        let style = RobStyle {
            decimals: self.config.precision,
            upper_case_type: self.config.simulator_style,
            pretty: self.config.simulator_style,
        };
        let len = encode_rob(&frame, &style, &mut self.send_buf)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
        let jitter = faults.jitter_us as f64 * self.rng.symmetric();
        let delay_us = (faults.delay_us as f64 + jitter).max(0.0);
        Ok(PreparedRob {
            len,
            stale,
            delay: Duration::from_micros(delay_us as u64),
        })
    }

    /// Sends the prepared `<Rob>` through the packet knobs (loss, duplicate, reorder, a loss
    /// burst); returns when it was sent and whether it went out now with this cycle's IPOC.
    fn transmit_cycle(&mut self, prepared: &PreparedRob) -> io::Result<(Instant, bool)> {
        let burst = self
            .shared
            .lose_next
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1))
            .is_ok();
        let fate = if burst {
            PacketFate::Lose
        } else {
            self.config.faults.packets.draw(&mut self.rng)
        };
        let target = self.config.target;
        let datagram = &self.send_buf[..prepared.len];
        let mut held_back = false;
        match fate {
            PacketFate::Lose => {}
            PacketFate::Reorder if self.reorder_buf.is_none() => {
                self.reorder_buf = Some(datagram.to_vec());
                held_back = true;
            }
            PacketFate::Duplicate => {
                self.socket.send_to(datagram, target)?;
                self.socket.send_to(datagram, target)?;
            }
            PacketFate::Send | PacketFate::Reorder => {
                self.socket.send_to(datagram, target)?;
            }
        }
        let sent_at = Instant::now();
        if !held_back && let Some(old) = self.reorder_buf.take() {
            self.socket.send_to(&old, target)?;
        }
        let stale = prepared.stale;
        self.shared.update(|s| {
            s.sent += u64::from(fate != PacketFate::Lose && !held_back);
            s.lost += u64::from(fate == PacketFate::Lose);
            s.duplicated += u64::from(fate == PacketFate::Duplicate);
            s.reordered += u64::from(held_back);
            s.stale_sent += u64::from(stale && fate != PacketFate::Lose);
        });
        Ok((sent_at, fate != PacketFate::Lose && !held_back && !stale))
    }

    /// Waits until `deadline` for the reply to this cycle and moves the plant over the cycle
    /// (`dt_s`) with its correction as soon as it arrives, or with the held one at the deadline.
    /// `Some` ends the session.
    fn await_reply(
        &mut self,
        sent_at: Instant,
        deadline: Instant,
        dt_s: f64,
    ) -> io::Result<Option<BreakOff>> {
        let mut answered = false;
        while let Some(remaining) = deadline
            .checked_duration_since(Instant::now())
            .filter(|d| !d.is_zero())
        {
            if !crate::wait::readable(&self.socket, remaining)? {
                break;
            }
            match self.take_reply(answered, sent_at)? {
                None => continue,
                Some(true) => return Ok(Some(BreakOff::Stopped)),
                Some(false) => answered = true,
            }
            if let Err(outcome) = self.apply_correction(dt_s) {
                return Ok(Some(outcome));
            }
        }
        if !answered && let Err(outcome) = self.apply_correction(dt_s) {
            return Ok(Some(outcome));
        }
        self.count_late(!answered);
        Ok(None)
    }

    /// Receives one datagram: `Some(stop)` when it is the first reply to this cycle's IPOC (its
    /// correction is then held), `None` for anything else (counted) or nothing.
    pub(super) fn take_reply(
        &mut self,
        answered: bool,
        sent_at: Instant,
    ) -> io::Result<Option<bool>> {
        let len = match self.socket.recv_from(&mut self.recv_buf) {
            Ok((len, _)) => len,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
            // ICMP port unreachable: nobody listens yet; that cycle is simply late.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => return Ok(None),
            Err(e) => return Err(e),
        };
        let received_at = Instant::now();
        let layout = SenLayout {
            tags: &self.config.tags,
            space: self.config.correction_space,
            decimals: 0,
        };
        let Ok(reply) = decode_sen(&self.recv_buf[..len], &layout) else {
            self.shared.update(|s| s.malformed_replies += 1);
            return Ok(None);
        };
        if answered || reply.ipoc != self.ipoc {
            let repeated = answered && reply.ipoc == self.ipoc;
            let to_stale = self.last_stale_ipoc == Some(reply.ipoc);
            self.shared.update(|s| {
                s.stale_replies += 1;
                s.repeated_replies += u64::from(repeated);
                s.replies_to_stale_ipoc += u64::from(to_stale);
            });
            return Ok(None);
        }
        if let Some(c) = reply.correction {
            self.held = c;
        }
        let latency = received_at.duration_since(sent_at).as_nanos() as u64;
        self.shared.update(|s| {
            s.replies_on_time += 1;
            s.latency.record(latency);
            s.last_correction = self.held;
        });
        Ok(Some(reply.stop == Some(true)))
    }

    /// Counts this cycle's reply as on time or late.
    pub(super) fn count_late(&mut self, late: bool) {
        if !late {
            self.late_consecutive = 0;
            return;
        }
        self.late_consecutive += 1;
        self.late_total += 1;
        let consecutive = self.late_consecutive;
        self.shared.update(|s| {
            s.late += 1;
            s.max_late_consecutive = s.max_late_consecutive.max(consecutive);
        });
    }

    /// Counts a cycle that ended `late` past its deadline (see [`KukaStats::overruns`]).
    fn note_overrun(&self, late: Duration) {
        let late_ns = u64::try_from(late.as_nanos()).unwrap_or(u64::MAX);
        if late_ns >= super::stats::OVERRUN_NS {
            self.shared.update(|s| {
                s.overruns += 1;
                s.longest_overrun_ns = s.longest_overrun_ns.max(late_ns);
            });
        }
    }

    fn check_timeout(&self) -> Option<BreakOff> {
        let count = match self.config.late_counting {
            LateCounting::Consecutive => self.late_consecutive,
            LateCounting::Cumulative => self.late_total,
        };
        (count >= u64::from(self.config.timeout_cycles)).then_some(BreakOff::RsiTimeout {
            late_replies: count,
        })
    }
}

/// `RSol` moved by a Cartesian correction: translation added, rotation applied in the base frame.
fn corrected_pose(sol: &KukaFrame, correction: &[f64; 6]) -> KukaFrame {
    let base = sol.to_isometry();
    let rotation =
        featherlift_core::rotation_from_abc_deg(correction[3], correction[4], correction[5]);
    let mut pose = base;
    pose.rotation = rotation * base.rotation;
    pose.translation.vector +=
        nalgebra::Vector3::new(correction[0], correction[1], correction[2]) * 1e-3;
    KukaFrame::from_isometry(&pose)
}
