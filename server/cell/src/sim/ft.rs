//! The simulated F/T sensor's electronics: true wrench → + channel cross-talk → + drifting offset
//! → + Gaussian noise → saturation at full scale (status bit 17 + summary bit 31, as a Net F/T
//! reports it) → quantisation to the resolution (counts) → a latency of whole robot cycles
//! ([`SampleDelay`]). One call per sample, no allocation after construction.

use super::config::SensorConfig;
use featherlift_core::Wrench;
use nalgebra::Vector3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Net F/T status: error summary (bit 31).
pub const STATUS_ERROR_SUMMARY: u32 = crate::driver::WrenchSample::STATUS_ERROR_SUMMARY;
/// Net F/T status: transducer saturation / A/D error (bit 17).
pub const STATUS_SATURATION: u32 = crate::driver::WrenchSample::STATUS_SATURATION;

#[derive(Debug, Clone)]
pub(crate) struct FtElectronics {
    config: SensorConfig,
    /// The hall's temperature deviation (the random walk), K.
    ambient_k: f64,
    /// The sensor body's temperature deviation, which drives the offset drift, K.
    temperature_k: f64,
    /// A deterministic offset creep (test knob, see `SimControl::set_offset_creep`), per s.
    creep_per_s: Wrench,
    /// The offset the creep has added so far.
    creep: Wrench,
}

impl FtElectronics {
    pub fn new(config: SensorConfig) -> Self {
        Self {
            config,
            ambient_k: 0.0,
            temperature_k: 0.0,
            creep_per_s: Wrench::ZERO,
            creep: Wrench::ZERO,
        }
    }

    /// The true offset now, sensor frame.
    pub fn offset(&self) -> Wrench {
        self.config.initial_offset
            + self.config.drift.offset_per_kelvin * self.temperature_k
            + self.creep
    }

    /// From now on the offset creeps by `per_s` every second (sensor frame); zero stops it
    /// where it is.
    pub fn set_creep(&mut self, per_s: Wrench) {
        self.creep_per_s = per_s;
    }

    /// Advances the hall's temperature walk (exact Ornstein-Uhlenbeck step) and the sensor
    /// body's lag behind it by `dt` seconds.
    pub fn drift(&mut self, dt: f64, rng: &mut ChaCha8Rng) {
        self.creep = self.creep + self.creep_per_s * dt;
        let d = &self.config.drift;
        if d.temperature_std_k <= 0.0 {
            return;
        }
        let decay = (-dt / d.time_constant_s).exp();
        let n: f64 = rng.sample(StandardNormal);
        self.ambient_k =
            self.ambient_k * decay + d.temperature_std_k * (1.0 - decay * decay).sqrt() * n;
        self.temperature_k = if d.body_time_constant_s > 0.0 {
            let follow = 1.0 - (-dt / d.body_time_constant_s).exp();
            self.temperature_k + (self.ambient_k - self.temperature_k) * follow
        } else {
            self.ambient_k
        };
    }

    /// One reading of the true wrench `true_in_sensor`: (reading, status word).
    pub fn read(&self, true_in_sensor: &Wrench, rng: &mut ChaCha8Rng) -> (Wrench, u32) {
        let c = &self.config;
        let offset = self.offset();
        let mut status = 0;
        let mut channel = |value: f64, noise_std: f64, range: f64, resolution: f64| {
            let noisy = if noise_std > 0.0 {
                let n: f64 = rng.sample(StandardNormal);
                value + noise_std * n
            } else {
                value
            };
            if noisy.abs() > range || !noisy.is_finite() {
                status = STATUS_ERROR_SUMMARY | STATUS_SATURATION;
            }
            let clamped = if noisy.is_finite() {
                noisy.clamp(-range, range)
            } else {
                range
            };
            (clamped / resolution).round() * resolution
        };
        let seen = with_cross_talk(true_in_sensor, &c.cross_talk);
        let f = seen.force + offset.force;
        let t = seen.torque + offset.torque;
        let force = Vector3::new(
            channel(
                f.x,
                c.force_noise_std_n,
                c.force_range_n.x,
                c.force_resolution_n,
            ),
            channel(
                f.y,
                c.force_noise_std_n,
                c.force_range_n.y,
                c.force_resolution_n,
            ),
            channel(
                f.z,
                c.force_noise_std_n,
                c.force_range_n.z,
                c.force_resolution_n,
            ),
        );
        let torque = Vector3::new(
            channel(
                t.x,
                c.torque_noise_std_n_m,
                c.torque_range_n_m.x,
                c.torque_resolution_n_m,
            ),
            channel(
                t.y,
                c.torque_noise_std_n_m,
                c.torque_range_n_m.y,
                c.torque_resolution_n_m,
            ),
            channel(
                t.z,
                c.torque_noise_std_n_m,
                c.torque_range_n_m.z,
                c.torque_resolution_n_m,
            ),
        );
        (Wrench::new(force, torque), status)
    }
}

