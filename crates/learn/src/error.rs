use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong in learning. Each variant names its subject and carries a hint.
#[derive(Debug, Error)]
pub enum LearnError {
    #[error("PPO config {origin}: {message}")]
    Config { origin: String, message: String },
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("environment: {message}")]
    Env { message: String },
    #[error("network backend: {0}")]
    Backend(String),
}

impl LearnError {
    pub fn hint(&self) -> String {
        match self {
            Self::Config { .. } => "every key is optional; see `PpoConfig` in crates/learn/src/config.rs for the \
                                    names and defaults"
                .into(),
            Self::Checkpoint { .. } => "a checkpoint folder holds policy.safetensors and trainer.json, written by \
                                        `understudy train`; delete a damaged one and resume from the one before"
                .into(),
            Self::Io { .. } => "check the path exists and is writable".into(),
            Self::Env { .. } => "the environment's dimensions must match the trained policy's".into(),
            Self::Backend(_) => "libtorch comes from `cargo xtask setup` (.deps/libtorch)".into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Self::Io { path: path.into(), message: e.to_string() }
    }
}

impl From<tch::TchError> for LearnError {
    fn from(e: tch::TchError) -> Self {
        Self::Backend(e.to_string())
    }
}
