//! Veo through Vertex AI: `POST {endpoint}/v1/projects/{P}/locations/{L}/publishers/google/models/{M}:predictLongRunning`
//! with an OAuth bearer token, poll `POST …/{M}:fetchPredictOperation {"operationName"}`, videos in
//! `response.videos[]` as `gcsUri` (fetched through the Cloud Storage JSON API) or
//! `bytesBase64Encoded`.

use std::io::Write;

use base64::Engine;
use reqwest::header::HeaderMap;
use serde::Deserialize;
use serde_json::{Value, json};

use super::gemini::{check_veo_params, operation_name, safety_outcome, unfinished_or_failed};
use super::http::{Http, auth_header};
use super::{Backend, BackendError, HttpTimeouts, Limits, Poll};
use crate::job::{Job, VideoSource};
use crate::secret::Secret;

/// The `[vertex]` section of the generation config.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VertexConfig {
    /// Default `https://{location}-aiplatform.googleapis.com`.
    pub endpoint: Option<String>,
    pub project: Option<String>,
    pub location: String,
    pub model: String,
    /// Prefer `VERTEX_ACCESS_TOKEN` (e.g. from `gcloud auth print-access-token`).
    pub access_token: Option<String>,
    /// `gs://bucket/prefix` to have videos written to Cloud Storage instead of returned inline.
    pub storage_uri: Option<String>,
    pub storage_endpoint: String,
    pub generate_audio: bool,
    pub person_generation: String,
    pub max_concurrent: usize,
    pub requests_per_minute: f64,
    pub price_per_second_usd: f64,
}

impl Default for VertexConfig {
    fn default() -> Self {
        Self {
            endpoint: None,
            project: None,
            location: "us-central1".into(),
            model: "veo-3.0-generate-001".into(),
            access_token: None,
            storage_uri: None,
            storage_endpoint: "https://storage.googleapis.com".into(),
            generate_audio: false,
            person_generation: "allow_all".into(),
            max_concurrent: 4,
            requests_per_minute: 10.0,
            price_per_second_usd: 0.40,
        }
    }
}

pub struct VertexVeo {
    config: VertexConfig,
    project: String,
    token: Secret,
    http: Http,
}

impl VertexVeo {
    pub fn new(config: VertexConfig, project: String, token: Secret, timeouts: HttpTimeouts) -> Result<Self, String> {
        let http = Http::new(timeouts, vec![token.clone()])?;
        Ok(Self { config: VertexConfig { access_token: None, ..config }, project, token, http })
    }

    fn model_url(&self) -> String {
        let c = &self.config;
        let base = match &c.endpoint {
            Some(endpoint) => endpoint.trim_end_matches('/').to_string(),
            None => format!("https://{}-aiplatform.googleapis.com", c.location),
        };
        format!("{base}/v1/projects/{}/locations/{}/publishers/google/models/{}", self.project, c.location, c.model)
    }

    fn auth(&self) -> Result<HeaderMap, BackendError> {
        auth_header("authorization", &format!("Bearer {}", self.token.expose())).map_err(BackendError::fatal)
    }

    /// The request body, field for field Vertex AI's Veo `predictLongRunning` schema.
    pub fn request_body(&self, job: &Job, prompt: &str) -> Value {
        let mut parameters = json!({
            "aspectRatio": job.params.aspect_ratio,
            "resolution": job.params.resolution,
            "durationSeconds": job.params.duration_secs,
            "negativePrompt": job.negative_prompt,
            "personGeneration": self.config.person_generation,
            "sampleCount": 1,
            "seed": job.seed,
            "generateAudio": self.config.generate_audio,
        });
        if let Some(storage_uri) = &self.config.storage_uri {
            let folder = format!("{}/{}/", storage_uri.trim_end_matches('/'), job.id);
            parameters["storageUri"] = Value::String(folder);
        }
        json!({ "instances": [{ "prompt": prompt }], "parameters": parameters })
    }
}

impl Backend for VertexVeo {
    fn name(&self) -> &'static str {
        "vertex"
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
        let url = format!("{}:predictLongRunning", self.model_url());
        let request = self.http.client().post(url).headers(self.auth()?).json(&self.request_body(job, prompt));
        let answer = self.http.json(request, "submit")?;
        operation_name(&answer, "name").map_err(|m| BackendError::fatal(self.http.scrub(&m)))
    }

    fn poll(&self, operation: &str) -> Result<Poll, BackendError> {
        let url = format!("{}:fetchPredictOperation", self.model_url());
        let body = json!({ "operationName": operation });
        let answer = self.http.json(self.http.client().post(url).headers(self.auth()?).json(&body), "poll")?;
        if let Some(unfinished_or_failed) = unfinished_or_failed(&answer) {
            return Ok(unfinished_or_failed.map_message(|m| self.http.scrub(&m)));
        }
        let response = &answer["response"];
        let mut videos = Vec::new();
        for video in response["videos"].as_array().into_iter().flatten() {
            let mime_type = video["mimeType"].as_str().unwrap_or("video/mp4").to_string();
            if let Some(uri) = video["gcsUri"].as_str() {
                videos.push(VideoSource::Gcs { uri: uri.to_string() });
            } else if let Some(encoded) = video["bytesBase64Encoded"].as_str() {
                let bytes = base64::engine::general_purpose::STANDARD
                    .decode(encoded)
                    .map_err(|e| BackendError::retryable(format!("poll: the inline video is not base64: {e}")))?;
                videos.push(VideoSource::Inline { bytes, mime_type });
            }
        }
        if !videos.is_empty() {
            return Ok(Poll::Done(videos));
        }
        Ok(safety_outcome(response, "raiMediaFilteredCount", "raiMediaFilteredReasons"))
    }

    fn download(&self, source: &VideoSource, out: &mut dyn Write) -> Result<u64, BackendError> {
        match source {
            VideoSource::Inline { bytes, .. } => {
                out.write_all(bytes).map_err(|e| BackendError::fatal(format!("cannot write the video: {e}")))?;
                Ok(bytes.len() as u64)
            }
            VideoSource::Gcs { uri } => {
                let url = gcs_media_url(&self.config.storage_endpoint, uri).map_err(BackendError::fatal)?;
                self.http.download(&url, &self.auth()?, out)
            }
            other => Err(BackendError::fatal(format!("Vertex does not give {other:?} videos"))),
        }
    }

    fn secrets(&self) -> Vec<Secret> {
        self.http.secrets().to_vec()
    }
}

/// `gs://bucket/a/b.mp4` → `{endpoint}/storage/v1/b/bucket/o/a%2Fb.mp4?alt=media`.
fn gcs_media_url(endpoint: &str, uri: &str) -> Result<String, String> {
    let rest = uri.strip_prefix("gs://").ok_or_else(|| format!("not a gs:// URI: {uri}"))?;
    let (bucket, object) = rest.split_once('/').ok_or_else(|| format!("no object in {uri}"))?;
    let object: String = url::form_urlencoded::byte_serialize(object.as_bytes()).collect();
    Ok(format!("{}/storage/v1/b/{bucket}/o/{}?alt=media", endpoint.trim_end_matches('/'), object.replace('+', "%20")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn storage_objects_are_fetched_through_the_json_api() {
        assert_eq!(
            gcs_media_url("https://storage.googleapis.com/", "gs://my-bucket/run 1/sample_0.mp4").unwrap(),
            "https://storage.googleapis.com/storage/v1/b/my-bucket/o/run%201%2Fsample_0.mp4?alt=media"
        );
        assert!(gcs_media_url("x", "s3://b/o").is_err());
    }
}
