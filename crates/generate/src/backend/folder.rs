//! A folder of videos someone already has (made elsewhere, or by hand): job `i` of a task takes the
//! `i`-th video (by name) of `FOLDER/TASK/` when that folder exists, else of `FOLDER/`. Nothing is
//! charged; each video is still checked like a generated one.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{Backend, BackendError, Limits, Poll};
use crate::job::{Job, VideoSource};
use crate::secret::Secret;

const VIDEO_EXTENSIONS: [&str; 4] = ["mp4", "webm", "mov", "mkv"];

/// The `[folder]` section of the generation config.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FolderConfig {
    pub path: Option<PathBuf>,
}

pub struct Folder {
    root: PathBuf,
}

impl Folder {
    pub fn new(root: PathBuf) -> Self {
        Self { root }
    }

    fn videos_in(dir: &Path) -> Vec<PathBuf> {
        let mut videos: Vec<PathBuf> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|entry| entry.path())
            .filter(|p| {
                p.is_file()
                    && p.extension()
                        .is_some_and(|x| VIDEO_EXTENSIONS.contains(&x.to_string_lossy().to_ascii_lowercase().as_str()))
            })
            .collect();
        videos.sort();
        videos
    }
}

impl Backend for Folder {
    fn name(&self) -> &'static str {
        "folder"
    }

    fn model(&self) -> &str {
        "existing videos"
    }

    fn limits(&self) -> Limits {
        Limits { max_concurrent: 2, requests_per_minute: f64::INFINITY }
    }

    fn price_per_second_usd(&self) -> f64 {
        0.0
    }

    fn check(&self, _job: &Job) -> Result<(), String> {
        Ok(())
    }

    fn submit(&self, job: &Job, _prompt: &str) -> Result<String, BackendError> {
        let task_dir = self.root.join(&job.task);
        let dir = if task_dir.is_dir() { task_dir } else { self.root.clone() };
        let videos = Self::videos_in(&dir);
        match videos.get((job.variation as usize).saturating_sub(1)) {
            Some(video) => Ok(video.to_string_lossy().into_owned()),
            None => Err(BackendError::fatal(format!(
                "{} holds {} videos ({}), not the {} this task asks for",
                dir.display(),
                videos.len(),
                VIDEO_EXTENSIONS.join("/"),
                job.variation
            ))),
        }
    }

    fn poll(&self, operation: &str) -> Result<Poll, BackendError> {
        Ok(Poll::Done(vec![VideoSource::Local { path: operation.to_string() }]))
    }

    fn download(&self, source: &VideoSource, out: &mut dyn Write) -> Result<u64, BackendError> {
        let VideoSource::Local { path } = source else {
            return Err(BackendError::fatal(format!("the folder backend does not give {source:?} videos")));
        };
        let mut file = std::fs::File::open(path).map_err(|e| BackendError::fatal(format!("{path}: {e}")))?;
        std::io::copy(&mut file, out).map_err(|e| BackendError::fatal(format!("{path}: {e}")))
    }

    fn secrets(&self) -> Vec<Secret> {
        Vec::new()
    }
}
