//! Synthetic ground truth for the core's tests: an Omega191-like sensor carrying a known fixture
//! and payload, read at chosen or random orientations.
//!
//! The sensor adds a constant offset, then Gaussian noise of one resolution step per raw sample,
//! then quantises to its resolution (1/2 N, 5/24 N·m), as an ATI Omega191 does. A still pose is
//! read as the mean of `raw_per_pose` raw samples (the cell averages at a still pose).

#![allow(dead_code)]

pub mod cycle_load;
pub mod kr300;

use featherlift_core::calibration::{CalibrationOptions, CalibrationSample};
use featherlift_core::{LoadParameters, Thresholds, Wrench};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Force resolution of the Omega191, N.
pub const FORCE_RESOLUTION_N: f64 = 0.5;
/// Torque resolution of the Omega191, N·m.
pub const TORQUE_RESOLUTION_NM: f64 = 5.0 / 24.0;

/// A simulated sensor with what hangs on it.
#[derive(Debug, Clone)]
pub struct Omega191 {
    /// True offset, sensor frame.
    pub offset: Wrench,
    /// True fixture.
    pub fixture: LoadParameters,
    /// True payload (mass 0 when not attached).
    pub payload: LoadParameters,
    /// True gravity direction, base frame.
    pub down_in_base: Unit<Vector3<f64>>,
    /// Noise standard deviation per raw sample, in resolution steps.
    pub noise_steps: f64,
    /// Raw samples averaged per still pose.
    pub raw_per_pose: usize,
    /// The random source.
    pub rng: ChaCha8Rng,
}

impl Omega191 {
    /// Offset of a few tens of newtons and a few N·m, fixture of `fixture_kg`, no payload yet.
    pub fn new(seed: u64, fixture_kg: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let offset = Wrench::new(uniform_vec(&mut rng, 40.0), uniform_vec(&mut rng, 4.0));
        let fixture = LoadParameters {
            mass_kg: fixture_kg,
            com_in_sensor: Vector3::new(0.0, 0.0, 0.08) + uniform_vec(&mut rng, 0.02),
        };
        Self {
            offset,
            fixture,
            payload: LoadParameters::NONE,
            down_in_base: -Vector3::z_axis(),
            noise_steps: 1.0,
            raw_per_pose: 64,
            rng,
        }
    }

    /// Attaches a payload of `mass_kg` with a random centre of mass up to `max_com_m` from the
    /// sensor origin (and at least 0.1 m below the flange along sensor Z).
    pub fn with_payload(mut self, mass_kg: f64, max_com_m: f64) -> Self {
        let mut c = uniform_vec(&mut self.rng, max_com_m);
        c.z = 0.1 + self.rng.random_range(0.0..(max_com_m - 0.1).max(0.0));
        if c.norm() > max_com_m {
            c *= max_com_m / c.norm();
        }
        self.payload = LoadParameters {
            mass_kg,
            com_in_sensor: c,
        };
        self
    }

    /// Everything on the sensor.
    pub fn total(&self) -> LoadParameters {
        self.fixture.combined(&self.payload)
    }

    /// The true noiseless reading at this orientation plus an external wrench (sensor frame).
    pub fn true_reading(
        &self,
        base_from_sensor: &UnitQuaternion<f64>,
        external_in_sensor: &Wrench,
    ) -> Wrench {
        let down = base_from_sensor.inverse_transform_vector(&self.down_in_base);
        self.offset
            + self.fixture.gravity_wrench_in_sensor(&down)
            + self.payload.gravity_wrench_in_sensor(&down)
            + *external_in_sensor
    }

    /// One raw, noisy, quantised sample.
    pub fn raw(
        &mut self,
        base_from_sensor: &UnitQuaternion<f64>,
        external_in_sensor: &Wrench,
    ) -> Wrench {
        let w = self.true_reading(base_from_sensor, external_in_sensor);
        let (fr, tr, k) = (FORCE_RESOLUTION_N, TORQUE_RESOLUTION_NM, self.noise_steps);
        let f = w
            .force
            .map(|v| quantise(v + k * fr * normal(&mut self.rng), fr));
        let t = w
            .torque
            .map(|v| quantise(v + k * tr * normal(&mut self.rng), tr));
        Wrench::new(f, t)
    }

    /// The mean of `n` raw samples.
    pub fn averaged(
        &mut self,
        base_from_sensor: &UnitQuaternion<f64>,
        external_in_sensor: &Wrench,
        n: usize,
    ) -> Wrench {
        let mut sum = Wrench::ZERO;
        for _ in 0..n {
            sum = sum + self.raw(base_from_sensor, external_in_sensor);
        }
        sum * (1.0 / n as f64)
    }

    /// A calibration sample (averaged reading, no contact) at this orientation.
    pub fn sample(&mut self, base_from_sensor: UnitQuaternion<f64>) -> CalibrationSample {
        let n = self.raw_per_pose;
        CalibrationSample {
            base_from_sensor,
            wrench_in_sensor: self.averaged(&base_from_sensor, &Wrench::ZERO, n),
        }
    }

    /// Samples at all these orientations.
    pub fn samples(&mut self, orientations: &[UnitQuaternion<f64>]) -> Vec<CalibrationSample> {
        orientations.iter().map(|r| self.sample(*r)).collect()
    }
}

fn quantise(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

pub fn normal(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Each component uniform in -half..half.
pub fn uniform_vec(rng: &mut impl Rng, half: f64) -> Vector3<f64> {
    Vector3::new(
        rng.random_range(-half..half),
        rng.random_range(-half..half),
        rng.random_range(-half..half),
    )
}

/// A uniformly distributed random rotation.
pub fn random_rotation(rng: &mut impl Rng) -> UnitQuaternion<f64> {
    let q = nalgebra::Quaternion::new(normal(rng), normal(rng), normal(rng), normal(rng));
    UnitQuaternion::from_quaternion(q)
}

/// `n` uniformly random rotations.
pub fn random_rotations(rng: &mut impl Rng, n: usize) -> Vec<UnitQuaternion<f64>> {
    (0..n).map(|_| random_rotation(rng)).collect()
}

/// A realistic calibration set for a floor-mounted arm: flange (sensor Z) pointing down, then
/// tilts of 30, 45 and 60 degrees about horizontal axes at evenly spread azimuths, plus a turn
/// about the sensor Z axis at each, `n` poses in all.
pub fn tilt_set(n: usize) -> Vec<UnitQuaternion<f64>> {
    let flange_down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let mut out = vec![flange_down];
    let tilts = [30f64, 45.0, 60.0];
    let mut k = 0usize;
    while out.len() < n {
        let tilt = tilts[k % 3].to_radians();
        let phi = k as f64 * 2.399_963; // golden angle: spread azimuths
        let axis = Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
        let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), k as f64 * 1.1);
        out.push(flange_down * UnitQuaternion::from_axis_angle(&axis, tilt) * spin);
        k += 1;
    }
    out
}

/// A tool 0.25 m out along the sensor Z axis, slightly turned.
pub fn sensor_from_tool() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.01, -0.02, 0.25),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
    )
}

/// Default options for a floor mount with [`sensor_from_tool`].
pub fn options() -> CalibrationOptions {
    CalibrationOptions::new(
        -Vector3::z_axis(),
        sensor_from_tool(),
        &Thresholds::default(),
    )
}
