use std::path::{Path, PathBuf};

/// What went wrong in generation, with a hint the user can act on ([`GenerateError::hint`]).
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// A config, tasks or prompts file that does not say what it must.
    #[error("{}: {message}", file.display())]
    File { file: PathBuf, message: String, hint: String },
    /// A setting that is missing or out of range (a key, a project, a duration the model refuses).
    #[error("{message}")]
    Setting { message: String, hint: String },
    /// The job store could not be read or written.
    #[error("{}: {source}", path.display())]
    Store { path: PathBuf, source: std::io::Error },
    /// Another process holds the job store.
    #[error("{}: another `understudy generate` is working on this folder", path.display())]
    Busy { path: PathBuf },
}

impl GenerateError {
    pub fn file(file: &Path, message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self::File { file: file.to_path_buf(), message: message.into(), hint: hint.into() }
    }

    pub fn setting(message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self::Setting { message: message.into(), hint: hint.into() }
    }

    pub fn store(path: &Path, source: std::io::Error) -> Self {
        Self::Store { path: path.to_path_buf(), source }
    }

    pub fn hint(&self) -> String {
        match self {
            Self::File { hint, .. } | Self::Setting { hint, .. } => hint.clone(),
            Self::Store { .. } => "check that the folder exists and is writable".into(),
            Self::Busy { .. } => "wait for the other run to finish; its jobs are in the same folder".into(),
        }
    }
}

pub type Result<T, E = GenerateError> = std::result::Result<T, E>;

/// `line N: message` for a TOML error in `text`.
pub(crate) fn toml_message(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => format!("line {}: {}", text[..span.start].matches('\n').count() + 1, e.message()),
        None => e.message().to_string(),
    }
}
