use thiserror::Error;

/// A motion whose parts do not agree. Raised once, when the motion is constructed.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum MotionError {
    #[error("frame rate must be positive and finite, got {0}")]
    InvalidFps(f64),
    #[error("a motion needs at least one frame")]
    NoFrames,
    #[error("{what} has {actual} values, expected {expected} ({frames} frames × {per_frame} per frame)")]
    LengthMismatch { what: &'static str, actual: usize, expected: usize, frames: usize, per_frame: usize },
    #[error("joint {index} (`{name}`) has parent {parent}, which does not come before it")]
    ParentOrder { index: usize, name: String, parent: usize },
    #[error("joint name `{0}` appears twice")]
    DuplicateName(String),
    #[error("{from_secs} … {to_secs} s is not a part of a clip that lasts 0 … {duration_secs:.3} s")]
    BadWindow { from_secs: f64, to_secs: f64, duration_secs: f64 },
    #[error("{what} at frame {frame} is not finite")]
    NotFinite { what: &'static str, frame: usize },
}
