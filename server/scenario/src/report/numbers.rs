//! The numbers a run is judged by, from the telemetry samples: how the weight moved from the
//! arm to the structure during the gravity unload (simulation ground truth) and how long the
//! phases took.
//!
//! Data flow: [`Sample`]s (mode, support carried by structure and arm) ─▶ [`UnloadSummary`]
//! (final share, largest support rate against the ramp's mean rate) and [`Durations`].

use crate::recorder::Sample;

/// The gravity unload as the simulated structure felt it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UnloadSummary {
    /// The part's weight (fixture excluded), N: what the structure must carry at the end.
    pub part_weight_n: f64,
    /// What the structure carries at the end of the unload, N.
    pub final_structure_support_n: f64,
    /// `|final - weight| / weight`.
    pub final_error_fraction: f64,
    /// The largest rate of change of the structure's support over spans of at least 50 ms, N/s, on the
    /// cell's clock (the support and the cycle count come from the same cell snapshot; the
    /// frame's wall time is stamped later by the web side and its jitter would show as rate).
    pub max_support_rate_n_per_s: f64,
    /// The ramp's mean rate (weight / duration), N/s: a stress jump is many times this.
    pub mean_ramp_rate_n_per_s: f64,
    /// The largest change between two consecutive samples, N.
    pub max_support_step_n: f64,
}

/// The shortest span of the cell's clock a support rate is taken over, s: three telemetry frames
/// at 60 Hz. Over a single frame the cell's 4 ms clock steps alone make the interval 16 or 20 ms
/// (±12 %), and the contact's own ripple of a few newtons reads as a rate several times the
/// ramp's; a jump (the part let go at once) shows over this span as well, and in the step.
const RATE_SPAN_S: f64 = 0.05;

impl UnloadSummary {
    /// From the samples of an unload of `part_weight_n` over `duration_s`; None when the
    /// samples carry no ground truth or no unload.
    pub fn from_samples(samples: &[Sample], part_weight_n: f64, duration_s: f64) -> Option<Self> {
        let during: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.mode == "unloading")
            .filter_map(|s| s.structure_support_n.map(|n| (s.cell_time_s, n)))
            .collect();
        let &(_, last) = during.last()?;
        let max_step = during
            .windows(2)
            .map(|pair| (pair[1].1 - pair[0].1).abs())
            .fold(0.0f64, f64::max);
        let mut max_rate = 0.0f64;
        for (i, &(t0, n0)) in during.iter().enumerate() {
            // The rate over the first span of at least RATE_SPAN_S from each sample.
            if let Some(&(t1, n1)) = during[i + 1..].iter().find(|(t, _)| t - t0 >= RATE_SPAN_S) {
                max_rate = max_rate.max((n1 - n0).abs() / (t1 - t0));
            }
        }
        Some(UnloadSummary {
            part_weight_n,
            final_structure_support_n: last,
            final_error_fraction: (last - part_weight_n).abs() / part_weight_n,
            max_support_rate_n_per_s: max_rate,
            mean_ramp_rate_n_per_s: part_weight_n / duration_s,
            max_support_step_n: max_step,
        })
    }
}

/// Wall time of each phase, s (from the mode of the samples).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Durations {
    /// The whole recording (wall time).
    pub total_s: f64,
    /// The cell's clock over the recording (robot cycles × 4 ms): less than `total_s` when the
    /// simulated cell fell behind real time on a loaded machine.
    pub cell_s: f64,
    /// Calibrating and verifying.
    pub calibration_s: f64,
    /// Hand guiding (approach and seating).
    pub guiding_s: f64,
    /// Unloading.
    pub unload_s: f64,
}

impl Durations {
    /// Sums the time between consecutive samples by the mode of the first.
    pub fn from_samples(samples: &[Sample]) -> Durations {
        let mut d = Durations::default();
        for pair in samples.windows(2) {
            let dt = pair[1].t_s - pair[0].t_s;
            match pair[0].mode.as_str() {
                "calibrating" | "verifying" => d.calibration_s += dt,
                "hand_guiding" => d.guiding_s += dt,
                "unloading" => d.unload_s += dt,
                _ => {}
            }
        }
        (d.total_s, d.cell_s) = match (samples.first(), samples.last()) {
            (Some(a), Some(b)) => (b.t_s - a.t_s, b.cell_time_s - a.cell_time_s),
            _ => (0.0, 0.0),
        };
        d
    }
}

