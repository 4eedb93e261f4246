//! Seating the part: pressing it along the face's inward normal onto its locating pins and
//! down onto the mounting face, as a careful technician does: briskly through free space,
//! slowly where the pins meet their holes, steadily along the pins, and very gently in the
//! last millimetres, so the face is met softly; a continuous, rate-limited push all the way,
//! keeping the part centred over the pins until they are in their holes.
//!
//! Why so slow at the face: the face is stiff (the simulated contact is 2·10⁵ N/m per point)
//! and the follow law needs a few tens of milliseconds (filter, dead band fade, braking) to
//! stop once the contact cancels the push; the contact force grows by stiffness × speed in
//! that time. At 4.5 mm/s it passes Fmax. And a part a few thousandths of a degree off the
//! face's attitude touches at one corner first: on the 1500 mm panel that corner is 1.05 m
//! from the tool, so 4.8 N there is Mmax (5 N·m). At 0.65 mm/s the corner's force rises 4.3 N
//! in the ~35 ms the arm needs to stop, to 4.84 N·m against Mmax's 5 N·m: close enough that a
//! seating at that speed can end in a torque_limit stop. The last [`FACE_APPROACH_MM`] are
//! therefore made at [`FACE_SPEED_SCALE`], about 0.1 mm/s, where that overshoot stays near
//! 1 N·m.
//!
//! Data flow per look: telemetry pose ─▶ distance to the seated pose along the normal
//! ([`Plan::seated_tool_mm`]) and sideways ─▶ wanted speed from [`speed_for_gap`] ─▶ inverse
//! S-curve + learnt bias ─▶ [`Hand::push_towards`] ─▶ until the technician sees the part on its
//! pins and touching the face, flush ([`FLUSH_MM`]) or resting against it, never short of the
//! face out of contact (a part let go 0.3 mm short would be fastened in the air).

use crate::ScenarioError;
use crate::approach::Plan;
use crate::client::Api;
use crate::hand::{Bias, Hand, HandWindow, STEER_PERIOD, WALL_BACKSTOP_FACTOR, look};
use crate::technician::Technician;
use featherlift_protocol::telemetry::Mode;
use nalgebra::Vector3;
use serde_json::json;
use std::time::{Duration, Instant};

/// The gap to the seated pose under which the part sits flush on the face, mm (the face's
/// contact gives under the hand's push by some micrometres).
pub const FLUSH_MM: f64 = 0.05;
/// Resting against the face: touching it, within this of the seated pose (a part a few
/// hundredths of a degree off the face's attitude meets it first at one corner, and the
/// translation-only guiding does not turn it), mm.
pub const RESTING_WITHIN_MM: f64 = 0.5;
/// ... and without progress for this long on the cell's clock, s.
const RESTING_FOR_S: f64 = 1.0;
/// Sideways corrections are made over this time, s.
const CENTRING_TIME_S: f64 = 2.0;
/// The last stretch before the face, mm: the part goes the slowest here (the seated pose is
/// known to about a tenth of a millimetre; a part a few thousandths of a degree off the face's
/// attitude meets it at one corner first).
pub const FACE_APPROACH_MM: f64 = 0.6;
/// The guiding's speed scale for that stretch, as an operator turns the speed down for the
/// touch: the smallest push past the dead band then moves the part about a tenth of a
/// millimetre per second, however the push wavers by a newton.
pub const FACE_SPEED_SCALE: f64 = 0.02;

/// The wanted pressing speed (m/s) at `gap_mm` from the seated pose along the normal, with
/// pins standing `pin_length_mm` proud of the face (None: no pins); the last
/// [`FACE_APPROACH_MM`] are made at [`FACE_SPEED_SCALE`].
pub fn speed_for_gap(gap_mm: f64, pin_length_mm: Option<f64>) -> f64 {
    let mm_per_s = match pin_length_mm {
        _ if gap_mm < FACE_APPROACH_MM => 0.08,
        _ if gap_mm < 2.0 => 0.4,
        Some(pin) if gap_mm < pin - 2.0 => 2.5,
        Some(pin) if gap_mm < pin + 3.0 => 1.0,
        _ => 4.0,
    };
    mm_per_s / 1000.0
}

