//! Which way gravity points in the robot base frame.
//!
//! The paper takes the base +Y axis as "down"; a floor-mounted KUKA has +Z up, so gravity is -Z;
//! ceiling, wall and tilted mounts exist. The cell's configuration names a [`Mounting`]; every
//! calculation downstream (calibration, external wrench, unload) takes the resulting unit vector
//! `down_in_base` (the direction a dropped object falls, in base coordinates).

use nalgebra::{Rotation3, Unit, Vector3};

/// A base axis, for wall mounts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum BaseAxis {
    /// +X.
    PlusX,
    /// -X.
    MinusX,
    /// +Y.
    PlusY,
    /// -Y.
    MinusY,
    /// +Z.
    PlusZ,
    /// -Z.
    MinusZ,
}

impl BaseAxis {
    /// The axis as a unit vector in base coordinates.
    pub fn unit(self) -> Vector3<f64> {
        match self {
            BaseAxis::PlusX => Vector3::x(),
            BaseAxis::MinusX => -Vector3::x(),
            BaseAxis::PlusY => Vector3::y(),
            BaseAxis::MinusY => -Vector3::y(),
            BaseAxis::PlusZ => Vector3::z(),
            BaseAxis::MinusZ => -Vector3::z(),
        }
    }
}

/// How the robot base is mounted, which fixes gravity's direction in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Mounting {
    /// On the floor, base +Z up: gravity along -Z (KUKA's standard).
    Floor,
    /// On the ceiling, base +Z down: gravity along +Z.
    Ceiling,
    /// On a wall: the named base axis points down.
    Wall {
        /// The base axis that points down.
        down_axis: BaseAxis,
    },
    /// The paper's convention: base +Y points down.
    PaperYDown,
    /// A floor mount tilted from level: the base is rotated by `about_x_deg` about the level X axis,
    /// then by `about_y_deg` about the level Y axis (`level_from_base = Ry · Rx`).
    Tilted {
        /// Tilt about level X, degrees.
        about_x_deg: f64,
        /// Tilt about level Y, degrees.
        about_y_deg: f64,
    },
    /// Any direction, e.g. the one a calibration estimated. Need not be normalised, must be non-zero.
    Direction {
        /// Gravity's direction in base coordinates.
        down_in_base: [f64; 3],
    },
}

/// Why a [`Mounting`] does not define a direction.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MountingError {
    /// A value was NaN or infinite.
    #[error("mounting {field} is {value}, must be finite")]
    NonFinite {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A tilt beyond 90 degrees is a different mounting, not a tilt.
    #[error("mounting {field} is {value} deg, allowed is -90..=90 deg")]
    TiltOutOfRange {
        /// The offending field.
        field: &'static str,
        /// Its value, degrees.
        value: f64,
    },
    /// The direction vector is (nearly) zero.
    #[error("mounting direction has length {norm:e}, must be a non-zero vector")]
    ZeroDirection {
        /// Its length.
        norm: f64,
    },
}

impl Mounting {
    /// The unit vector of gravity in the base frame.
    pub fn down_in_base(&self) -> Result<Unit<Vector3<f64>>, MountingError> {
        match *self {
            Mounting::Floor => Ok(Unit::new_unchecked(-Vector3::z())),
            Mounting::Ceiling => Ok(Unit::new_unchecked(Vector3::z())),
            Mounting::Wall { down_axis } => Ok(Unit::new_unchecked(down_axis.unit())),
            Mounting::PaperYDown => Ok(Unit::new_unchecked(Vector3::y())),
            Mounting::Tilted {
                about_x_deg,
                about_y_deg,
            } => {
                for (field, value) in [("about_x_deg", about_x_deg), ("about_y_deg", about_y_deg)] {
                    if !value.is_finite() {
                        return Err(MountingError::NonFinite { field, value });
                    }
                    if value.abs() > 90.0 {
                        return Err(MountingError::TiltOutOfRange { field, value });
                    }
                }
                let level_from_base =
                    Rotation3::from_axis_angle(&Vector3::y_axis(), about_y_deg.to_radians())
                        * Rotation3::from_axis_angle(&Vector3::x_axis(), about_x_deg.to_radians());
                Ok(Unit::new_normalize(
                    level_from_base.inverse() * -Vector3::z(),
                ))
            }
            Mounting::Direction { down_in_base } => {
                let v = Vector3::from(down_in_base);
                for (i, value) in v.iter().enumerate() {
                    if !value.is_finite() {
                        let field = ["down_in_base[0]", "down_in_base[1]", "down_in_base[2]"][i];
                        return Err(MountingError::NonFinite {
                            field,
                            value: *value,
                        });
                    }
                }
                let norm = v.norm();
                if norm < 1e-9 {
                    return Err(MountingError::ZeroDirection { norm });
                }
                Ok(Unit::new_normalize(v))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_mounts_point_where_their_names_say() {
        let down = |m: Mounting| m.down_in_base().map(|u| u.into_inner());
        assert_eq!(down(Mounting::Floor), Ok(Vector3::new(0.0, 0.0, -1.0)));
        assert_eq!(down(Mounting::Ceiling), Ok(Vector3::new(0.0, 0.0, 1.0)));
        assert_eq!(down(Mounting::PaperYDown), Ok(Vector3::new(0.0, 1.0, 0.0)));
        let wall = Mounting::Wall {
            down_axis: BaseAxis::MinusX,
        };
        assert_eq!(down(wall), Ok(Vector3::new(-1.0, 0.0, 0.0)));
    }

    #[test]
    fn a_small_tilt_about_x_tips_gravity_towards_y() {
        // Base rolled +10 deg about X: level "down" (-Z) seen from the base has a -Y... component
        // of sin(10 deg): R_x(10)^T * (0,0,-1) = (0, -sin10, -cos10).
        let m = Mounting::Tilted {
            about_x_deg: 10.0,
            about_y_deg: 0.0,
        };
        let d = m.down_in_base().map(|u| u.into_inner()).unwrap_or_default();
        let s = 10f64.to_radians().sin();
        let c = 10f64.to_radians().cos();
        assert!((d - Vector3::new(0.0, -s, -c)).norm() < 1e-12, "{d}");
    }

    #[test]
    fn bad_mountings_are_refused_with_the_value() {
        let m = Mounting::Tilted {
            about_x_deg: f64::NAN,
            about_y_deg: 0.0,
        };
        assert!(matches!(
            m.down_in_base(),
            Err(MountingError::NonFinite {
                field: "about_x_deg",
                ..
            })
        ));
        let m = Mounting::Tilted {
            about_x_deg: 0.0,
            about_y_deg: 95.0,
        };
        assert!(
            matches!(m.down_in_base(), Err(MountingError::TiltOutOfRange { value, .. }) if value == 95.0)
        );
        let m = Mounting::Direction {
            down_in_base: [0.0, 0.0, 0.0],
        };
        assert!(matches!(
            m.down_in_base(),
            Err(MountingError::ZeroDirection { .. })
        ));
        let m = Mounting::Direction {
            down_in_base: [0.0, 0.0, -3.0],
        };
        assert_eq!(m.down_in_base().map(|u| u.into_inner()), Ok(-Vector3::z()));
    }
}
