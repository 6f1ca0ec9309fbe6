//! A local server that speaks the video-generation protocols understudy uses — Veo on the Gemini
//! API, Veo on Vertex AI (inline and Cloud Storage results), ComfyUI — and misbehaves on request:
//! 429 with `Retry-After`, 500s, hung requests, safety refusals, operations that never finish,
//! cut-short downloads, error bodies that echo the credential, and a gate that holds submissions
//! (to kill a client mid-batch). It serves a real video from `shared/data/video`.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread;
use std::time::Duration;

use base64::Engine;
use serde_json::{Value, json};
use tiny_http::{Header, Method, Request, Response, Server};

/// What to get wrong, and when. Counters count down as faults are served.
#[derive(Debug, Clone, Default)]
pub struct Faults {
    /// Answer this many submissions with 429 `RESOURCE_EXHAUSTED` (`Retry-After: 0`) first.
    pub submit_429s: usize,
    /// Answer this many submissions with a 500 whose body echoes the request's credential.
    pub submit_500s_echoing_key: usize,
    /// Answer this many polls with 500 first.
    pub poll_500s: usize,
    /// Hold this many polls for `hang` before answering.
    pub hung_polls: usize,
    pub hang: Duration,
    /// Serve this many downloads cut to half the video first.
    pub truncated_downloads: usize,
    /// Refuse (safety filter) every operation whose prompt contains this text.
    pub block_prompts_containing: Option<String>,
    /// Operations whose prompt contains this text never finish.
    pub never_finish_containing: Option<String>,
    /// Operations whose prompt contains this text end with an error echoing the credential.
    pub fail_prompts_containing: Option<String>,
    /// After this many accepted submissions, hold further ones until [`VideoApi::release_gate`];
    /// held ones are then answered 503 and create nothing.
    pub gate_after: Option<usize>,
}

/// One accepted submission (an operation was created: a video paid for).
#[derive(Debug, Clone)]
pub struct Submission {
    pub path: String,
    pub body: Value,
    pub prompt: String,
}

struct Operation {
    prompt: String,
    polls_until_done: usize,
}

#[derive(Default)]
struct State {
    faults: Faults,
    operations: HashMap<String, Operation>,
    submissions: Vec<Submission>,
    downloads: usize,
    /// Requests to a redirect target that carried a credential (must stay 0).
    leaked_credentials: usize,
    gate_open: bool,
    held: usize,
    /// Operations accepted whose video has not yet been served whole, now and at most.
    in_flight: usize,
    max_in_flight: usize,
    video_base64: String,
    requests: Vec<String>,
}

/// The server; stops when dropped.
pub struct VideoApi {
    base: String,
    port: u16,
    state: Arc<(Mutex<State>, Condvar)>,
    server: Arc<Server>,
    worker: Option<thread::JoinHandle<()>>,
}

/// The credential the server accepts (`x-goog-api-key` for Gemini, a bearer token for Vertex).
pub const TEST_KEY: &str = "test-key-SECRET-7f3a9c";
/// Polls an operation needs before it is done.
pub const POLLS_UNTIL_DONE: usize = 2;

impl VideoApi {
    pub fn start(faults: Faults) -> Self {
        let server = Arc::new(Server::http("127.0.0.1:0").unwrap_or_else(|e| panic!("cannot listen: {e}")));
        let port = server.server_addr().to_ip().map(|a| a.port()).unwrap_or_else(|| panic!("no port"));
        let video = std::fs::read(crate::shared_data().join("video/pose2sim_singleperson_cam01.mp4"))
            .unwrap_or_else(|e| panic!("cannot read the test video: {e}"));
        let video_base64 = base64::engine::general_purpose::STANDARD.encode(&video);
        let state = Arc::new((Mutex::new(State { faults, video_base64, ..Default::default() }), Condvar::new()));
        let base = format!("http://127.0.0.1:{port}");
        let worker = {
            let (server, state, video, base) = (server.clone(), state.clone(), Arc::new(video), base.clone());
            thread::spawn(move || {
                for request in server.incoming_requests() {
                    let (state, video, base) = (state.clone(), video.clone(), base.clone());
                    thread::spawn(move || handle(request, &state, &video, &base, port));
                }
            })
        };
        Self { base, port, state, server, worker: Some(worker) }
    }

