//! # featherlift-core
//!
//! The pure mathematics of force-guided, robot-assisted assembly, after Liu et al. (2020),
//! "Compliant assembly technology of satellite assisted by robot arm".
//!
//! Nothing in this crate touches a socket, a file, a clock or a thread: every function takes
//! numbers and returns numbers, so the same code runs in the cell's real-time loop, in the
//! simulated cell and in the browser (it builds for `wasm32-unknown-unknown`).
//!
//! Conventions, everywhere in the crate:
//! - SI units inside: metres, radians, newtons, newton-metres, seconds, kilograms.
//! - A rigid transform is an [`nalgebra::Isometry3`] named `a_from_b`: it maps coordinates of a
//!   point in frame `b` to frame `a`, so `point_in_base = base_from_tool * point_in_tool`.
//! - A [`Wrench`] is force first, then torque; it is never a bare `[f64; 6]` between modules.
//! - Angles in KUKA's A/B/C convention (degrees) exist only at the edge, in [`frames`].
//!
//! The per-cycle chain of the cell, all allocation-free, bundled as [`chain::GuidingChain`]:
//! [`external::external_wrench_in_tool`] (with
//! [`inertial::RigidBodyInertia::inertial_wrench_in_sensor`]) → [`filter::LowPass`] →
//! [`filter::DeadBand`] →
//! [`follow::FollowLaw::command`] → [`follow::TwistLimiter::update`]. Calibration
//! ([`calibration`], planned by [`planning`]) produces the [`CompensationModel`]; [`unload`] hands
//! the weight over to the structure. [`Thresholds`] holds the settings.

pub mod calibration;
pub mod chain;
pub mod external;
pub mod filter;
pub mod follow;
pub mod frames;
pub mod geometry;
pub mod gravity;
pub mod inertial;
pub mod kinematics;
pub mod load;
pub mod planning;
pub mod settings;
pub mod unload;
pub mod wrench;

pub use frames::{abc_deg_from_rotation, rotation_from_abc_deg};
pub use kinematics::{JointPositions, Kinematics, KinematicsError};
pub use load::{CompensationModel, LoadParameters};
pub use settings::{SettingsError, Thresholds};
pub use wrench::{Twist, Wrench};

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;
