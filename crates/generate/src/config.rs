//! The generation config (TOML): one section per backend, `[run]` for waiting and retrying.
//! Credentials come from the environment first, the config file second, and are held as
//! [`Secret`]s from then on.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::backend::{
    Backend, ComfyUi, ComfyUiConfig, Folder, FolderConfig, GeminiConfig, GeminiVeo, HttpTimeouts, VertexConfig,
    VertexVeo,
};
use crate::error::{GenerateError, Result, toml_message};
use crate::runner::RunOptions;
use crate::secret::Secret;
use crate::video_check::CheckOptions;

/// The backends by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendKind {
    /// Veo on the Gemini API.
    Veo,
    /// Veo on Vertex AI.
    Vertex,
    ComfyUi,
    Folder,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenerateConfig {
    pub veo: GeminiConfig,
    pub vertex: VertexConfig,
    pub comfyui: ComfyUiConfig,
    pub folder: FolderConfig,
    pub run: RunConfig,
}

/// The `[run]` section; see [`RunOptions`] for what each does.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub poll_interval_secs: f64,
    pub operation_timeout_secs: f64,
    pub request_timeout_secs: f64,
    pub download_timeout_secs: f64,
    pub max_retries: u32,
    pub backoff_initial_secs: f64,
    pub backoff_max_secs: f64,
    /// Reworded prompts tried after safety refusals.
    pub safety_rewordings: usize,
    pub failed_operation_retries: usize,
    /// Decode every downloaded video with ffprobe before marking its job done.
    pub decode_check: bool,
    pub min_video_bytes: u64,
}

impl Default for RunConfig {
    fn default() -> Self {
        let run = RunOptions::default();
        let timeouts = HttpTimeouts::default();
        Self {
            poll_interval_secs: run.poll_interval.as_secs_f64(),
            operation_timeout_secs: run.operation_timeout.as_secs_f64(),
            request_timeout_secs: timeouts.request.as_secs_f64(),
            download_timeout_secs: timeouts.download.as_secs_f64(),
            max_retries: run.max_retries,
            backoff_initial_secs: run.backoff_initial.as_secs_f64(),
            backoff_max_secs: run.backoff_max.as_secs_f64(),
            safety_rewordings: 2,
            failed_operation_retries: run.failed_operation_retries,
            decode_check: run.check.decode,
            min_video_bytes: run.check.min_bytes,
        }
    }
}

impl RunConfig {
    pub fn options(&self, retry_failed: bool) -> RunOptions {
        RunOptions {
            poll_interval: secs(self.poll_interval_secs),
            operation_timeout: secs(self.operation_timeout_secs),
            max_retries: self.max_retries,
            backoff_initial: secs(self.backoff_initial_secs),
            backoff_max: secs(self.backoff_max_secs),
            failed_operation_retries: self.failed_operation_retries,
            check: CheckOptions { min_bytes: self.min_video_bytes, decode: self.decode_check },
            retry_failed,
        }
    }

    fn timeouts(&self) -> HttpTimeouts {
        HttpTimeouts { request: secs(self.request_timeout_secs), download: secs(self.download_timeout_secs) }
    }
}

fn secs(value: f64) -> Duration {
    Duration::try_from_secs_f64(value.max(0.0)).unwrap_or(Duration::MAX)
}

