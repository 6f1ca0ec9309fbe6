//! The pipeline's tasks file: what to teach (`[[task]]`: a prompt, and videos or human motions
//! you already have) and how (`[generate]`, `[extract]`, `[judge]`, `[train]`). Every section and
//! field but `task.prompt` has a default; unknown fields are errors, so a typo is not ignored.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::failure::Failure;
use crate::generate_cmd::BackendArg;
use crate::pipeline::judge::JudgeLimits;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TasksFile {
    #[serde(default)]
    pub robot: RobotSection,
    #[serde(default)]
    pub generate: GenerateSection,
    #[serde(default)]
    pub extract: ExtractSection,
    #[serde(default)]
    pub judge: JudgeLimits,
    #[serde(default)]
    pub train: TrainSection,
    pub task: Vec<TaskEntry>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// A built-in robot name or a robot TOML.
    pub name: String,
}

impl Default for RobotSection {
    fn default() -> Self {
        Self { name: "g1".into() }
    }
}

/// Video generation for tasks that give only a prompt (see `understudy generate`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenerateSection {
    /// `veo`, `vertex`, `comfyui` or `folder`.
    pub backend: BackendArg,
    /// The backend's base URL (or the folder, for `folder`).
    pub endpoint: Option<String>,
    /// Generation config TOML (default: as `understudy generate`).
    pub config: Option<PathBuf>,
    /// Videos per prompt, where a task does not say.
    pub variations: u32,
    pub duration_secs: u32,
    pub aspect_ratio: String,
    pub resolution: String,
}

impl Default for GenerateSection {
    fn default() -> Self {
        Self {
            backend: BackendArg::Veo,
            endpoint: None,
            config: None,
            variations: 4,
            duration_secs: 8,
            aspect_ratio: "16:9".into(),
            resolution: "720p".into(),
        }
    }
}

/// Video → human motion (see `understudy extract`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractSection {
    /// `lite`, `full`, `heavy` or an `.onnx` path.
    pub model: String,
    pub fps: f64,
    pub fov_deg: f64,
}

impl Default for ExtractSection {
    fn default() -> Self {
        Self { model: "full".into(), fps: 30.0, fov_deg: 60.0 }
    }
}

/// Stitching, training and evaluation of each task's kept clips.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSection {
    /// `auto` (from the joint limits) or seconds.
    pub transition_secs: String,
    /// The stitched sequence smoothed by a zero-phase Gaussian of this σ (seconds) before
    /// training (`understudy convert --smooth-secs`): 40 ms takes out the retargeter's
    /// frame-to-frame chatter, which asks the motors and the floor for what they cannot give
    /// (docs/RESULTS.md, eleventh run); 0 trains on the sequence as retargeted.
    pub smooth_secs: f64,
    pub envs: usize,
    /// PPO iterations (a fixed count, so a re-run reproduces the policy).
    pub iterations: u64,
    pub checkpoint_every: u64,
    pub env_config: Option<PathBuf>,
    pub ppo_config: Option<PathBuf>,
    pub eval_episodes: usize,
}

