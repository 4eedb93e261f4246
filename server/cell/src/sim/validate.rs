//! Checks a simulation configuration before a cell is built (or a structure is replaced), so a
//! wrong value is refused with its field instead of producing nonsense physics.

use super::config::{MAX_CROSS_TALK, MAX_DELAY_CYCLES, SensorConfig, ServoPlant, ServoResponse};
use super::{SimConfig, SimError, StructureConfig};

pub(crate) fn validate(config: &SimConfig) -> Result<(), SimError> {
    config.robot.validate()?;
    for load in [&config.fixture, &config.payload].into_iter().flatten() {
        load.load.validate()?;
    }
    let invalid = |field, value, allowed| {
        Err(SimError::Invalid {
            field,
            value,
            allowed,
        })
    };
    let cycle_s = config.cycle.as_secs_f64();
    if !(0.0005..=0.1).contains(&cycle_s) {
        return invalid("cycle", cycle_s, "0.5 ms ..= 100 ms");
    }
    let rate = config.sensor.sample_rate_hz;
    if !(rate.is_finite() && rate >= 1.0 / cycle_s && rate <= 100_000.0) {
        return invalid(
            "sensor.sample_rate_hz",
            rate,
            "one sample per cycle ..= 100 kHz",
        );
    }
    validate_servo(&config.servo)?;
    if !config
        .gravity_in_base_m_per_s2
        .iter()
        .all(|g| g.is_finite())
    {
        return invalid("gravity_in_base_m_per_s2", f64::NAN, "finite");
    }
    let s = &config.sensor;
    for (field, v) in [
        ("sensor.force_resolution_n", s.force_resolution_n),
        ("sensor.torque_resolution_n_m", s.torque_resolution_n_m),
        ("sensor.force_range_n", s.force_range_n.min()),
        ("sensor.torque_range_n_m", s.torque_range_n_m.min()),
        ("sensor.drift.time_constant_s", s.drift.time_constant_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return invalid(field, v, "finite and > 0");
        }
    }
    let body_s = s.drift.body_time_constant_s;
    if !(body_s.is_finite() && body_s >= 0.0) {
        return invalid(
            "sensor.drift.body_time_constant_s",
            body_s,
            "finite and >= 0",
        );
    }
    if !(s.force_noise_std_n >= 0.0
        && s.torque_noise_std_n_m >= 0.0
        && s.drift.temperature_std_k >= 0.0)
    {
        return invalid("sensor noise/drift", f64::NAN, "finite and >= 0");
    }
    validate_sensor_plant(s)?;
    if let Some(structure) = &config.structure {
        validate_structure(structure)?;
    }
    if !config.initial_joints_rad.iter().all(|q| q.is_finite()) {
        return invalid("initial_joints_rad", f64::NAN, "finite");
    }
    Ok(())
}

pub(crate) fn validate_structure(s: &StructureConfig) -> Result<(), SimError> {
    let invalid = |field, value, allowed| {
        Err(SimError::Invalid {
            field,
            value,
            allowed,
        })
    };
    let pose = &s.base_from_face;
    if !(pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite()))
    {
        return invalid("structure.base_from_face", f64::NAN, "finite");
    }
    let c = &s.contact;
    let f = &s.fastening;
    for (field, v) in [
        ("structure.half_extent_m", s.half_extent_m.min()),
        ("structure.thickness_m", s.thickness_m),
        (
            "structure.contact.normal_stiffness_n_per_m",
            c.normal_stiffness_n_per_m,
        ),
        (
            "structure.contact.tangential_stiffness_n_per_m",
            c.tangential_stiffness_n_per_m,
        ),
        (
            "structure.contact.pin_stiffness_n_per_m",
            c.pin_stiffness_n_per_m,
        ),
        (
            "structure.fastening.linear_stiffness_n_per_m",
            f.linear_stiffness_n_per_m,
        ),
        (
            "structure.fastening.angular_stiffness_n_m_per_rad",
            f.angular_stiffness_n_m_per_rad,
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return invalid(field, v, "finite and > 0");
        }
    }
    for (field, v) in [
        (
            "structure.contact.normal_damping_n_s_per_m",
            c.normal_damping_n_s_per_m,
        ),
        (
            "structure.contact.friction_coefficient",
            c.friction_coefficient,
        ),
        (
            "structure.fastening.linear_damping_n_s_per_m",
            f.linear_damping_n_s_per_m,
        ),
        (
            "structure.fastening.angular_damping_n_m_s_per_rad",
            f.angular_damping_n_m_s_per_rad,
        ),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return invalid(field, v, "finite and >= 0");
        }
    }
    for pin in &s.pins {
        let ok = pin.radius_m > 0.0
            && pin.length_m > 0.0
            && pin.position_on_face_m.iter().all(|v| v.is_finite());
        if !ok {
            return invalid(
                "structure.pins",
                pin.radius_m.min(pin.length_m),
                "finite, radius and length > 0",
            );
        }
        let chamfer = pin.chamfer_m;
        if !(chamfer >= 0.0 && chamfer < pin.radius_m && chamfer <= pin.length_m) {
            return invalid(
                "structure.pins.chamfer_m",
                chamfer,
                ">= 0, below the radius and at most the length",
            );
        }
    }
    Ok(())
}

fn invalid_field(field: &'static str, value: f64, allowed: &'static str) -> Result<(), SimError> {
    Err(SimError::Invalid {
        field,
        value,
        allowed,
    })
}

/// The servo plant: a physical response and a delay the simulation models.
fn validate_servo(servo: &ServoPlant) -> Result<(), SimError> {
    match servo.response {
        ServoResponse::FirstOrder { lag_s } => {
            if !(lag_s.is_finite() && lag_s > 0.0 && lag_s < 1.0) {
                return invalid_field("servo.lag_s", lag_s, "0 < lag < 1 s");
            }
        }
        ServoResponse::SecondOrder {
            natural_hz,
            damping,
        } => {
            if !(natural_hz.is_finite() && (0.5..=200.0).contains(&natural_hz)) {
                return invalid_field("servo.natural_hz", natural_hz, "0.5 ..= 200 Hz");
            }
            if !(damping.is_finite() && (0.1..=5.0).contains(&damping)) {
                return invalid_field("servo.damping", damping, "0.1 ..= 5");
            }
        }
    }
    if servo.delay_cycles > MAX_DELAY_CYCLES {
        return invalid_field(
            "servo.delay_cycles",
            f64::from(servo.delay_cycles),
            "0 ..= 2 cycles",
        );
    }
    Ok(())
}

/// The sensor's latency and cross-talk.
fn validate_sensor_plant(sensor: &SensorConfig) -> Result<(), SimError> {
    if sensor.latency_cycles > MAX_DELAY_CYCLES {
        return invalid_field(
            "sensor.latency_cycles",
            f64::from(sensor.latency_cycles),
            "0 ..= 2 cycles",
        );
    }
    for (i, row) in sensor.cross_talk.iter().enumerate() {
        for (j, c) in row.iter().enumerate() {
            let allowed = if i == j { 0.0 } else { MAX_CROSS_TALK };
            if !(c.is_finite() && c.abs() <= allowed) {
                return invalid_field(
                    "sensor.cross_talk",
                    *c,
                    "0 on the diagonal, within +-0.02 elsewhere",
                );
            }
        }
    }
    Ok(())
}
