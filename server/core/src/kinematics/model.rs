//! The description of a six-axis arm with an ortho-parallel base and a spherical wrist, as plain
//! data (SI units), so that another arm of this class is a new description file, not new code.
//!
//! Data flow: a robot description file (`config/robots/*.toml`, mm and degrees) is parsed by
//! featherlift-cell into a [`RobotModel`]; the server hands the same model to the HMI as JSON
//! (serde feature). [`RobotModel::validate`] checks every number before the model is used; the
//! kinematics ([`super::opw`], [`super::jacobian`]) then only read it.
//!
//! Two joint conventions meet here, per joint `i`:
//! - the *model* joint `q_i` (radians): the convention of [`super::JointPositions`] everywhere in
//!   Featherlift;
//! - the *geometric* angle `θ_i = geometry_sign_i · q_i + geometry_offset_rad_i` of the
//!   ortho-parallel chain (see [`ArmGeometry`]);
//! - and, at the RSI edge, the KUKA axis angle `A_i = kuka_sign_i · q_i + kuka_offset_rad_i`.

/// The ortho-parallel geometry (the OPW / DH-like numbers of the data sheet), metres.
///
/// In geometric angles `θ`: axis 1 is the base +Z; axes 2 and 3 are parallel, horizontal and
/// perpendicular to the arm plane; at `θ2 = θ3 = 0` the upper arm and forearm point straight up.
/// The wrist centre lies `forearm_m` along the forearm and `elbow_offset_m` across it; axes 4, 5
/// and 6 intersect in the wrist centre (spherical wrist); the flange is `flange_m` beyond it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ArmGeometry {
    /// Height of the axis-2 (shoulder) axis above the base mounting face (d1), m.
    pub shoulder_height_m: f64,
    /// Horizontal offset of axis 2 from axis 1 (a1), m.
    pub shoulder_offset_m: f64,
    /// Length from axis 2 to axis 3 (a2), m.
    pub upper_arm_m: f64,
    /// Offset of the wrist centre across the forearm (a3); negative puts the wrist centre below the
    /// axis-3 line in the zero pose (KR QUANTEC: −0.041 m), m.
    pub elbow_offset_m: f64,
    /// Length from axis 3 to the wrist centre along the forearm (d4), m.
    pub forearm_m: f64,
    /// Distance from the wrist centre to the flange face (d6), m.
    pub flange_m: f64,
}

/// One joint: limits, speed, acceleration and its sign/zero conventions.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct JointSpec {
    /// The controller's name of the axis, e.g. "A1".
    pub name: String,
    /// Lower position limit (model convention), rad.
    pub min_rad: f64,
    /// Upper position limit (model convention), rad.
    pub max_rad: f64,
    /// Largest joint speed, rad/s.
    pub max_speed_rad_per_s: f64,
    /// Largest joint acceleration, rad/s².
    pub max_accel_rad_per_s2: f64,
    /// `θ = geometry_sign · q + geometry_offset_rad`: +1 or −1.
    pub geometry_sign: f64,
    /// Zero offset of the geometric angle, rad.
    pub geometry_offset_rad: f64,
    /// `A = kuka_sign · q + kuka_offset_rad` (the controller's axis value): +1 or −1.
    pub kuka_sign: f64,
    /// Zero offset of the controller's axis value, rad.
    pub kuka_offset_rad: f64,
}

/// A six-axis arm, from a description file. Plain data; see the module doc for conventions.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RobotModel {
    /// Human-readable name, e.g. "KUKA KR 300 R2500 ultra".
    pub name: String,
    /// The ortho-parallel geometry.
    pub geometry: ArmGeometry,
    /// Axes 1..6.
    pub joints: [JointSpec; 6],
    /// Inverse kinematics reports a wrist singularity when the wrist bend |sin θ5| is below the sine
    /// of this angle, rad.
    pub wrist_singularity_rad: f64,
    /// The values of the description that are not verified on the real robot, one note each.
    pub unverified: Vec<String>,
}