/// Where nothing is met along the press: above the pins' tips (with a margin) and along the
/// pins inside their holes, short of the face.
fn free_zone(gap_mm: f64, pin_length_mm: Option<f64>) -> bool {
    match pin_length_mm {
        Some(pin) => gap_mm > pin + 3.0 || (gap_mm > 2.0 && gap_mm < pin - 2.0),
        None => gap_mm > 2.0,
    }
}

/// What the seating ended with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seated {
    /// The remaining gap along the normal, mm.
    pub gap_mm: f64,
    /// The remaining offset sideways, mm.
    pub sideways_mm: f64,
    /// How long it took on the cell's clock, s.
    pub after_s: f64,
    /// When it ended on the cell's clock ([`crate::hand::cell_time_s`]), s.
    pub ended_cell_s: f64,
}

/// Presses the part of `plan` onto its pins and the face within `timeout` of the cell's time
/// (at most [`WALL_BACKSTOP_FACTOR`] times that in wall time), in guiding started at
/// `speed_scale`. Hands off at the end.
pub async fn seat(
    api: &Api,
    tech: &dyn Technician,
    plan: &Plan,
    window: &HandWindow,
    mut speed_scale: f64,
    timeout: Duration,
) -> Result<Seated, ScenarioError> {
    let start = Instant::now();
    let mut cell_start: Option<f64> = None;
    let press = plan.press_in_base;
    let seated_mm = plan.seated_tool_mm.translation.vector;
    let mut hand = Hand::new(plan.tool_point_in_payload_mm, window);
    let mut bias = Bias::default();
    let mut last: Option<(f64, f64, f64)> = None; // (gap mm, t s, speed m/s)
    let mut stalled_s = 0.0;
    loop {
        let frame = api.state().await?;
        let (position, _, t_s) = look(&frame)?;
        let to_seat = seated_mm - position;
        let gap_mm = to_seat.dot(&press);
        let sideways = to_seat - press * gap_mm;
        let seen = tech.look(api).await?;
        // On the face, pins in their holes: touching it with the gap closed, or resting
        // against it (touching, a second of the cell's time without progress, close to the
        // seated pose). A part that merely stalls short of the face (on a pin's side) is not
        // seated: it is fastened only where it sits.
        let resting = last.is_some_and(|(_, _, speed)| speed.abs() < 2e-5)
            && gap_mm < RESTING_WITHIN_MM
            && stalled_s > RESTING_FOR_S;
        if seen.seated && seen.touching && (gap_mm <= FLUSH_MM || resting) {
            hand.let_go(api).await?;
            return Ok(Seated {
                gap_mm,
                sideways_mm: sideways.norm(),
                after_s: t_s - cell_start.unwrap_or(t_s),
                ended_cell_s: t_s,
            });
        }
        let cell_elapsed = t_s - *cell_start.get_or_insert(t_s);
        if cell_elapsed > timeout.as_secs_f64() || start.elapsed() > timeout * WALL_BACKSTOP_FACTOR
        {
            hand.let_go(api).await?;
            return Err(ScenarioError::Technician(format!(
                "the part did not seat within {} s: {gap_mm:.2} mm from the face, {:.3} mm sideways, pins {} ({})",
                timeout.as_secs(),
                sideways.norm(),
                if seen.seated {
                    "in their holes"
                } else {
                    "not in their holes"
                },
                crate::client::why(&frame)
            )));
        }
        if gap_mm < FACE_APPROACH_MM && speed_scale > FACE_SPEED_SCALE {
            // Turned down once for the touch (the part already moves at the last stretch's
            // pace, so the change asks only a small deceleration).
            speed_scale = FACE_SPEED_SCALE;
            let body =
                json!({ "sub_mode": { "kind": "translation_only" }, "speed_scale": speed_scale });
            api.post_idempotent("/api/guiding/start", Some(body), move |f| {
                matches!(f.mode, Mode::HandGuiding { speed_scale: s, .. } if (s - FACE_SPEED_SCALE).abs() < 1e-9)
            })
            .await?;
        }
        let wanted = speed_for_gap(gap_mm, plan.pin_length_mm);
        let dt_s = match last {
            Some((g0, t0, v0)) if t_s > t0 => {
                let dt = t_s - t0;
                let v = (g0 - gap_mm) / 1000.0 / dt;
                let speed = v0 + (dt / 0.4).min(1.0) * (v - v0);
                // More push only where nothing is met: never against the pins' tips or the
                // face (in those zones a stalled part is in contact, and stays gently so).
                if hand.force_n.norm() >= window.force_floor_n
                    && free_zone(gap_mm, plan.pin_length_mm)
                {
                    bias.adapt(speed, wanted, dt, 1.0, 2.0);
                } else if !free_zone(gap_mm, plan.pin_length_mm) {
                    bias.value = bias.value.min(0.0);
                }
                if speed.abs() < 2e-5 {
                    stalled_s += dt;
                } else {
                    stalled_s = 0.0;
                }
                last = Some((gap_mm, t_s, speed));
                dt
            }
            Some(_) => 0.0,
            None => {
                last = Some((gap_mm, t_s, 0.0));
                STEER_PERIOD.as_secs_f64()
            }
        };
        let magnitude = (window.force_for_speed(wanted, speed_scale) + bias.value)
            .clamp(window.force_floor_n, window.force_cap_n);
        let force =
            press * magnitude + centring(sideways, gap_mm, wanted, plan.pin_length_mm) * magnitude;
        hand.push_towards(api, force, Vector3::zeros(), dt_s)
            .await?;
        tokio::time::sleep(STEER_PERIOD).await;
    }
}