impl Default for TrainSection {
    fn default() -> Self {
        Self {
            transition_secs: "auto".into(),
            smooth_secs: 0.04,
            envs: 64,
            iterations: 1000,
            checkpoint_every: 50,
            env_config: None,
            ppo_config: None,
            eval_episodes: 16,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    /// Folder name for the task (default: made from the prompt).
    pub name: Option<String>,
    pub prompt: String,
    /// Videos to generate for it (when it gives no `videos` or `motions`).
    pub variations: Option<u32>,
    /// Videos you have, relative to the tasks file.
    #[serde(default)]
    pub videos: Vec<PathBuf>,
    /// Human motions you have (BVH, AMASS/GVHMR npz, .umotion), relative to the tasks file.
    #[serde(default)]
    pub motions: Vec<PathBuf>,
    /// Seconds per generated video (default: [generate] duration_secs).
    pub duration_secs: Option<u32>,
    /// PPO iterations for this task (default: [train] iterations; `--iterations` overrides both).
    pub iterations: Option<u64>,
}

/// One task, resolved: its name and where its clips come from.
#[derive(Debug, Clone)]
pub struct Task {
    pub name: String,
    pub prompt: String,
    pub variations: u32,
    pub videos: Vec<PathBuf>,
    pub motions: Vec<PathBuf>,
    pub duration_secs: Option<u32>,
    pub iterations: Option<u64>,
}

impl Task {
    /// Videos are generated only for tasks that bring none of their own.
    pub fn generates(&self) -> bool {
        self.videos.is_empty() && self.motions.is_empty()
    }
}

const HINT: &str = "see docs/PIPELINE.md: [[task]] entries with a prompt and optional name, variations, videos, motions, duration_secs, iterations; sections [robot], [generate], [extract], [judge], [train]";

/// Reads and checks a tasks file; paths in it are relative to its folder.
pub fn load(path: &Path) -> Result<(TasksFile, Vec<Task>), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::new(format!("cannot read {}: {e}", path.display()), "check the path"))?;
    let file: TasksFile = toml::from_str(&text).map_err(|e| {
        let at = e.span().map(|s| text[..s.start].matches('\n').count() + 1);
        let line = at.map_or(String::new(), |l| format!(" line {l}"));
        Failure::new(format!("{}{line}: {}", path.display(), e.message()), HINT)
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    if file.task.is_empty() {
        return Err(Failure::new(format!("{}: no [[task]] entries", path.display()), HINT));
    }
    let mut names = BTreeSet::new();
    let mut tasks = Vec::new();
    for (i, entry) in file.task.iter().enumerate() {
        let what = format!("{}: task {}", path.display(), i + 1);
        if entry.prompt.trim().is_empty() {
            return Err(Failure::new(format!("{what} has an empty prompt"), HINT));
        }
        let name = entry.name.clone().unwrap_or_else(|| understudy_generate::job::task_slug(&entry.prompt));
        if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
            return Err(Failure::new(format!("{what}: `{name}` cannot be a folder name"), HINT));
        }
        if !names.insert(name.clone()) {
            return Err(Failure::new(format!("{what}: two tasks are named `{name}`"), "give each task its own name"));
        }
        let resolve = |files: &[PathBuf]| -> Result<Vec<PathBuf>, Failure> {
            files
                .iter()
                .map(|f| {
                    let full = base.join(f);
                    if full.is_file() {
                        Ok(full)
                    } else {
                        Err(Failure::new(
                            format!("{what} lists {}, which is not a file", full.display()),
                            "paths in a tasks file are relative to its folder",
                        ))
                    }
                })
                .collect()
        };
        let variations = entry.variations.unwrap_or(file.generate.variations);
        if variations == 0 {
            return Err(Failure::new(format!("{what} asks for 0 variations"), "ask for 1 or more"));
        }
        tasks.push(Task {
            name,
            prompt: entry.prompt.trim().to_owned(),
            variations,
            videos: resolve(&entry.videos)?,
            motions: resolve(&entry.motions)?,
            duration_secs: entry.duration_secs,
            iterations: entry.iterations.filter(|&i| i > 0),
        });
    }
    if file.train.envs == 0 || file.train.iterations == 0 || file.train.eval_episodes == 0 {
        return Err(Failure::new(
            format!("{}: [train] envs, iterations and eval_episodes must be at least 1", path.display()),
            HINT,
        ));
    }
    let smooth = file.train.smooth_secs;
    if !(smooth.is_finite() && smooth >= 0.0) {
        return Err(Failure::new(
            format!("{}: [train] smooth_secs = {smooth} is not a duration", path.display()),
            "give the Gaussian's σ in seconds (0.04), or 0 to train on the sequence as retargeted",
        ));
    }
    Ok((file, tasks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_typo_names_its_line_and_paths_resolve_beside_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.bvh"), "x").unwrap();
        let path = dir.path().join("tasks.toml");
        std::fs::write(&path, "[train]\nenvs = 8\n\n[[task]]\nprompt = \"a person waves\"\nmotions = [\"a.bvh\"]\n")
            .unwrap();
        let (file, tasks) = load(&path).unwrap();
        assert_eq!(file.train.envs, 8);
        assert_eq!(file.train.smooth_secs, 0.04, "references are smoothed unless the file says otherwise");
        assert_eq!(tasks[0].name, "person-waves");
        assert_eq!(tasks[0].motions, [dir.path().join("a.bvh")]);
        assert!(!tasks[0].generates());

        std::fs::write(&path, "[train]\nenvs = 8\nepochs = 3\n\n[[task]]\nprompt = \"x\"\n").unwrap();
        let err = load(&path).unwrap_err();
        assert!(err.message.contains("line 3") && err.message.contains("epochs"), "{}", err.message);

        std::fs::write(&path, "[train]\nsmooth_secs = 0.0\n\n[[task]]\nprompt = \"x\"\nmotions = [\"a.bvh\"]\n")
            .unwrap();
        assert_eq!(load(&path).unwrap().0.train.smooth_secs, 0.0);
        std::fs::write(&path, "[train]\nsmooth_secs = -1.0\n\n[[task]]\nprompt = \"x\"\nmotions = [\"a.bvh\"]\n")
            .unwrap();
        let err = load(&path).unwrap_err();
        assert!(err.message.contains("smooth_secs = -1 is not a duration"), "{}", err.message);

        std::fs::write(&path, "[[task]]\nprompt = \"x\"\nvideos = [\"missing.mp4\"]\n").unwrap();
        let err = load(&path).unwrap_err();
        assert!(err.message.contains("missing.mp4") && err.message.contains("task 1"), "{}", err.message);
    }
}