/// Why a robot description is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotModelError {
    /// A number is NaN or infinite.
    #[error("robot model: {field} is not finite ({value})")]
    NonFinite {
        /// Which field.
        field: String,
        /// Its value.
        value: f64,
    },
    /// A number is outside what makes sense.
    #[error("robot model: {field} = {value} is out of range ({allowed})")]
    OutOfRange {
        /// Which field.
        field: String,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

impl RobotModel {
    /// Checks every number: finite, lengths positive where they must be, limits ordered, speeds
    /// and accelerations positive, signs ±1, singularity threshold in (0°, 30°).
    pub fn validate(&self) -> Result<(), RobotModelError> {
        let g = &self.geometry;
        let lengths = [
            ("geometry.shoulder_height_m", g.shoulder_height_m, false),
            ("geometry.shoulder_offset_m", g.shoulder_offset_m, false),
            ("geometry.upper_arm_m", g.upper_arm_m, true),
            ("geometry.elbow_offset_m", g.elbow_offset_m, false),
            ("geometry.forearm_m", g.forearm_m, true),
            ("geometry.flange_m", g.flange_m, false),
        ];
        for (field, value, must_be_positive) in lengths {
            finite(field, value)?;
            if must_be_positive && value <= 0.0 {
                return Err(out_of_range(field, value, "> 0 m"));
            }
            if value.abs() > 20.0 {
                return Err(out_of_range(field, value, "|value| <= 20 m"));
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            validate_joint(i, j)?;
        }
        let w = self.wrist_singularity_rad;
        finite("wrist_singularity_rad", w)?;
        if !(w > 0.0 && w < 30f64.to_radians()) {
            return Err(out_of_range(
                "wrist_singularity_rad",
                w,
                "0 < value < 30 deg",
            ));
        }
        Ok(())
    }

    /// The geometric angles `θ` of model joints `q`.
    pub fn geometric_from_model(&self, q: &super::JointPositions) -> [f64; 6] {
        std::array::from_fn(|i| {
            self.joints[i].geometry_sign * q[i] + self.joints[i].geometry_offset_rad
        })
    }

    /// The model joints `q` of geometric angles `θ`.
    pub fn model_from_geometric(&self, theta: &[f64; 6]) -> super::JointPositions {
        std::array::from_fn(|i| {
            (theta[i] - self.joints[i].geometry_offset_rad) * self.joints[i].geometry_sign
        })
    }

    /// The controller's axis values (KUKA A1..A6, radians) of model joints.
    pub fn kuka_from_model(&self, q: &super::JointPositions) -> [f64; 6] {
        std::array::from_fn(|i| self.joints[i].kuka_sign * q[i] + self.joints[i].kuka_offset_rad)
    }

    /// The model joints of the controller's axis values (KUKA A1..A6, radians).
    pub fn model_from_kuka(&self, axes: &[f64; 6]) -> super::JointPositions {
        std::array::from_fn(|i| {
            (axes[i] - self.joints[i].kuka_offset_rad) * self.joints[i].kuka_sign
        })
    }

    /// Largest distance from the shoulder axis to the wrist centre, m.
    pub fn wrist_reach_m(&self) -> f64 {
        let g = &self.geometry;
        g.upper_arm_m + g.forearm_m.hypot(g.elbow_offset_m)
    }
}

fn validate_joint(i: usize, j: &JointSpec) -> Result<(), RobotModelError> {
    let name = |f: &str| format!("joints[{i}] ({}).{f}", j.name);
    for (f, v) in [
        ("min_rad", j.min_rad),
        ("max_rad", j.max_rad),
        ("max_speed_rad_per_s", j.max_speed_rad_per_s),
        ("max_accel_rad_per_s2", j.max_accel_rad_per_s2),
        ("geometry_sign", j.geometry_sign),
        ("geometry_offset_rad", j.geometry_offset_rad),
        ("kuka_sign", j.kuka_sign),
        ("kuka_offset_rad", j.kuka_offset_rad),
    ] {
        if !v.is_finite() {
            return Err(RobotModelError::NonFinite {
                field: name(f),
                value: v,
            });
        }
    }
    if j.min_rad >= j.max_rad {
        return Err(out_of_range(&name("min_rad"), j.min_rad, "< max_rad"));
    }
    if j.max_rad - j.min_rad > 4.0 * std::f64::consts::PI {
        return Err(out_of_range(
            &name("max_rad"),
            j.max_rad,
            "range <= 720 deg",
        ));
    }
    if j.max_speed_rad_per_s <= 0.0 {
        return Err(out_of_range(
            &name("max_speed_rad_per_s"),
            j.max_speed_rad_per_s,
            "> 0",
        ));
    }
    if j.max_accel_rad_per_s2 <= 0.0 {
        return Err(out_of_range(
            &name("max_accel_rad_per_s2"),
            j.max_accel_rad_per_s2,
            "> 0",
        ));
    }
    for (f, s) in [
        ("geometry_sign", j.geometry_sign),
        ("kuka_sign", j.kuka_sign),
    ] {
        if s != 1.0 && s != -1.0 {
            return Err(out_of_range(&name(f), s, "+1 or -1"));
        }
    }
    Ok(())
}

fn finite(field: &str, value: f64) -> Result<(), RobotModelError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(RobotModelError::NonFinite {
            field: field.to_string(),
            value,
        })
    }
}

fn out_of_range(field: &str, value: f64, allowed: &'static str) -> RobotModelError {
    RobotModelError::OutOfRange {
        field: field.to_string(),
        value,
        allowed,
    }
}
