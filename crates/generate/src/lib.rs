//! Prompt-driven video generation: the seed paper's first stage, made resumable.
//!
//! A task's user prompt is wrapped in an instruction prompt that fixes what 3D reconstruction
//! needs (one person, whole body in frame, static camera, plain background, natural speed), and
//! variation strategies (who, how, how fast, from where) make N variations N different videos
//! ([`prompt`]). Each video is a [`job::Job`] in a [`store::JobStore`] on disk; the
//! [`runner`] drives jobs through any [`backend::Backend`] — Veo on the Gemini API or Vertex AI,
//! a ComfyUI server, a folder of existing videos — with retries and backoff on 429/5xx and
//! timeouts, rewording after safety refusals, concurrency and rate limits, and a decode check
//! before a job is done. Re-running the same command resumes: submitted operations are polled,
//! never paid for again.
//!
//! Credentials are [`secret::Secret`]s: they print as `<redacted>` and are scrubbed from every
//! server message before it reaches a job file.
//!
//! Nothing here runs unless asked: the network is touched only by [`runner::run`].

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod backend;
pub mod config;
pub mod error;
pub mod job;
pub mod prompt;
pub mod runner;
pub mod secret;
pub mod store;
pub mod tasks;
pub mod video_check;

pub use config::{BackendKind, GenerateConfig};
pub use error::GenerateError;
pub use job::{Job, JobState, VideoParams};
pub use prompt::Prompts;
pub use store::{JobStore, read_jobs};