/// `w + C·w`: each channel picks up its fractions of the others.
fn with_cross_talk(w: &Wrench, cross_talk: &[[f64; 6]; 6]) -> Wrench {
    let v = w.to_array();
    let mut out = v;
    for (i, row) in cross_talk.iter().enumerate() {
        out[i] += row.iter().zip(&v).map(|(c, x)| c * x).sum::<f64>();
    }
    Wrench::from_array(out)
}

/// The sensor's latency: readings come out `len` samples after they were taken. Sized once; the
/// first reading fills the line (the sensor is at rest when the cell starts).
#[derive(Debug, Clone)]
pub(crate) struct SampleDelay {
    ring: Vec<(Wrench, u32)>,
    next: usize,
    filled: bool,
}

impl SampleDelay {
    /// A delay of `samples` readings (0: none).
    pub fn new(samples: usize) -> Self {
        Self {
            ring: vec![(Wrench::ZERO, 0); samples],
            next: 0,
            filled: false,
        }
    }

    /// Takes a reading in and gives the one taken `samples` readings ago.
    pub fn pass(&mut self, reading: (Wrench, u32)) -> (Wrench, u32) {
        if self.ring.is_empty() {
            return reading;
        }
        if !self.filled {
            self.ring.fill(reading);
            self.filled = true;
        }
        let out = std::mem::replace(&mut self.ring[self.next], reading);
        self.next = (self.next + 1) % self.ring.len();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn quantises_saturates_and_adds_the_offset() {
        let ft = FtElectronics::new(super::super::config::SensorConfig::omega191().noiseless());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (r, s) = ft.read(
            &Wrench::from_array([100.2, 0.0, -981.0, 10.0, 0.0, 0.0]),
            &mut rng,
        );
        assert_eq!(s, 0);
        // offset (12, -7.5, 25, 1.2, -0.8, 0.4) added, then rounded to 0.5 N / (5/24) N·m.
        assert_eq!(r.force, Vector3::new(112.0, -7.5, -956.0));
        assert!((r.torque.x - (11.2f64 / (5.0 / 24.0)).round() * 5.0 / 24.0).abs() < 1e-12);
        let (r, s) = ft.read(
            &Wrench::from_array([8000.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            &mut rng,
        );
        assert_eq!(s, 0x8002_0000);
        assert_eq!(r.force.x, 7200.0);
    }

    #[test]
    fn cross_talk_adds_fractions_of_the_other_channels() {
        let mut cfg = super::super::config::SensorConfig::omega191().noiseless();
        cfg.initial_offset = Wrench::ZERO;
        cfg.cross_talk[0][2] = 0.02; // Fx picks up 2 % of Fz
        let ft = FtElectronics::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (r, _) = ft.read(
            &Wrench::from_array([0.0, 0.0, -1000.0, 0.0, 0.0, 0.0]),
            &mut rng,
        );
        assert_eq!(r.force.x, -20.0);
        assert_eq!(r.force.z, -1000.0);
    }

    #[test]
    fn a_latency_delivers_each_reading_that_many_samples_later() {
        let mut delay = SampleDelay::new(3);
        let w = |x: f64| (Wrench::from_array([x, 0.0, 0.0, 0.0, 0.0, 0.0]), 0);
        let out: Vec<f64> = (1..=6).map(|k| delay.pass(w(k as f64)).0.force.x).collect();
        assert_eq!(out, [1.0, 1.0, 1.0, 1.0, 2.0, 3.0]);
        let mut none = SampleDelay::new(0);
        assert_eq!(none.pass(w(7.0)).0.force.x, 7.0);
    }

    #[test]
    fn drift_is_a_stationary_random_walk() {
        let mut cfg = super::super::config::SensorConfig::omega191();
        cfg.drift.time_constant_s = 10.0;
        cfg.drift.body_time_constant_s = 0.0;
        let mut ft = FtElectronics::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (mut sum2, n) = (0.0, 200_000);
        for _ in 0..n {
            ft.drift(0.01, &mut rng);
            sum2 += ft.temperature_k * ft.temperature_k;
        }
        let std = (sum2 / n as f64).sqrt();
        assert!((std - 0.5).abs() < 0.1, "stationary std {std}");
    }

    /// The body's lag smooths the drift: over 15 s the offset's temperature changes several
    /// times less than the walk itself does.
    #[test]
    fn the_sensor_body_smooths_the_drift() {
        let cfg = super::super::config::SensorConfig::omega191();
        let mut ft = FtElectronics::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut body2, mut walk2, mut windows) = (0.0, 0.0, 0);
        for _ in 0..400 {
            let (body, walk) = (ft.temperature_k, ft.ambient_k);
            for _ in 0..1500 {
                ft.drift(0.01, &mut rng);
            }
            if windows < 400 {
                body2 += (ft.temperature_k - body).powi(2);
                walk2 += (ft.ambient_k - walk).powi(2);
                windows += 1;
            }
        }
        let (body, walk) = (
            (body2 / windows as f64).sqrt(),
            (walk2 / windows as f64).sqrt(),
        );
        assert!(
            body < 0.4 * walk,
            "15 s changes: body {body:.4} K, walk {walk:.4} K"
        );
    }
}
