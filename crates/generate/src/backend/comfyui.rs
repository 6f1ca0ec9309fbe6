//! A ComfyUI server running an open video model (Wan 2.x by default): `POST /prompt {"prompt":
//! <API-format workflow>, "client_id"}` → `prompt_id`; `GET /history/{prompt_id}` is `{}` until
//! the run ends, then lists its outputs; each is fetched with `GET /view?filename=&subfolder=&type=`.
//!
//! The workflow is a template: string values `{{prompt}}`, `{{negative_prompt}}`, `{{seed}}`,
//! `{{width}}`, `{{height}}`, `{{frames}}`, `{{fps}}` and `{{filename_prefix}}` are filled per job
//! (a value that is exactly one numeric placeholder becomes a JSON number).

use std::io::Write;
use std::path::{Path, PathBuf};

use reqwest::header::HeaderMap;
use serde::Deserialize;
use serde_json::{Value, json};

use super::http::Http;
use super::{Backend, BackendError, HttpTimeouts, Limits, Poll};
use crate::error::{GenerateError, Result};
use crate::job::{Job, VideoSource};
use crate::secret::Secret;

/// The built-in Wan 2.1 text-to-video workflow (1.3B, ComfyUI's API format).
pub const WAN_WORKFLOW: &str = include_str!("../../assets/wan21_t2v.json");

const TEXT_PLACEHOLDERS: [&str; 3] = ["prompt", "negative_prompt", "filename_prefix"];
const NUMBER_PLACEHOLDERS: [&str; 5] = ["seed", "width", "height", "frames", "fps"];

/// The `[comfyui]` section of the generation config.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComfyUiConfig {
    pub endpoint: String,
    /// An API-format workflow template (default: the built-in Wan 2.1 text-to-video).
    pub workflow: Option<PathBuf>,
    pub model: String,
    /// Frame rate of the model's output (Wan: 16).
    pub fps: u32,
    pub max_concurrent: usize,
    pub requests_per_minute: f64,
    pub price_per_second_usd: f64,
}

impl Default for ComfyUiConfig {
    fn default() -> Self {
        Self {
            endpoint: "http://127.0.0.1:8188".into(),
            workflow: None,
            model: "wan2.1-t2v-1.3b".into(),
            fps: 16,
            max_concurrent: 1,
            requests_per_minute: 60.0,
            price_per_second_usd: 0.0,
        }
    }
}

pub struct ComfyUi {
    config: ComfyUiConfig,
    workflow: Value,
    http: Http,
}

impl ComfyUi {
    pub fn new(config: ComfyUiConfig, timeouts: HttpTimeouts) -> Result<Self> {
        let (text, origin) = match &config.workflow {
            Some(path) => (
                std::fs::read_to_string(path).map_err(|e| {
                    GenerateError::file(
                        path,
                        format!("cannot read: {e}"),
                        "export the workflow with ComfyUI's \"Save (API)\"",
                    )
                })?,
                path.clone(),
            ),
            None => (WAN_WORKFLOW.to_string(), PathBuf::from("<built-in Wan 2.1 workflow>")),
        };
        let workflow = parse_workflow(&text, &origin)?;
        let http = Http::new(timeouts, Vec::new()).map_err(|m| GenerateError::setting(m, "check the TLS setup"))?;
        Ok(Self { config, workflow, http })
    }

    fn base(&self) -> &str {
        self.config.endpoint.trim_end_matches('/')
    }

    /// Frame size for the job: 480p → 832×480, 720p → 1280×720, 1080p → 1920×1080 (portrait swaps).
    fn frame_size(job: &Job) -> (u32, u32) {
        let (long, short) = match job.params.resolution.as_str() {
            "480p" => (832, 480),
            "1080p" => (1920, 1080),
            _ => (1280, 720),
        };
        if job.params.aspect_ratio == "9:16" { (short, long) } else { (long, short) }
    }

