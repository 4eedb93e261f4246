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
    /// The largest rate of change of the structure's support between two samples, N/s.
    pub max_support_rate_n_per_s: f64,
    /// The ramp's mean rate (weight / duration), N/s: a stress jump is many times this.
    pub mean_ramp_rate_n_per_s: f64,
    /// The largest change between two consecutive samples, N.
    pub max_support_step_n: f64,
}

impl UnloadSummary {
    /// From the samples of an unload of `part_weight_n` over `duration_s`; None when the
    /// samples carry no ground truth or no unload.
    pub fn from_samples(samples: &[Sample], part_weight_n: f64, duration_s: f64) -> Option<Self> {
        let during: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.mode == "unloading")
            .filter_map(|s| s.structure_support_n.map(|n| (s.t_s, n)))
            .collect();
        let &(_, last) = during.last()?;
        let (mut max_rate, mut max_step) = (0.0f64, 0.0f64);
        for pair in during.windows(2) {
            let [(t0, n0), (t1, n1)] = [pair[0], pair[1]];
            let step = (n1 - n0).abs();
            max_step = max_step.max(step);
            if t1 > t0 {
                max_rate = max_rate.max(step / (t1 - t0));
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
            counters: [0; 4],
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
    fn no_ground_truth_no_summary() {
        let mut s = sample(0.0, "unloading", 0.0);
        s.structure_support_n = None;
        assert!(UnloadSummary::from_samples(&[s], 1000.0, 4.0).is_none());
    }
}
