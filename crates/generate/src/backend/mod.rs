//! Video generators behind one trait: submit a job, poll its operation, download the video.
//!
//! Every backend speaks the submit → operation → poll → fetch shape; the runner
//! ([`crate::runner`]) owns retries, rate limits, safety rewording and the job files, so a backend
//! is only its protocol.

mod comfyui;
mod folder;
mod gemini;
mod http;
mod vertex;

use std::io::Write;
use std::time::Duration;

pub use comfyui::{ComfyUi, ComfyUiConfig, WAN_WORKFLOW};
pub use folder::{Folder, FolderConfig};
pub use gemini::{GeminiConfig, GeminiVeo};
pub use vertex::{VertexConfig, VertexVeo};

use crate::job::{Job, VideoSource};
use crate::secret::Secret;

/// How many operations a backend may have in flight and how fast it may be asked for new ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_concurrent: usize,
    /// Submissions per minute across all workers.
    pub requests_per_minute: f64,
}

/// A failed request. `Retryable` ones (HTTP 429 and 5xx, timeouts, dropped connections, cut
/// downloads) are tried again with backoff; `Fatal` ones (a bad key, a refused request) are not.
#[derive(Debug, Clone, PartialEq)]
pub enum BackendError {
    Retryable { message: String, retry_after: Option<Duration> },
    Fatal { message: String },
}

impl BackendError {
    pub fn message(&self) -> &str {
        match self {
            Self::Retryable { message, .. } | Self::Fatal { message } => message,
        }
    }

    pub fn fatal(message: impl Into<String>) -> Self {
        Self::Fatal { message: message.into() }
    }

    pub fn retryable(message: impl Into<String>) -> Self {
        Self::Retryable { message: message.into(), retry_after: None }
    }
}

/// What polling an operation found.
#[derive(Debug, Clone, PartialEq)]
pub enum Poll {
    Running,
    Done(Vec<VideoSource>),
    /// Finished without a video because the safety filter refused it (not charged).
    Blocked {
        reasons: Vec<String>,
    },
    /// Finished with an error (not charged).
    Failed {
        message: String,
    },
}

impl Poll {
    /// The same outcome with its failure message rewritten (to scrub credentials from it).
    pub(crate) fn map_message(self, rewrite: impl FnOnce(String) -> String) -> Self {
        match self {
            Self::Failed { message } => Self::Failed { message: rewrite(message) },
            other => other,
        }
    }
}

pub trait Backend: Send + Sync {
    /// `veo`, `vertex`, `comfyui` or `folder`: the name jobs record.
    fn name(&self) -> &'static str;
    fn model(&self) -> &str;
    fn limits(&self) -> Limits;
    /// For cost estimates; 0 for local backends.
    fn price_per_second_usd(&self) -> f64;
    /// Whether the backend can make this job at all (durations and sizes the model accepts).
    fn check(&self, job: &Job) -> Result<(), String>;
    /// Starts generating `prompt` for `job` and returns the operation name to poll.
    fn submit(&self, job: &Job, prompt: &str) -> Result<String, BackendError>;
    fn poll(&self, operation: &str) -> Result<Poll, BackendError>;
    /// Writes the video into `out`, returning the bytes written.
    fn download(&self, source: &VideoSource, out: &mut dyn Write) -> Result<u64, BackendError>;
    /// The credentials this backend holds, so the runner can scrub them from anything it writes.
    fn secrets(&self) -> Vec<Secret>;
}

/// The shared timeouts of HTTP backends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HttpTimeouts {
    /// One API request (submit, poll): a hung server counts as a retryable failure after this.
    pub request: Duration,
    /// One whole video download.
    pub download: Duration,
}

impl Default for HttpTimeouts {
    fn default() -> Self {
        Self { request: Duration::from_secs(60), download: Duration::from_secs(600) }
    }
}