    /// The workflow with the job's values filled in: the `prompt` of the `/prompt` request.
    pub fn workflow_for(&self, job: &Job, prompt: &str) -> Value {
        let (width, height) = Self::frame_size(job);
        // Wan's latent video holds 4k + 1 frames.
        let frames = (job.params.duration_secs * self.config.fps).div_ceil(4) * 4 + 1;
        let numbers = [
            ("seed", u64::from(job.seed)),
            ("width", u64::from(width)),
            ("height", u64::from(height)),
            ("frames", u64::from(frames)),
            ("fps", u64::from(self.config.fps)),
        ];
        let texts = [
            ("prompt", prompt.to_string()),
            ("negative_prompt", job.negative_prompt.clone()),
            ("filename_prefix", format!("understudy/{}", job.id)),
        ];
        let mut workflow = self.workflow.clone();
        fill(&mut workflow, &numbers, &texts);
        workflow
    }

    pub fn request_body(&self, job: &Job, prompt: &str) -> Value {
        json!({ "prompt": self.workflow_for(job, prompt), "client_id": format!("understudy-{}", job.id) })
    }
}

impl Backend for ComfyUi {
    fn name(&self) -> &'static str {
        "comfyui"
    }

    fn model(&self) -> &str {
        &self.config.model
    }

    fn limits(&self) -> Limits {
        Limits { max_concurrent: self.config.max_concurrent, requests_per_minute: self.config.requests_per_minute }
    }

    fn price_per_second_usd(&self) -> f64 {
        self.config.price_per_second_usd
    }

    fn check(&self, job: &Job) -> Result<(), String> {
        if !(1..=60).contains(&job.params.duration_secs) {
            return Err(format!("{} s is not a clip length a local model makes (1–60 s)", job.params.duration_secs));
        }
        Ok(())
    }

    fn submit(&self, job: &Job, prompt: &str) -> Result<String, BackendError> {
        let request = self.http.client().post(format!("{}/prompt", self.base())).json(&self.request_body(job, prompt));
        let answer = self.http.json(request, "submit")?;
        if let Some(errors) = answer.get("node_errors").filter(|e| e.as_object().is_some_and(|o| !o.is_empty())) {
            return Err(BackendError::fatal(format!("submit: the workflow was refused: {errors}")));
        }
        match answer["prompt_id"].as_str() {
            Some(id) if !id.is_empty() => Ok(id.to_string()),
            _ => Err(BackendError::fatal(format!("submit: the answer has no prompt_id: {answer}"))),
        }
    }

    fn poll(&self, operation: &str) -> Result<Poll, BackendError> {
        let request = self.http.client().get(format!("{}/history/{operation}", self.base()));
        let answer = self.http.json(request, "poll")?;
        let Some(entry) = answer.get(operation) else { return Ok(Poll::Running) };
        let status = &entry["status"];
        if status["status_str"].as_str() == Some("error") {
            let message = status["messages"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|m| m[0].as_str() == Some("execution_error"))
                .filter_map(|m| m[1]["exception_message"].as_str())
                .next()
                .unwrap_or("the workflow failed");
            return Ok(Poll::Failed { message: format!("ComfyUI: {}", message.trim()) });
        }
        if !status["completed"].as_bool().unwrap_or(true) {
            return Ok(Poll::Running);
        }
        let mut videos = Vec::new();
        for node in entry["outputs"].as_object().into_iter().flat_map(|o| o.values()) {
            for key in ["videos", "gifs", "images"] {
                for file in node[key].as_array().into_iter().flatten() {
                    let filename = file["filename"].as_str().unwrap_or_default();
                    let lower = filename.to_ascii_lowercase();
                    if [".mp4", ".webm", ".mov", ".mkv"].iter().any(|ext| lower.ends_with(ext)) {
                        videos.push(VideoSource::Comfy {
                            filename: filename.to_string(),
                            subfolder: file["subfolder"].as_str().unwrap_or_default().to_string(),
                            folder_type: file["type"].as_str().unwrap_or("output").to_string(),
                        });
                    }
                }
            }
        }
        if videos.is_empty() {
            return Ok(Poll::Failed {
                message: "the workflow finished without a video output (check its save node)".into(),
            });
        }
        Ok(Poll::Done(videos))
    }

    fn download(&self, source: &VideoSource, out: &mut dyn Write) -> Result<u64, BackendError> {
        let VideoSource::Comfy { filename, subfolder, folder_type } = source else {
            return Err(BackendError::fatal(format!("ComfyUI does not give {source:?} videos")));
        };
        let query: String = url::form_urlencoded::Serializer::new(String::new())
            .append_pair("filename", filename)
            .append_pair("subfolder", subfolder)
            .append_pair("type", folder_type)
            .finish();
        self.http.download(&format!("{}/view?{query}", self.base()), &HeaderMap::new(), out)
    }

    fn secrets(&self) -> Vec<Secret> {
        Vec::new()
    }
}

