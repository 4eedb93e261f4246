//! Reading the description files: robots (`config/robots/*.toml`) and loads
//! (`config/loads/*.toml`). The files are in millimetres and degrees for people; this module
//! converts them to the SI plain-data types ([`RobotModel`], [`LoadSpec`]) and validates them,
//! so a wrong file is refused with the field and value at fault.

use super::load::{LoadKind, LoadSpec, PinHole};
use featherlift_core::kinematics::{ArmGeometry, JointSpec, RobotModel, RobotModelError};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Why a description file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML of the expected shape.
    #[error("{origin}: {message}")]
    Parse {
        /// The file path, or "<string>".
        origin: String,
        /// The TOML error, with line and column.
        message: String,
    },
    /// The robot description's values are not usable.
    #[error("{origin}: {source}")]
    Robot {
        /// The file path, or "<string>".
        origin: String,
        /// What is wrong.
        source: RobotModelError,
    },
    /// The load description's values are not usable.
    #[error("{origin}: {source}")]
    Load {
        /// The file path, or "<string>".
        origin: String,
        /// What is wrong.
        source: super::load::LoadError,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(default)]
    unverified: Vec<String>,
    geometry: GeometryFile,
    inverse_kinematics: IkFile,
    joints: [JointFile; 6],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GeometryFile {
    shoulder_height_mm: f64,
    shoulder_offset_mm: f64,
    upper_arm_mm: f64,
    elbow_offset_mm: f64,
    forearm_mm: f64,
    flange_mm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct IkFile {
    wrist_singularity_deg: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    name: String,
    min_deg: f64,
    max_deg: f64,
    max_speed_deg_per_s: f64,
    max_accel_deg_per_s2: f64,
    geometry_sign: f64,
    geometry_offset_deg: f64,
    kuka_sign: f64,
    kuka_offset_deg: f64,
}

/// Reads and validates a robot description file.
pub fn load_robot_model(path: impl AsRef<Path>) -> Result<RobotModel, DescriptionError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    robot_model_from_toml(&text, &path.display().to_string())
}

/// Parses and validates a robot description from TOML text.
pub fn robot_model_from_toml_str(text: &str) -> Result<RobotModel, DescriptionError> {
    robot_model_from_toml(text, "<string>")
}

fn robot_model_from_toml(text: &str, origin: &str) -> Result<RobotModel, DescriptionError> {
    let file: RobotFile = toml::from_str(text).map_err(|e| DescriptionError::Parse {
        origin: origin.to_string(),
        message: e.to_string(),
    })?;
    let mm = |v: f64| v * 1e-3;
    let g = &file.geometry;
    let model = RobotModel {
        name: file.name,
        geometry: ArmGeometry {
            shoulder_height_m: mm(g.shoulder_height_mm),
            shoulder_offset_m: mm(g.shoulder_offset_mm),
            upper_arm_m: mm(g.upper_arm_mm),
            elbow_offset_m: mm(g.elbow_offset_mm),
            forearm_m: mm(g.forearm_mm),
            flange_m: mm(g.flange_mm),
        },
        joints: file.joints.map(|j| JointSpec {
            name: j.name,
            min_rad: j.min_deg.to_radians(),
            max_rad: j.max_deg.to_radians(),
            max_speed_rad_per_s: j.max_speed_deg_per_s.to_radians(),
            max_accel_rad_per_s2: j.max_accel_deg_per_s2.to_radians(),
            geometry_sign: j.geometry_sign,
            geometry_offset_rad: j.geometry_offset_deg.to_radians(),
            kuka_sign: j.kuka_sign,
            kuka_offset_rad: j.kuka_offset_deg.to_radians(),
        }),
        wrist_singularity_rad: file.inverse_kinematics.wrist_singularity_deg.to_radians(),
        unverified: file.unverified,
    };
    model.validate().map_err(|source| DescriptionError::Robot {
        origin: origin.to_string(),
        source,
    })?;
    Ok(model)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LoadFile {
    name: String,
    kind: LoadKind,
    mass_kg: f64,
    envelope_mm: [f64; 3],
    centre_of_mass_mm: [f64; 3],
    inertia_about_com_kg_m2: [f64; 6],
    mating_face_mm: f64,
    #[serde(default)]
    contact_points_mm: Vec<[f64; 3]>,
    #[serde(default)]
    pin_holes: Vec<PinHoleFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PinHoleFile {
    mouth_mm: [f64; 3],
    radius_mm: f64,
    depth_mm: f64,
}

/// Reads and validates a load description file.
pub fn load_load_spec(path: impl AsRef<Path>) -> Result<LoadSpec, DescriptionError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_spec_from_toml(&text, &path.display().to_string())
}

/// Parses and validates a load description from TOML text.
pub fn load_spec_from_toml_str(text: &str) -> Result<LoadSpec, DescriptionError> {
    load_spec_from_toml(text, "<string>")
}

fn load_spec_from_toml(text: &str, origin: &str) -> Result<LoadSpec, DescriptionError> {
    let file: LoadFile = toml::from_str(text).map_err(|e| DescriptionError::Parse {
        origin: origin.to_string(),
        message: e.to_string(),
    })?;
    let mm = |v: [f64; 3]| Vector3::from(v) * 1e-3;
    let [ixx, iyy, izz, ixy, ixz, iyz] = file.inertia_about_com_kg_m2;
    let spec = LoadSpec {
        name: file.name,
        kind: file.kind,
        mass_kg: file.mass_kg,
        envelope_m: mm(file.envelope_mm),
        com_in_load_m: mm(file.centre_of_mass_mm),
        inertia_about_com_kg_m2: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        mating_face_m: file.mating_face_mm * 1e-3,
        contact_points_in_load_m: file.contact_points_mm.into_iter().map(mm).collect(),
        pin_holes: file
            .pin_holes
            .into_iter()
            .map(|h| PinHole {
                mouth_in_load_m: mm(h.mouth_mm),
                radius_m: h.radius_mm * 1e-3,
                depth_m: h.depth_mm * 1e-3,
            })
            .collect(),
    };
    spec.validate().map_err(|source| DescriptionError::Load {
        origin: origin.to_string(),
        source,
    })?;
    Ok(spec)
}
