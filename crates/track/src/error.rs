use thiserror::Error;

/// What can go wrong building a tracking environment. Each variant names its subject and carries a
/// hint.
#[derive(Debug, Error)]
pub enum TrackError {
    #[error("environment config {origin}: {message}")]
    Config { origin: String, message: String },
    #[error("reference motion: {message}")]
    Reference { message: String },
    #[error(transparent)]
    Robot(#[from] understudy_robot::RobotError),
}

impl TrackError {
    pub fn hint(&self) -> String {
        match self {
            Self::Config { .. } => "every key is optional; see `EnvConfig` in crates/track/src/config.rs for the \
                                    names and defaults"
                .into(),
            Self::Reference { .. } => "retarget or stitch the motion for this robot first (`understudy retarget`, \
                                       `understudy stitch`); the environment resamples it to its control rate"
                .into(),
            Self::Robot(e) => e.hint(),
        }
    }
}