impl GenerateConfig {
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| GenerateError::file(path, format!("cannot read: {e}"), "pass an existing config TOML"))?;
        let config: Self = toml::from_str(&text).map_err(|e| {
            GenerateError::file(path, toml_message(&text, &e), "sections: [veo], [vertex], [comfyui], [folder], [run]")
        })?;
        config.validate(path)?;
        Ok(config)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let r = &self.run;
        let hint = "times are seconds and must be positive";
        for (name, value) in [
            ("run.poll_interval_secs", r.poll_interval_secs),
            ("run.operation_timeout_secs", r.operation_timeout_secs),
            ("run.request_timeout_secs", r.request_timeout_secs),
            ("run.download_timeout_secs", r.download_timeout_secs),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(GenerateError::file(path, format!("{name} = {value} is not a positive time"), hint));
            }
        }
        for (name, limit) in [
            ("veo.max_concurrent", self.veo.max_concurrent),
            ("vertex.max_concurrent", self.vertex.max_concurrent),
            ("comfyui.max_concurrent", self.comfyui.max_concurrent),
        ] {
            if limit == 0 {
                return Err(GenerateError::file(path, format!("{name} = 0 would never start a job"), "use 1 or more"));
            }
        }
        Ok(())
    }

    /// The configured price per generated second of the backend a job names (0 for local ones).
    pub fn price_per_second_usd(&self, backend: &str) -> f64 {
        match backend {
            "veo" => self.veo.price_per_second_usd,
            "vertex" => self.vertex.price_per_second_usd,
            "comfyui" => self.comfyui.price_per_second_usd,
            _ => 0.0,
        }
    }

    /// The backend, with its endpoint replaced by `endpoint` when given; `env` reads environment
    /// variables (a parameter so tests need not touch the process environment).
    pub fn backend(
        &self,
        kind: BackendKind,
        endpoint: Option<&str>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Box<dyn Backend>> {
        let timeouts = self.run.timeouts();
        let tls = |m: String| GenerateError::setting(m, "check the TLS setup of this machine");
        match kind {
            BackendKind::Veo => {
                let key = credential(env, &["GEMINI_API_KEY", "GOOGLE_API_KEY"], self.veo.api_key.as_deref()).ok_or_else(|| {
                    GenerateError::setting(
                        "no Gemini API key",
                        "export GEMINI_API_KEY (a key from Google AI Studio), or set api_key in the [veo] section of the config",
                    )
                })?;
                let mut config = self.veo.clone();
                if let Some(endpoint) = endpoint {
                    config.endpoint = endpoint.to_string();
                }
                Ok(Box::new(GeminiVeo::new(config, key, timeouts).map_err(tls)?))
            }
            BackendKind::Vertex => {
                let token = credential(
                    env,
                    &["VERTEX_ACCESS_TOKEN", "GOOGLE_OAUTH_ACCESS_TOKEN"],
                    self.vertex.access_token.as_deref(),
                )
                .ok_or_else(|| {
                    GenerateError::setting(
                        "no Vertex AI access token",
                        "export VERTEX_ACCESS_TOKEN=$(gcloud auth print-access-token), or set access_token in [vertex]",
                    )
                })?;
                let project = self.vertex.project.clone().or_else(|| env("GOOGLE_CLOUD_PROJECT")).ok_or_else(|| {
                    GenerateError::setting(
                        "no Google Cloud project for Vertex AI",
                        "set project in [vertex] or export GOOGLE_CLOUD_PROJECT",
                    )
                })?;
                let mut config = self.vertex.clone();
                if let Some(endpoint) = endpoint {
                    config.endpoint = Some(endpoint.to_string());
                }
                Ok(Box::new(VertexVeo::new(config, project, token, timeouts).map_err(tls)?))
            }
            BackendKind::ComfyUi => {
                let mut config = self.comfyui.clone();
                if let Some(endpoint) = endpoint {
                    config.endpoint = endpoint.to_string();
                }
                Ok(Box::new(ComfyUi::new(config, timeouts)?))
            }
            BackendKind::Folder => {
                let root: Option<PathBuf> = endpoint.map(PathBuf::from).or_else(|| self.folder.path.clone());
                let root = root.ok_or_else(|| {
                    GenerateError::setting(
                        "the folder backend needs a folder",
                        "pass --endpoint DIR or set path in [folder]",
                    )
                })?;
                if !root.is_dir() {
                    return Err(GenerateError::file(&root, "not a folder", "pass the folder that holds the videos"));
                }
                Ok(Box::new(Folder::new(root)))
            }
        }
    }
}

fn credential(env: &dyn Fn(&str) -> Option<String>, names: &[&str], configured: Option<&str>) -> Option<Secret> {
    names
        .iter()
        .find_map(|name| env(name))
        .or_else(|| configured.map(str::to_string))
        .map(Secret::new)
        .filter(|s| !s.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_come_from_the_environment_before_the_file_and_a_missing_key_says_where_to_put_one() {
        let config = GenerateConfig::default();
        let none = |_: &str| None;
        let err = config.backend(BackendKind::Veo, None, &none).err().unwrap();
        assert_eq!(err.to_string(), "no Gemini API key");
        assert!(err.hint().contains("GEMINI_API_KEY"));
        let env = |name: &str| (name == "GOOGLE_API_KEY").then(|| "from-env".to_string());
        let from_file = Some("from-file");
        assert_eq!(credential(&env, &["GEMINI_API_KEY", "GOOGLE_API_KEY"], from_file).unwrap().expose(), "from-env");
        assert_eq!(credential(&none, &["GEMINI_API_KEY"], from_file).unwrap().expose(), "from-file");
        let err = config
            .backend(BackendKind::Vertex, None, &|n| (n == "VERTEX_ACCESS_TOKEN").then(|| "t".into()))
            .err()
            .unwrap();
        assert!(err.to_string().contains("no Google Cloud project"), "{err}");
    }

    #[test]
    fn a_bad_config_names_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("generate.toml");
        std::fs::write(&path, "[veo]\nmodel = \"veo-3.0-generate-001\"\n\n[run]\npoll_every = 3\n").unwrap();
        let err = GenerateConfig::load(&path).unwrap_err();
        assert!(err.to_string().contains("generate.toml: line 5: unknown field `poll_every`"), "{err}");
        std::fs::write(&path, "[run]\npoll_interval_secs = 0\n").unwrap();
        assert!(GenerateConfig::load(&path).unwrap_err().to_string().contains("not a positive time"));
    }
}