fn parse_workflow(text: &str, origin: &Path) -> Result<Value> {
    let hint = "export the workflow with ComfyUI's \"Save (API)\" and put {{prompt}} where the positive text goes";
    let workflow: Value = serde_json::from_str(text)
        .map_err(|e| GenerateError::file(origin, format!("not JSON (line {}): {e}", e.line()), hint))?;
    let nodes = workflow
        .as_object()
        .ok_or_else(|| GenerateError::file(origin, "not an API-format workflow (expected an object of nodes)", hint))?;
    if let Some((id, _)) = nodes.iter().find(|(_, node)| node.get("class_type").is_none()) {
        return Err(GenerateError::file(
            origin,
            format!("node {id} has no class_type: this is not the API format"),
            hint,
        ));
    }
    let mut found = Vec::new();
    collect_placeholders(&workflow, &mut found);
    if let Some(unknown) =
        found.iter().find(|p| !TEXT_PLACEHOLDERS.contains(&p.as_str()) && !NUMBER_PLACEHOLDERS.contains(&p.as_str()))
    {
        return Err(GenerateError::file(origin, format!("unknown placeholder {{{{{unknown}}}}}"), hint));
    }
    if !found.iter().any(|p| p == "prompt") {
        return Err(GenerateError::file(origin, "{{prompt}} appears nowhere, so the prompt would never be sent", hint));
    }
    Ok(workflow)
}

fn collect_placeholders(value: &Value, found: &mut Vec<String>) {
    match value {
        Value::String(s) => {
            let mut rest = s.as_str();
            while let Some(start) = rest.find("{{") {
                let Some(end) = rest[start + 2..].find("}}") else { break };
                found.push(rest[start + 2..start + 2 + end].trim().to_string());
                rest = &rest[start + 2 + end + 2..];
            }
        }
        Value::Array(items) => items.iter().for_each(|v| collect_placeholders(v, found)),
        Value::Object(map) => map.values().for_each(|v| collect_placeholders(v, found)),
        _ => {}
    }
}

fn fill(value: &mut Value, numbers: &[(&str, u64)], texts: &[(&str, String)]) {
    match value {
        Value::String(s) => {
            if let Some((_, n)) = numbers.iter().find(|(name, _)| *s == format!("{{{{{name}}}}}")) {
                *value = Value::from(*n);
                return;
            }
            let mut filled = s.clone();
            for (name, text) in texts {
                filled = filled.replace(&format!("{{{{{name}}}}}"), text);
            }
            for (name, n) in numbers {
                filled = filled.replace(&format!("{{{{{name}}}}}"), &n.to_string());
            }
            *s = filled;
        }
        Value::Array(items) => items.iter_mut().for_each(|v| fill(v, numbers, texts)),
        Value::Object(map) => map.values_mut().for_each(|v| fill(v, numbers, texts)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workflows_without_the_prompt_or_with_unknown_placeholders_are_refused() {
        let origin = Path::new("wf.json");
        assert!(parse_workflow(WAN_WORKFLOW, origin).is_ok());
        let err = parse_workflow(&WAN_WORKFLOW.replace("{{prompt}}", "a dog"), origin).unwrap_err();
        assert!(err.to_string().contains("{{prompt}} appears nowhere"), "{err}");
        let err = parse_workflow(&WAN_WORKFLOW.replace("{{fps}}", "{{rate}}"), origin).unwrap_err();
        assert_eq!(err.to_string(), "wf.json: unknown placeholder {{rate}}");
        let err = parse_workflow(r#"{"1": {"inputs": {}}}"#, origin).unwrap_err();
        assert!(err.to_string().contains("node 1 has no class_type"), "{err}");
        let err = parse_workflow("{\n\"1\": ", origin).unwrap_err();
        assert!(err.to_string().contains("not JSON (line 2)"), "{err}");
    }
}