/// The sideways part of the push, per unit of the press, that brings the part over the pins
/// while it is still above them (once they are in the holes, the pins centre it).
fn centring(
    sideways_mm: Vector3<f64>,
    gap_mm: f64,
    wanted_m_per_s: f64,
    pin_length_mm: Option<f64>,
) -> Vector3<f64> {
    let above_pins = pin_length_mm.is_some_and(|pin| gap_mm > pin + 0.5);
    let off = sideways_mm.norm();
    if !above_pins || off < 0.02 || wanted_m_per_s <= 0.0 {
        return Vector3::zeros();
    }
    let ratio = (off / 1000.0 / CENTRING_TIME_S / wanted_m_per_s).min(0.2);
    sideways_mm / off * ratio
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slow_where_the_pins_meet_the_holes_and_at_the_face() {
        let pin = Some(20.0);
        assert_eq!(speed_for_gap(40.0, pin), 0.004);
        assert_eq!(speed_for_gap(21.0, pin), 0.001);
        assert_eq!(speed_for_gap(10.0, pin), 0.0025);
        assert_eq!(speed_for_gap(1.0, pin), 0.0004);
        assert_eq!(speed_for_gap(0.3, pin), 0.00008);
        assert_eq!(speed_for_gap(10.0, None), 0.004);
    }

    #[test]
    fn centring_only_above_the_pins_and_bounded() {
        let off = Vector3::new(0.1, 0.0, 0.0);
        let c = centring(off, 30.0, 0.004, Some(20.0));
        assert!((c.x - 0.0125).abs() < 1e-12, "{c:?}");
        assert_eq!(centring(off, 15.0, 0.004, Some(20.0)), Vector3::zeros());
        assert!((centring(off * 100.0, 30.0, 0.004, Some(20.0)).norm() - 0.2).abs() < 1e-12);
    }
}
