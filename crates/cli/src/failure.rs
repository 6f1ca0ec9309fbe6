use understudy_formats::FormatError;
use understudy_robot::RobotError;

/// A command that could not finish: what went wrong and what the user can do.
#[derive(Debug)]
pub struct Failure {
    pub message: String,
    pub hint: String,
}

impl Failure {
    pub fn new(message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self { message: message.into(), hint: hint.into() }
    }
}

impl From<FormatError> for Failure {
    fn from(e: FormatError) -> Self {
        Self { message: e.to_string(), hint: e.hint }
    }
}

impl From<RobotError> for Failure {
    fn from(e: RobotError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}

impl From<understudy_track::TrackError> for Failure {
    fn from(e: understudy_track::TrackError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}

pub type Outcome = Result<(), Failure>;

impl From<understudy_learn::LearnError> for Failure {
    fn from(e: understudy_learn::LearnError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}

#[cfg(feature = "view")]
impl From<understudy_view::ViewError> for Failure {
    fn from(e: understudy_view::ViewError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}
