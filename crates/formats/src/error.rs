use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file a problem is.
#[derive(Debug, Clone, PartialEq)]
pub enum Location {
    /// 1-based text line.
    Line(usize),
    /// 0-based motion frame.
    Frame(usize),
    /// An array (npz) or dictionary key (pickle).
    Key(String),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Line(line) => write!(f, "line {line}"),
            Self::Frame(frame) => write!(f, "frame {frame}"),
            Self::Key(key) => write!(f, "`{key}`"),
        }
    }
}

/// A file that could not be read or written: which file, where in it, what was expected, and a hint.
#[derive(Debug, Clone, PartialEq)]
pub struct FormatError {
    pub path: PathBuf,
    pub location: Option<Location>,
    pub message: String,
    pub hint: String,
}

impl FormatError {
    pub fn new(path: &Path, location: Option<Location>, message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self { path: path.to_path_buf(), location, message: message.into(), hint: hint.into() }
    }

    pub fn at_line(path: &Path, line: usize, message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self::new(path, Some(Location::Line(line)), message, hint)
    }

    pub fn io(path: &Path, error: &std::io::Error) -> Self {
        let hint = match error.kind() {
            std::io::ErrorKind::NotFound => "check the path",
            std::io::ErrorKind::PermissionDenied => "check the file's permissions",
            _ => "check that the file is complete and readable",
        };
        Self::new(path, None, error.to_string(), hint)
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(location) = &self.location {
            write!(f, ", {location}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for FormatError {}

pub type Result<T> = std::result::Result<T, FormatError>;