    pub fn url(&self) -> &str {
        &self.base
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    fn state(&self) -> MutexGuard<'_, State> {
        self.state.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn submissions(&self) -> Vec<Submission> {
        self.state().submissions.clone()
    }

    pub fn downloads(&self) -> usize {
        self.state().downloads
    }

    /// The most operations that were ever accepted and not yet downloaded whole at one time.
    pub fn max_in_flight(&self) -> usize {
        self.state().max_in_flight
    }

    pub fn held(&self) -> usize {
        self.state().held
    }

    pub fn leaked_credentials(&self) -> usize {
        self.state().leaked_credentials
    }

    /// `METHOD path` of every request, in arrival order.
    pub fn requests(&self) -> Vec<String> {
        self.state().requests.clone()
    }

    pub fn set_faults(&self, faults: Faults) {
        self.state().faults = faults;
    }

    pub fn release_gate(&self) {
        self.state().gate_open = true;
        self.state.1.notify_all();
    }
}

impl Drop for VideoApi {
    fn drop(&mut self) {
        self.release_gate();
        self.server.unblock();
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
    }
}

fn handle(mut request: Request, state: &(Mutex<State>, Condvar), video: &[u8], base: &str, port: u16) {
    let mut body = String::new();
    let _ = request.as_reader().read_to_string(&mut body);
    let url = request.url().to_string();
    let path = url.split('?').next().unwrap_or_default().to_string();
    let credential = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("x-goog-api-key") || h.field.equiv("authorization"))
        .map(|h| h.value.as_str().trim_start_matches("Bearer ").to_string());
    let host = request.headers().iter().find(|h| h.field.equiv("host")).map(|h| h.value.as_str().to_string());
    let method = request.method().clone();
    lock(state).requests.push(format!("{method} {path}"));
    let body: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
    let answer = route(&method, &path, &url, &body, credential.as_deref(), host.as_deref(), state, video, base, port);
    let _ = request.respond(answer);
}

type Answer = Response<std::io::Cursor<Vec<u8>>>;

fn lock(state: &(Mutex<State>, Condvar)) -> MutexGuard<'_, State> {
    state.0.lock().unwrap_or_else(|e| e.into_inner())
}

fn json_answer(status: u16, value: &Value) -> Answer {
    Response::from_data(value.to_string().into_bytes())
        .with_status_code(status)
        .with_header(header("Content-Type", "application/json"))
}

fn header(name: &str, value: &str) -> Header {
    Header::from_bytes(name.as_bytes(), value.as_bytes()).unwrap_or_else(|()| panic!("bad header {name}"))
}

fn google_error(status: u16, code: &str, message: &str) -> Answer {
    json_answer(status, &json!({"error": {"code": status, "message": message, "status": code}}))
}

#[allow(clippy::too_many_arguments)]
fn route(
    method: &Method,
    path: &str,
    url: &str,
    body: &Value,
    credential: Option<&str>,
    host: Option<&str>,
    state: &(Mutex<State>, Condvar),
    video: &[u8],
    base: &str,
    port: u16,
) -> Answer {
    let is_comfy = path == "/prompt" || path.starts_with("/history/") || path == "/view";
    let is_signed = path.starts_with("/signed/");
    if !is_comfy && !is_signed && credential != Some(TEST_KEY) {
        let shown = credential.unwrap_or("none");
        return google_error(
            403,
            "PERMISSION_DENIED",
            &format!("API key not valid: {shown}. Please pass a valid API key."),
        );
    }
    if let Some(model_path) = path.strip_suffix(":predictLongRunning") {
        let prompt = body["instances"][0]["prompt"].as_str().unwrap_or_default().to_string();
        let prefix = if model_path.starts_with("/v1beta/") {
            model_path.trim_start_matches("/v1beta/").to_string()
        } else {
            model_path.trim_start_matches("/v1/").to_string()
        };
        return submit(
            state,
            path,
            body,
            prompt,
            credential,
            move |id| json!({ "name": format!("{prefix}/operations/{id}") }),
        );
    }
    if *method == Method::Post && path == "/prompt" {
        let prompt = comfy_prompt(&body["prompt"]);
        return submit(
            state,
            path,
            body,
            prompt,
            credential,
            |id| json!({ "prompt_id": id, "number": 0, "node_errors": {} }),
        );
    }
    if let Some(rest) = path.strip_prefix("/v1beta/").filter(|r| r.contains("/operations/")) {
        return poll(state, rest, |s, id, op| gemini_operation(s, rest, id, op, base));
    }
    if path.ends_with(":fetchPredictOperation") {
        let name = body["operationName"].as_str().unwrap_or_default().to_string();
        return poll(state, &name, |s, id, op| vertex_operation(s, &name, id, op, port));
    }
    if let Some(id) = path.strip_prefix("/history/") {
        let id = id.to_string();
        return poll(state, &id, |s, _, op| comfy_history(s, &id, op));
    }
    if let Some(id) = path.strip_prefix("/v1beta/files/").and_then(|f| f.strip_suffix(":download")) {
        // As Google does: the file endpoint redirects to a signed URL on another origin.
        return Response::from_data(Vec::new())
            .with_status_code(302)
            .with_header(header("Location", &format!("http://localhost:{port}/signed/{id}.mp4")));
    }
    if is_signed {
        let mut s = lock(state);
        if credential.is_some() || host.is_some_and(|h| !h.starts_with("localhost")) {
            s.leaked_credentials += 1;
        }
        return serve_video(&mut s, video);
    }
    if path.starts_with("/storage/v1/b/") || path == "/view" {
        let mut s = lock(state);
        if path == "/view" && !url.contains("type=output") {
            return json_answer(404, &json!({"error": "no such file"}));
        }
        return serve_video(&mut s, video);
    }
    json_answer(
        404,
        &json!({"error": {"code": 404, "message": format!("no route {method} {path}"), "status": "NOT_FOUND"}}),
    )
}

