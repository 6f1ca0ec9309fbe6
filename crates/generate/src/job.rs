//! A job: one video to generate, with everything needed to resume it after an interruption.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// What the backend is asked for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VideoParams {
    pub duration_secs: u32,
    /// `"16:9"` or `"9:16"`.
    pub aspect_ratio: String,
    /// `"720p"` or `"1080p"`.
    pub resolution: String,
}

impl Default for VideoParams {
    fn default() -> Self {
        Self { duration_secs: 8, aspect_ratio: "16:9".into(), resolution: "720p".into() }
    }
}

/// Where a job stands. Only `Pending` jobs are submitted; `Submitted` ones are polled, never sent
/// again, so a re-run pays for nothing twice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Pending,
    Submitted,
    Done,
    /// Refused by the backend's safety filter with every rewording tried.
    Blocked,
    Failed,
}

impl JobState {
    pub fn is_final(self) -> bool {
        matches!(self, Self::Done | Self::Blocked | Self::Failed)
    }
}

/// One submission of the job and how it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attempt {
    pub prompt: String,
    pub operation: String,
    pub submitted_unix_secs: u64,
    /// `running` until known, then `done`, `blocked: …`, `failed: …` or `not finished: …`.
    pub outcome: String,
}

/// A finished video, as checked after download.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VideoInfo {
    pub bytes: u64,
    pub container: String,
    pub codec: String,
    pub width: u32,
    pub height: u32,
    pub frames: u64,
    pub fps: f64,
    pub duration_secs: f64,
}

/// Where a finished operation's video can be fetched (inline videos are written on receipt and
/// never stored here).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VideoSource {
    /// An HTTP(S) URL fetched with the backend's credentials on its own origin.
    Url { url: String },
    /// A Cloud Storage object (`gs://bucket/object`), fetched through the storage JSON API.
    Gcs { uri: String },
    /// A ComfyUI output file (`/view?filename=&subfolder=&type=`).
    Comfy { filename: String, subfolder: String, folder_type: String },
    /// A file on this machine (the folder backend).
    Local { path: String },
    /// Bytes that came in the operation's answer (Vertex without a storage URI).
    #[serde(skip)]
    Inline { bytes: Vec<u8>, mime_type: String },
}

impl VideoSource {
    /// The file extension the video will be saved with.
    pub fn extension(&self) -> &'static str {
        let name = match self {
            Self::Url { url } => url.split('?').next().unwrap_or_default(),
            Self::Gcs { uri } => uri.as_str(),
            Self::Comfy { filename, .. } => filename.as_str(),
            Self::Local { path } => path.as_str(),
            Self::Inline { mime_type, .. } => return if mime_type.contains("webm") { "webm" } else { "mp4" },
        };
        let lower = name.to_ascii_lowercase();
        ["webm", "mov", "mkv"].into_iter().find(|ext| lower.ends_with(&format!(".{ext}"))).unwrap_or("mp4")
    }
}

/// One video to generate: its task, variation, prompts, backend and where it stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// Content address of (backend, model, task, variation, prompts, params): the same command
    /// gives the same ids, which is how a re-run finds its jobs.
    pub id: String,
    pub task: String,
    pub user_prompt: String,
    /// 1-based.
    pub variation: u32,
    pub backend: String,
    pub model: String,
    pub params: VideoParams,
    /// The seed sent to backends that take one (Vertex, ComfyUI), derived from the id.
    pub seed: u32,
    pub prompt: String,
    pub negative_prompt: String,
    /// Prompts for safety retries, used in order.
    pub rewordings: Vec<String>,
    pub state: JobState,
    /// The operation being polled while `Submitted` (and kept after a failed download, so the
    /// video is fetched again rather than paid for again).
    pub operation: Option<String>,
    pub attempts: Vec<Attempt>,
    pub video: Option<VideoSource>,
    /// The saved video, relative to the job store's folder.
    pub output: Option<String>,
    pub info: Option<VideoInfo>,
    /// Seconds of video the backend has charged for (finished operations; refusals are free).
    pub charged_secs: f64,
    /// The last problem, for `understudy jobs`.
    pub error: Option<String>,
}

impl Job {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        task: &str,
        user_prompt: &str,
        variation: u32,
        backend: &str,
        model: &str,
        params: VideoParams,
        prompt: String,
        negative_prompt: String,
        rewordings: Vec<String>,
    ) -> Self {
        let identity = serde_json::json!({
            "backend": backend, "model": model, "task": task, "variation": variation,
            "prompt": prompt, "negative_prompt": negative_prompt, "params": params,
        });
        let digest = Sha256::digest(identity.to_string().as_bytes());
        let id: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
        let seed = u32::from_le_bytes([digest[8], digest[9], digest[10], digest[11]]);
        Self {
            id,
            task: task.to_string(),
            user_prompt: user_prompt.to_string(),
            variation,
            backend: backend.to_string(),
            model: model.to_string(),
            params,
            seed,
            prompt,
            negative_prompt,
            rewordings,
            state: JobState::Pending,
            operation: None,
            attempts: Vec::new(),
            video: None,
            output: None,
            info: None,
            charged_secs: 0.0,
            error: None,
        }
    }

    /// Safety refusals so far.
    pub fn blocked_attempts(&self) -> usize {
        self.attempts.iter().filter(|a| a.outcome.starts_with("blocked")).count()
    }

    /// Operations that ended in an error so far.
    pub fn failed_operations(&self) -> usize {
        self.attempts.iter().filter(|a| a.outcome.starts_with("failed")).count()
    }

    /// Where the video is saved: `TASK/vNN-ID.EXT`.
    pub fn output_path(&self, extension: &str) -> String {
        format!("{}/v{:02}-{}.{extension}", self.task, self.variation, &self.id[..6])
    }
}

/// A name safe as a folder: lower-case words of the prompt joined by `-`, at most 40 characters.
pub fn task_slug(prompt: &str) -> String {
    let mut slug = String::new();
    for word in prompt.split(|c: char| !c.is_ascii_alphanumeric()).filter(|w| !w.is_empty()) {
        let word = word.to_ascii_lowercase();
        if matches!(word.as_str(), "a" | "an" | "the") {
            continue;
        }
        if !slug.is_empty() && slug.len() + 1 + word.len() > 40 {
            break;
        }
        if !slug.is_empty() {
            slug.push('-');
        }
        slug.push_str(&word[..word.len().min(40)]);
    }
    if slug.is_empty() { "task".into() } else { slug }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_short_folder_names() {
        assert_eq!(
            task_slug("a person picks up a box and puts it on a table"),
            "person-picks-up-box-and-puts-it-on-table"
        );
        assert_eq!(task_slug("A man does a BACKFLIP!"), "man-does-backflip");
        assert_eq!(task_slug("!!!"), "task");
    }

    #[test]
    fn ids_follow_the_content_and_sources_know_their_extension() {
        let make = |variation| {
            Job::new("t", "t", variation, "veo", "m", VideoParams::default(), "p".into(), "n".into(), vec![])
        };
        assert_eq!(make(1).id, make(1).id);
        assert_ne!(make(1).id, make(2).id);
        assert_eq!(make(1).id.len(), 16);
        let comfy = VideoSource::Comfy {
            filename: "wan_00001_.webm".into(),
            subfolder: String::new(),
            folder_type: "output".into(),
        };
        assert_eq!(comfy.extension(), "webm");
        assert_eq!(VideoSource::Url { url: "https://x/files/abc:download?alt=media".into() }.extension(), "mp4");
    }
}
