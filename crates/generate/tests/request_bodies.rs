//! What each backend puts on the wire, field for field, as the local server received it: the
//! Gemini API's and Vertex AI's `predictLongRunning` bodies, Vertex's `fetchPredictOperation`, and
//! ComfyUI's `/prompt` with the filled Wan workflow.

mod common;

use common::*;
use serde_json::json;
use understudy_generate::BackendKind;
use understudy_testdata::scratch_dir;
use understudy_testdata::video_api::{Faults, VideoApi};

const TASK: &str = "a person picks up a box and puts it on a table";

fn first_submission(kind: BackendKind, name: &str) -> serde_json::Value {
    let api = VideoApi::start(Faults::default());
    let backend = backend(kind, api.url());
    let jobs = plan(backend.as_ref(), TASK, 1, 0);
    let (summary, _, _) = run_jobs(&scratch_dir(name), backend.as_ref(), jobs, &options());
    assert_eq!(summary.done, 1);
    let submission = &api.submissions()[0];
    json!({ "path": submission.path, "body": submission.body })
}

#[test]
fn gemini_predict_long_running() {
    insta::assert_json_snapshot!(first_submission(BackendKind::Veo, "body-gemini"));
}

#[test]
fn vertex_predict_long_running() {
    insta::assert_json_snapshot!(first_submission(BackendKind::Vertex, "body-vertex"));
}

#[test]
fn comfyui_prompt() {
    insta::assert_json_snapshot!(first_submission(BackendKind::ComfyUi, "body-comfyui"));
}

#[test]
fn vertex_fetch_predict_operation_and_storage_uri() {
    let api = VideoApi::start(Faults::default());
    let mut config = common::config(api.url());
    config.vertex.storage_uri = Some("gs://my-bucket/understudy".into());
    let backend = backend_from(&config, BackendKind::Vertex, api.url(), understudy_testdata::video_api::TEST_KEY);
    let jobs = plan(backend.as_ref(), TASK, 1, 0);
    let id = jobs[0].id.clone();
    let (summary, _, _) = run_jobs(&scratch_dir("body-vertex-storage"), backend.as_ref(), jobs, &options());
    assert_eq!(summary.done, 1);
    let body = &api.submissions()[0].body;
    assert_eq!(body["parameters"]["storageUri"], format!("gs://my-bucket/understudy/{id}/"));
    let polls: Vec<String> = api.requests().into_iter().filter(|r| r.contains("fetchPredictOperation")).collect();
    assert_eq!(
        polls[0],
        "POST /v1/projects/test-project/locations/us-central1/publishers/google/models/veo-3.0-generate-001:fetchPredictOperation"
    );
}