fn comfy_prompt(workflow: &Value) -> String {
    workflow
        .as_object()
        .into_iter()
        .flat_map(|nodes| nodes.values())
        .find(|node| node["class_type"] == "CLIPTextEncode")
        .and_then(|node| node["inputs"]["text"].as_str())
        .unwrap_or_default()
        .to_string()
}

fn submit(
    state: &(Mutex<State>, Condvar),
    path: &str,
    body: &Value,
    prompt: String,
    credential: Option<&str>,
    answer: impl FnOnce(&str) -> Value,
) -> Answer {
    let mut s = lock(state);
    if s.faults.submit_429s > 0 {
        s.faults.submit_429s -= 1;
        return google_error(429, "RESOURCE_EXHAUSTED", "Quota exceeded for requests per minute.")
            .with_header(header("Retry-After", "0"));
    }
    if s.faults.submit_500s_echoing_key > 0 {
        s.faults.submit_500s_echoing_key -= 1;
        let echoed = credential.unwrap_or_default();
        return google_error(500, "INTERNAL", &format!("Internal error while handling key {echoed}"));
    }
    if s.faults.gate_after.is_some_and(|limit| s.submissions.len() >= limit) && !s.gate_open {
        s.held += 1;
        while !s.gate_open {
            s = state.1.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        return google_error(503, "UNAVAILABLE", "held and dropped");
    }
    let id = format!("op{:04}", s.submissions.len() + 1);
    s.operations.insert(id.clone(), Operation { prompt: prompt.clone(), polls_until_done: POLLS_UNTIL_DONE });
    s.submissions.push(Submission { path: path.to_string(), body: body.clone(), prompt });
    s.in_flight += 1;
    s.max_in_flight = s.max_in_flight.max(s.in_flight);
    json_answer(200, &answer(&id))
}

/// What a poll found, before each protocol words it.
enum Found {
    Running,
    Video,
    Blocked,
    Failed,
}

fn poll(
    state: &(Mutex<State>, Condvar),
    operation: &str,
    word: impl FnOnce(&mut State, &str, Found) -> Answer,
) -> Answer {
    let hang = {
        let mut s = lock(state);
        if s.faults.poll_500s > 0 {
            s.faults.poll_500s -= 1;
            return google_error(500, "INTERNAL", "Internal error encountered.");
        }
        if s.faults.hung_polls > 0 {
            s.faults.hung_polls -= 1;
            Some(s.faults.hang)
        } else {
            None
        }
    };
    if let Some(hang) = hang {
        thread::sleep(hang);
    }
    let mut s = lock(state);
    let id = operation.rsplit('/').next().unwrap_or_default().to_string();
    let faults = s.faults.clone();
    let Some(op) = s.operations.get_mut(&id) else {
        return google_error(404, "NOT_FOUND", &format!("operation {operation} not found"));
    };
    let contains = |needle: &Option<String>| needle.as_ref().is_some_and(|n| op.prompt.contains(n.as_str()));
    let found = if contains(&faults.never_finish_containing) {
        Found::Running
    } else if op.polls_until_done > 1 {
        op.polls_until_done -= 1;
        Found::Running
    } else if contains(&faults.block_prompts_containing) {
        Found::Blocked
    } else if contains(&faults.fail_prompts_containing) {
        Found::Failed
    } else {
        Found::Video
    };
    word(&mut s, &id, found)
}

fn gemini_operation(_: &mut State, name: &str, id: &str, found: Found, base: &str) -> Answer {
    let response = match found {
        Found::Running => return json_answer(200, &json!({ "name": name })),
        Found::Video => json!({
            "@type": "type.googleapis.com/google.ai.generativelanguage.v1beta.PredictLongRunningResponse",
            "generateVideoResponse": { "generatedSamples": [{ "video": { "uri": format!("{base}/v1beta/files/{id}:download?alt=media") } }] }
        }),
        Found::Blocked => json!({
            "@type": "type.googleapis.com/google.ai.generativelanguage.v1beta.PredictLongRunningResponse",
            "generateVideoResponse": { "raiMediaFilteredCount": 1, "raiMediaFilteredReasons": ["The prompt could not be submitted: it may violate our policies."] }
        }),
        Found::Failed => {
            return json_answer(
                200,
                &json!({ "name": name, "done": true, "error": { "code": 13, "message": format!("internal failure for key {TEST_KEY}") } }),
            );
        }
    };
    json_answer(200, &json!({ "name": name, "done": true, "response": response }))
}

fn vertex_operation(s: &mut State, name: &str, id: &str, found: Found, _port: u16) -> Answer {
    let response = match found {
        Found::Running => return json_answer(200, &json!({ "name": name, "done": false })),
        // Even-numbered operations answer with a Cloud Storage object, odd ones inline.
        Found::Video if id.ends_with(['0', '2', '4', '6', '8']) => json!({
            "@type": "type.googleapis.com/cloud.ai.large_models.vision.GenerateVideoResponse",
            "videos": [{ "gcsUri": format!("gs://test-bucket/{id}/sample_0.mp4"), "mimeType": "video/mp4" }]
        }),
        Found::Video => json!({
            "@type": "type.googleapis.com/cloud.ai.large_models.vision.GenerateVideoResponse",
            "videos": [{ "bytesBase64Encoded": s.video_base64, "mimeType": "video/mp4" }]
        }),
        Found::Blocked => json!({ "raiMediaFilteredCount": 1, "raiMediaFilteredReasons": ["Unsafe content"] }),
        Found::Failed => {
            return json_answer(
                200,
                &json!({ "name": name, "done": true, "error": { "code": 3, "message": "bad request" } }),
            );
        }
    };
    json_answer(200, &json!({ "name": name, "done": true, "response": response }))
}

fn comfy_history(_: &mut State, id: &str, found: Found) -> Answer {
    let entry = match found {
        Found::Running => return json_answer(200, &json!({})),
        Found::Video => json!({
            "outputs": { "11": { "images": [{ "filename": format!("understudy/{id}_00001_.mp4"), "subfolder": "", "type": "output" }], "animated": [true] } },
            "status": { "status_str": "success", "completed": true, "messages": [] }
        }),
        Found::Blocked | Found::Failed => json!({
            "outputs": {},
            "status": { "status_str": "error", "completed": false, "messages": [
                ["execution_start", {"prompt_id": id}],
                ["execution_error", {"prompt_id": id, "node_id": "8", "exception_message": "CUDA out of memory.\n"}]
            ] }
        }),
    };
    json_answer(200, &json!({ id: entry }))
}

fn serve_video(s: &mut State, video: &[u8]) -> Answer {
    s.downloads += 1;
    let bytes = if s.faults.truncated_downloads > 0 {
        s.faults.truncated_downloads -= 1;
        video[..video.len() / 2].to_vec()
    } else {
        s.in_flight = s.in_flight.saturating_sub(1);
        video.to_vec()
    };
    Response::from_data(bytes).with_header(header("Content-Type", "video/mp4"))
}
