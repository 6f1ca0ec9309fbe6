//! Robots of understudy, simulated in MuJoCo.
//!
//! A robot is **data**: a TOML [`RobotConfig`] names the MJCF with the kinematics and meshes, and
//! declares what the bare MJCF lacks — simulation options, floor, per-joint armature, position
//! actuators from motor groups, the default pose, end effectors and body groups. [`Robot::load`]
//! composes the MJCF, compiles it with MuJoCo and checks the config against the compiled model once
//! (joint order, ranges, body names), so everything downstream can trust it. A second robot is a new
//! TOML file, not new code.
//!
//! [`Kinematics`] answers kinematic queries through MuJoCo (`mj_kinematics`, `mj_comPos`,
//! `mj_jacBody`) and derives the [`understudy_motion::BodyKinematics`] of a whole
//! [`understudy_motion::RobotMotion`].
//!
//! What this crate does *not* do: step dynamics for learning (the tracking environment owns that),
//! or read motion files (the formats crate).

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod config;
mod error;
mod kinematics;
mod mjcf;
mod robot;

pub use config::{Actuation, FloorConfig, JointConfig, MirrorConfig, ModelSource, MotorGroup, RobotConfig, SimConfig};
pub use error::RobotError;
pub use kinematics::{Kinematics, SelfContact};
pub use robot::{Robot, RobotJoint, STORAGE_TOLERANCE_RAD};

/// Built-in robot configs, by name.
pub const BUILTIN_ROBOTS: &[(&str, &str)] = &[("g1", include_str!("../../../robots/g1.toml"))];

/// The folder `cargo xtask setup` fills (robot assets, MuJoCo), as baked in at build time;
/// `UNDERSTUDY_DEPS_DIR` at run time overrides it.
pub fn default_deps_dir() -> Option<std::path::PathBuf> {
    std::env::var_os("UNDERSTUDY_DEPS_DIR")
        .map(std::path::PathBuf::from)
        .or_else(|| option_env!("UNDERSTUDY_DEPS_DIR").map(std::path::PathBuf::from))
}
