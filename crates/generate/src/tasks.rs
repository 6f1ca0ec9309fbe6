//! Many tasks at once: `tasks.toml` lists `[[task]]` entries, each a prompt with optional name,
//! variation count and video parameters; planning turns them into jobs.

use std::collections::BTreeSet;
use std::path::Path;

use serde::Deserialize;

use crate::error::{GenerateError, Result, toml_message};
use crate::job::{Job, VideoParams, task_slug};
use crate::prompt::Prompts;

/// One task: what the person does, and how many videos of it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Folder name for its videos (default: made from the prompt).
    pub name: Option<String>,
    pub prompt: String,
    pub variations: Option<u32>,
    pub duration_secs: Option<u32>,
    pub aspect_ratio: Option<String>,
    pub resolution: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TasksFile {
    task: Vec<TaskSpec>,
}

/// Reads a tasks file; names must be unique and prompts non-empty.
pub fn load_tasks(path: &Path) -> Result<Vec<TaskSpec>> {
    let hint = "each [[task]] needs a prompt; optional: name, variations, duration_secs, aspect_ratio, resolution";
    let text =
        std::fs::read_to_string(path).map_err(|e| GenerateError::file(path, format!("cannot read: {e}"), hint))?;
    let file: TasksFile =
        toml::from_str(&text).map_err(|e| GenerateError::file(path, toml_message(&text, &e), hint))?;
    let mut names = BTreeSet::new();
    for (i, task) in file.task.iter().enumerate() {
        if task.prompt.trim().is_empty() {
            return Err(GenerateError::file(path, format!("task {} has an empty prompt", i + 1), hint));
        }
        if task.variations == Some(0) {
            return Err(GenerateError::file(path, format!("task {} asks for 0 variations", i + 1), hint));
        }
        let name = task.name.clone().unwrap_or_else(|| task_slug(&task.prompt));
        if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
            return Err(GenerateError::file(path, format!("task {}: `{name}` cannot be a folder name", i + 1), hint));
        }
        if !names.insert(name.clone()) {
            return Err(GenerateError::file(
                path,
                format!("two tasks are named `{name}`"),
                "give each task its own name",
            ));
        }
    }
    if file.task.is_empty() {
        return Err(GenerateError::file(path, "no [[task]] entries", hint));
    }
    Ok(file.task)
}

/// The jobs for `tasks`: `default_variations` and `defaults` where a task does not say.
pub fn plan_jobs(
    tasks: &[TaskSpec],
    default_variations: u32,
    defaults: &VideoParams,
    prompts: &Prompts,
    safety_rewordings: usize,
    backend: &str,
    model: &str,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    for task in tasks {
        let name = task.name.clone().unwrap_or_else(|| task_slug(&task.prompt));
        let params = VideoParams {
            duration_secs: task.duration_secs.unwrap_or(defaults.duration_secs),
            aspect_ratio: task.aspect_ratio.clone().unwrap_or_else(|| defaults.aspect_ratio.clone()),
            resolution: task.resolution.clone().unwrap_or_else(|| defaults.resolution.clone()),
        };
        for variation in 1..=task.variations.unwrap_or(default_variations) {
            let p = prompts.job_prompts(&task.prompt, variation, safety_rewordings);
            jobs.push(Job::new(
                &name,
                task.prompt.trim(),
                variation,
                backend,
                model,
                params.clone(),
                p.prompt,
                p.negative_prompt,
                p.rewordings,
            ));
        }
    }
    jobs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_files_are_checked_and_planned() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tasks.toml");
        std::fs::write(
            &path,
            "[[task]]\nprompt = \"a person waves\"\nvariations = 3\n\n[[task]]\nname = \"box\"\nprompt = \"a person boxes\"\nduration_secs = 4\n",
        )
        .unwrap();
        let tasks = load_tasks(&path).unwrap();
        let jobs = plan_jobs(&tasks, 2, &VideoParams::default(), &Prompts::built_in(), 1, "veo", "m");
        let names: Vec<(String, u32, u32)> =
            jobs.iter().map(|j| (j.task.clone(), j.variation, j.params.duration_secs)).collect();
        assert_eq!(
            names,
            [
                ("person-waves".into(), 1, 8),
                ("person-waves".into(), 2, 8),
                ("person-waves".into(), 3, 8),
                ("box".into(), 1, 4),
                ("box".into(), 2, 4)
            ]
        );
        std::fs::write(&path, "[[task]]\nprompt = \"a\"\n[[task]]\nprompt = \"a\"\n").unwrap();
        assert!(load_tasks(&path).unwrap_err().to_string().contains("two tasks are named `task`"));
        std::fs::write(&path, "[[task]]\nprompt = \"a person waves\"\nvariation = 3\n").unwrap();
        let err = load_tasks(&path).unwrap_err().to_string();
        assert!(err.contains("tasks.toml: line 3: unknown field `variation`"), "{err}");
    }
}
