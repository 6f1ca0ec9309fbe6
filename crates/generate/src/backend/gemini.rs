//! Veo through the Gemini API: `POST {endpoint}/v1beta/models/{model}:predictLongRunning` with the
//! `x-goog-api-key` header, poll `GET {endpoint}/v1beta/{operation}`, download
//! `response.generateVideoResponse.generatedSamples[i].video.uri` with the same key.

use std::io::Write;

use reqwest::header::HeaderMap;
use serde::Deserialize;
use serde_json::{Value, json};

use super::http::{Http, auth_header};
use super::{Backend, BackendError, HttpTimeouts, Limits, Poll};
use crate::job::{Job, VideoSource};
use crate::secret::Secret;

/// The `[veo]` section of the generation config.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeminiConfig {
    pub endpoint: String,
    pub model: String,
    /// Prefer the `GEMINI_API_KEY` environment variable; a key here must stay out of version control.
    pub api_key: Option<String>,
    /// `allow_all`, `allow_adult` or `dont_allow`.
    pub person_generation: String,
    pub max_concurrent: usize,
    pub requests_per_minute: f64,
    /// Third-party price tables give about $0.40 per generated second for Veo 3.
    pub price_per_second_usd: f64,
}

impl Default for GeminiConfig {
    fn default() -> Self {
        Self {
            endpoint: "https://generativelanguage.googleapis.com".into(),
            model: "veo-3.0-generate-001".into(),
            api_key: None,
            person_generation: "allow_all".into(),
            max_concurrent: 4,
            requests_per_minute: 10.0,
            price_per_second_usd: 0.40,
        }
    }
}

/// Durations Veo accepts on this API.
const DURATIONS_SECS: [u32; 3] = [4, 6, 8];

pub struct GeminiVeo {
    config: GeminiConfig,
    key: Secret,
    http: Http,
}

impl GeminiVeo {
    pub fn new(config: GeminiConfig, key: Secret, timeouts: HttpTimeouts) -> Result<Self, String> {
        let http = Http::new(timeouts, vec![key.clone()])?;
        Ok(Self { config: GeminiConfig { api_key: None, ..config }, key, http })
    }

    fn base(&self) -> &str {
        self.config.endpoint.trim_end_matches('/')
    }

    fn auth(&self) -> Result<HeaderMap, BackendError> {
        auth_header("x-goog-api-key", self.key.expose()).map_err(BackendError::fatal)
    }

    /// The request body, field for field the Gemini API's `predictLongRunning` schema.
    pub fn request_body(&self, job: &Job, prompt: &str) -> Value {
        json!({
            "instances": [{ "prompt": prompt }],
            "parameters": {
                "aspectRatio": job.params.aspect_ratio,
                "resolution": job.params.resolution,
                "durationSeconds": job.params.duration_secs,
                "negativePrompt": job.negative_prompt,
                "personGeneration": self.config.person_generation,
                "sampleCount": 1,
            }
        })
    }
}

impl Backend for GeminiVeo {
    fn name(&self) -> &'static str {
        "veo"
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
        check_veo_params(job)
    }

    fn submit(&self, job: &Job, prompt: &str) -> Result<String, BackendError> {
        let url = format!("{}/v1beta/models/{}:predictLongRunning", self.base(), self.config.model);
        let request = self.http.client().post(url).headers(self.auth()?).json(&self.request_body(job, prompt));
        let answer = self.http.json(request, "submit")?;
        operation_name(&answer, "name").map_err(|m| BackendError::fatal(self.http.scrub(&m)))
    }

    fn poll(&self, operation: &str) -> Result<Poll, BackendError> {
        let request = self.http.client().get(format!("{}/v1beta/{operation}", self.base())).headers(self.auth()?);
        let answer = self.http.json(request, "poll")?;
        if let Some(unfinished_or_failed) = unfinished_or_failed(&answer) {
            return Ok(unfinished_or_failed.map_message(|m| self.http.scrub(&m)));
        }
        let response = &answer["response"]["generateVideoResponse"];
        let videos: Vec<VideoSource> = response["generatedSamples"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|sample| sample["video"]["uri"].as_str())
            .map(|uri| VideoSource::Url { url: uri.to_string() })
            .collect();
        if !videos.is_empty() {
            return Ok(Poll::Done(videos));
        }
        Ok(safety_outcome(response, "raiMediaFilteredCount", "raiMediaFilteredReasons"))
    }

    fn download(&self, source: &VideoSource, out: &mut dyn Write) -> Result<u64, BackendError> {
        match source {
            VideoSource::Url { url } => self.http.download(url, &self.auth()?, out),
            other => Err(BackendError::fatal(format!("the Gemini API does not give {other:?} videos"))),
        }
    }

    fn secrets(&self) -> Vec<Secret> {
        self.http.secrets().to_vec()
    }
}

/// Veo's limits on what it makes, shared by the Gemini API and Vertex.
pub(super) fn check_veo_params(job: &Job) -> Result<(), String> {
    let p = &job.params;
    if !DURATIONS_SECS.contains(&p.duration_secs) {
        return Err(format!("Veo makes {DURATIONS_SECS:?}-second videos, not {} s", p.duration_secs));
    }
    if !matches!(p.aspect_ratio.as_str(), "16:9" | "9:16") {
        return Err(format!("Veo's aspect ratios are 16:9 and 9:16, not {}", p.aspect_ratio));
    }
    if !matches!(p.resolution.as_str(), "720p" | "1080p") {
        return Err(format!("Veo's resolutions are 720p and 1080p, not {}", p.resolution));
    }
    Ok(())
}

pub(super) fn operation_name(answer: &Value, field: &str) -> Result<String, String> {
    match answer[field].as_str() {
        Some(name) if !name.is_empty() => Ok(name.to_string()),
        _ => Err(format!("submit: the answer has no operation `{field}`: {answer}")),
    }
}

/// A Google long-running operation that is not done (`Running`) or ended in an `error`
/// (`Failed`); `None` when it finished with a response to read.
pub(super) fn unfinished_or_failed(answer: &Value) -> Option<Poll> {
    if !answer["done"].as_bool().unwrap_or(false) {
        return Some(Poll::Running);
    }
    let error = answer.get("error")?;
    let code = error["code"].as_i64().map(|c| format!(" {c}")).unwrap_or_default();
    let message = format!("the operation failed{code}: {}", error["message"].as_str().unwrap_or("no message"));
    Some(Poll::Failed { message })
}

/// A finished operation without videos: refused by the safety filter when it says so, otherwise
/// an empty answer (counted as a failure, not a refusal).
pub(super) fn safety_outcome(response: &Value, count_field: &str, reasons_field: &str) -> Poll {
    let filtered = response[count_field].as_u64().unwrap_or(0);
    let reasons: Vec<String> = response[reasons_field]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|r| r.as_str().map(str::to_string))
        .collect();
    if filtered > 0 || !reasons.is_empty() {
        Poll::Blocked { reasons }
    } else {
        Poll::Failed { message: "the operation finished without a video".into() }
    }
}
