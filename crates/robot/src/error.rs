use std::path::PathBuf;

use thiserror::Error;

/// Why a robot could not be loaded or queried. Each carries a hint a user can act on.
#[derive(Debug, Error)]
pub enum RobotError {
    #[error("unknown robot `{name}`")]
    UnknownRobot { name: String, known: Vec<String> },
    #[error("cannot read robot config {path}: {source}")]
    ReadConfig { path: PathBuf, source: std::io::Error },
    #[error("robot config {origin} is not valid: {message}")]
    InvalidConfig { origin: String, message: String },
    #[error("robot model {path} not found")]
    MissingModel { path: PathBuf },
    #[error("MuJoCo rejected the composed model of `{robot}`: {message}")]
    Compile { robot: String, message: String },
    #[error("robot config `{robot}` disagrees with its MJCF: {message}")]
    ConfigMismatch { robot: String, message: String },
    #[error("motion has {actual} joints, robot `{robot}` has {expected}")]
    JointCount { robot: String, expected: usize, actual: usize },
}

impl RobotError {
    /// What the user can do about it.
    pub fn hint(&self) -> String {
        match self {
            Self::UnknownRobot { known, .. } => {
                format!("built-in robots: {}; or pass the path of a robot TOML file", known.join(", "))
            }
            Self::ReadConfig { .. } => "check the path of the robot TOML file".into(),
            Self::InvalidConfig { .. } => "compare with robots/g1.toml, the annotated reference config".into(),
            Self::MissingModel { .. } => {
                "run `cargo xtask setup` to fetch the robot assets, or set UNDERSTUDY_DEPS_DIR".into()
            }
            Self::Compile { .. } => "check the MJCF and the names in the robot TOML file".into(),
            Self::ConfigMismatch { .. } => "make the robot TOML file agree with the MJCF it names".into(),
            Self::JointCount { .. } => "the motion was made for another robot; pass --robot".into(),
        }
    }
}
