//! Video → 3D human motion, on any machine: ffmpeg decodes, BlazePose GHUM (through ONNX Runtime)
//! finds 33 landmarks per frame in a crop that follows the person, and a skeleton with constant bone
//! lengths is fitted to them, grounded on a flat floor seen by a static camera.
//!
//! * [`video`]: `ffprobe` facts and a streaming `ffmpeg` frame reader (rate and working size).
//! * [`model`]: the landmark model, its I/O contract checked at load.
//! * [`roi`], [`tracker`]: the rotated crop and the person tracking that places it.
//! * [`filter`], [`fit`]: One-Euro smoothing and the skeleton fit.
//! * [`extract`]: the whole run with its plausibility report; [`overlay`]: landmarks drawn on the
//!   video; [`bench`]: extraction speed against bare model inference.
//!
//! The heavy world-grounded SMPL-X estimators (GVHMR, WHAM, PromptHMR) are read from their npz
//! files by `understudy-formats`, not run here.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod bench;
mod error;
pub mod extract;
pub mod filter;
pub mod fit;
pub mod landmarks;
pub mod model;
pub mod overlay;
pub mod roi;
pub mod tracker;
pub mod video;

pub use error::{Result, VisionError};
pub use extract::{ExtractOptions, Extraction, PlausibilityReport, extract};
pub use model::{ModelSize, PoseModel, resolve_model};