/// The seating onto the pins and the face, from the samples of its stretch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SeatingSummary {
    /// Its first and last sample on the run's time axis, s.
    pub from_t_s: f64,
    /// The last sample, s.
    pub to_t_s: f64,
    /// Its length on the cell's clock, s.
    pub cell_s: f64,
    /// Whether it ended with the part seated (false: it failed or was cut short).
    pub completed: bool,
    /// Largest filtered external force, N, and the commanded speed then, mm/s.
    pub peak_force_n: f64,
    /// The commanded speed at the filtered peak, mm/s.
    pub speed_at_peak_mm_per_s: f64,
    /// Largest unfiltered external force, N.
    pub peak_raw_force_n: f64,
    /// Largest filtered external torque, N·m (a part meeting the face at one corner first
    /// shows here: the corner's force times its lever).
    pub peak_torque_nm: f64,
    /// When the part first touched the structure (pin side, pin tip or face), s.
    pub first_contact_t_s: Option<f64>,
    /// When every pin was first in its hole, s.
    pub pins_in_t_s: Option<f64>,
}

impl SeatingSummary {
    /// The samples from cell time `window.0` to `window.1` (open-ended: to the last guiding
    /// sample after its start); None when none fall in it.
    pub fn from_samples(samples: &[Sample], window: (f64, f64)) -> Option<SeatingSummary> {
        let during: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.cell_time_s >= window.0 && s.cell_time_s <= window.1)
            .filter(|s| window.1.is_finite() || s.mode == "hand_guiding")
            .collect();
        let (first, last) = (during.first()?, during.last()?);
        let norm = |v: Option<[f64; 3]>| v.map_or(0.0, |[x, y, z]| (x * x + y * y + z * z).sqrt());
        let peak = during
            .iter()
            .max_by(|a, b| norm(a.external_force_n).total_cmp(&norm(b.external_force_n)))?;
        Some(SeatingSummary {
            from_t_s: first.t_s,
            to_t_s: last.t_s,
            cell_s: last.cell_time_s - first.cell_time_s,
            completed: window.1.is_finite(),
            peak_force_n: norm(peak.external_force_n),
            speed_at_peak_mm_per_s: peak.commanded_speed_mm_per_s,
            peak_raw_force_n: during
                .iter()
                .map(|s| norm(s.raw_external_force_n))
                .fold(0.0, f64::max),
            peak_torque_nm: during
                .iter()
                .map(|s| norm(s.external_torque_nm))
                .fold(0.0, f64::max),
            first_contact_t_s: during
                .iter()
                .find(|s| s.in_contact == Some(true))
                .map(|s| s.t_s),
            pins_in_t_s: during
                .iter()
                .find(|s| s.pins_engaged == Some(true))
                .map(|s| s.t_s),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, mode: &str, structure: f64) -> Sample {
        Sample {
            t_s,
            mode: mode.into(),
            external_force_n: None,
            external_torque_nm: None,
            raw_external_force_n: None,
            sensor_force_n: None,
            sensor_torque_nm: None,
            commanded_speed_mm_per_s: 0.0,
            cell_time_s: t_s,
            counters: [0; 6],
            in_contact: None,
            pins_engaged: None,
            tool_position_mm: None,
            tool_abc_deg: None,
            unload_target_n: None,
            unload_measured_n: None,
            structure_support_n: Some(structure),
            arm_support_n: Some(1000.0 - structure),
        }
    }

    #[test]
    fn a_smooth_ramp_has_its_mean_rate_and_a_jump_shows() {
        let ramp: Vec<Sample> = (0..=40)
            .map(|i| sample(f64::from(i) * 0.1, "unloading", f64::from(i) * 25.0))
            .collect();
        let s = UnloadSummary::from_samples(&ramp, 1000.0, 4.0).expect("unload");
        assert!((s.max_support_rate_n_per_s - 250.0).abs() < 1e-6);
        assert!(s.final_error_fraction < 1e-9);
        let mut jump = ramp.clone();
        jump[20].structure_support_n = Some(900.0);
        let j = UnloadSummary::from_samples(&jump, 1000.0, 4.0).expect("unload");
        assert!(j.max_support_step_n > 350.0, "{j:?}");
        let d = Durations::from_samples(&ramp);
        assert!((d.unload_s - 4.0).abs() < 1e-9 && (d.total_s - 4.0).abs() < 1e-9);
    }

    #[test]
    fn the_support_rate_is_measured_on_the_cells_clock_not_the_frames_wall_stamp() {
        // A 250 N/s ramp sampled every 20 ms of the cell's clock; every other frame is stamped
        // 6 ms late by the web side (as a loaded machine does), so on the wall clock some pairs
        // look 14 ms apart for 20 ms worth of ramp (357 N/s).
        let ramp: Vec<Sample> = (0..=200)
            .map(|i| {
                let mut s = sample(0.0, "unloading", f64::from(i) * 5.0);
                s.cell_time_s = f64::from(i) * 0.02;
                s.t_s = s.cell_time_s + if i % 2 == 1 { 0.006 } else { 0.0 };
                s
            })
            .collect();
        let s = UnloadSummary::from_samples(&ramp, 1000.0, 4.0).expect("unload");
        assert!(
            (s.max_support_rate_n_per_s - 250.0).abs() < 1e-6,
            "{}",
            s.max_support_rate_n_per_s
        );
    }

    #[test]
    fn a_frame_of_contact_ripple_is_no_jump_and_a_let_go_is() {
        // A 75 N/s ramp at 60 Hz on the cell's 4 ms clock; one frame carries 3.7 N instead of
        // 1.25 N (a frame rate of 230 N/s), then the ramp goes on.
        let ramp: Vec<Sample> = (0..=360)
            .map(|i| {
                let t = (f64::from(i) / 60.0 / 0.004).round() * 0.004;
                let ripple = if i >= 100 { 2.45 } else { 0.0 };
                let mut s = sample(t, "unloading", 75.0 * t + ripple);
                s.cell_time_s = t;
                s
            })
            .collect();
        let s = UnloadSummary::from_samples(&ramp, 450.0, 6.0).expect("unload");
        assert!(s.max_support_rate_n_per_s < 3.0 * 75.0, "{s:?}");
        // The part let go at once: 200 N in one frame.
        let mut jump = ramp.clone();
        for s in &mut jump[200..] {
            s.structure_support_n = s.structure_support_n.map(|n| n + 200.0);
        }
        let s = UnloadSummary::from_samples(&jump, 450.0, 6.0).expect("unload");
        assert!(s.max_support_rate_n_per_s > 3.0 * 75.0, "{s:?}");
    }

    #[test]
    fn the_seating_window_picks_its_peak_and_firsts() {
        let mut run: Vec<Sample> = (0..50)
            .map(|i| {
                let mut s = sample(f64::from(i) * 0.1, "hand_guiding", 0.0);
                s.external_force_n = Some([0.0, 0.0, 12.0]);
                s.raw_external_force_n = Some([0.0, 0.0, 13.0]);
                s.in_contact = Some(i >= 30);
                s.pins_engaged = Some(i >= 25);
                s
            })
            .collect();
        run[10].external_force_n = Some([0.0, 40.0, 0.0]); // before the window
        run[35].external_force_n = Some([0.0, 3.0, 20.0]);
        run[35].commanded_speed_mm_per_s = 0.7;
        run[36].external_torque_nm = Some([3.0, 4.0, 0.0]);
        let s = SeatingSummary::from_samples(&run, (2.0, 4.0)).expect("in the window");
        assert!((s.peak_force_n - 409f64.sqrt()).abs() < 1e-9, "{s:?}");
        assert_eq!(s.speed_at_peak_mm_per_s, 0.7);
        assert_eq!(s.peak_raw_force_n, 13.0);
        assert_eq!(s.peak_torque_nm, 5.0);
        assert!((s.first_contact_t_s.unwrap() - 3.0).abs() < 1e-9);
        assert!((s.pins_in_t_s.unwrap() - 2.5).abs() < 1e-9);
        assert!(s.completed && (s.from_t_s - 2.0).abs() < 1e-9 && (s.to_t_s - 4.0).abs() < 1e-9);
        // Open-ended (the seating failed): to the last guiding sample.
        run[45].mode = "protective_stop".into();
        let open = SeatingSummary::from_samples(&run, (2.0, f64::INFINITY)).expect("open");
        assert!(
            !open.completed && (open.to_t_s - 4.9).abs() < 1e-9,
            "{open:?}"
        );
        assert!(SeatingSummary::from_samples(&run, (10.0, 11.0)).is_none());
    }

    #[test]
    fn no_ground_truth_no_summary() {
        let mut s = sample(0.0, "unloading", 0.0);
        s.structure_support_n = None;
        assert!(UnloadSummary::from_samples(&[s], 1000.0, 4.0).is_none());
    }
}
