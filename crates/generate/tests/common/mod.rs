#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use understudy_generate::backend::Backend;
use understudy_generate::runner::{Event, RunOptions, RunSummary, run};
use understudy_generate::tasks::{TaskSpec, plan_jobs};
use understudy_generate::video_check::CheckOptions;
use understudy_generate::{BackendKind, GenerateConfig, Job, JobStore, Prompts, VideoParams};
use understudy_testdata::video_api::TEST_KEY;

/// Fast clocks for a local server: polls every 20 ms, backoff from 10 ms, requests time out at 1 s.
pub fn options() -> RunOptions {
    RunOptions {
        poll_interval: Duration::from_millis(20),
        operation_timeout: Duration::from_secs(10),
        max_retries: 4,
        backoff_initial: Duration::from_millis(10),
        backoff_max: Duration::from_millis(200),
        failed_operation_retries: 1,
        check: CheckOptions { min_bytes: 1000, decode: true },
        retry_failed: false,
    }
}

pub fn config(url: &str) -> GenerateConfig {
    let text = r#"
        [run]
        request_timeout_secs = 1.0
        download_timeout_secs = 5.0
        [veo]
        requests_per_minute = 6000
        max_concurrent = 3
        [vertex]
        requests_per_minute = 6000
    "#;
    let mut config: GenerateConfig = toml::from_str(text).unwrap();
    config.vertex.storage_endpoint = url.to_string();
    config.vertex.project = Some("test-project".into());
    config
}

pub fn backend(kind: BackendKind, url: &str) -> Box<dyn Backend> {
    backend_with_key(kind, url, TEST_KEY)
}

pub fn backend_with_key(kind: BackendKind, url: &str, key: &str) -> Box<dyn Backend> {
    backend_from(&config(url), kind, url, key)
}

pub fn backend_from(config: &GenerateConfig, kind: BackendKind, url: &str, key: &str) -> Box<dyn Backend> {
    let env = |name: &str| matches!(name, "GEMINI_API_KEY" | "VERTEX_ACCESS_TOKEN").then(|| key.to_string());
    match config.backend(kind, Some(url), &env) {
        Ok(backend) => backend,
        Err(e) => panic!("{e}"),
    }
}

pub fn plan(backend: &dyn Backend, prompt: &str, variations: u32, rewordings: usize) -> Vec<Job> {
    let task = TaskSpec {
        name: None,
        prompt: prompt.into(),
        variations: Some(variations),
        duration_secs: None,
        aspect_ratio: None,
        resolution: None,
    };
    plan_jobs(
        &[task],
        variations,
        &VideoParams::default(),
        &Prompts::built_in(),
        rewordings,
        backend.name(),
        backend.model(),
    )
}

/// Runs `jobs` in a store at `dir`; returns the summary, the stored jobs and the event log.
pub fn run_jobs(
    dir: &Path,
    backend: &dyn Backend,
    jobs: Vec<Job>,
    options: &RunOptions,
) -> (RunSummary, Vec<Job>, Vec<String>) {
    let store = JobStore::open(dir).unwrap();
    let jobs = store.adopt(jobs).unwrap();
    let log = Mutex::new(Vec::new());
    let on_event = |event: &Event| log.lock().unwrap().push(describe(event));
    let summary = run(&store, backend, jobs, options, &on_event).unwrap();
    drop(store);
    (summary, understudy_generate::read_jobs(dir).unwrap(), log.into_inner().unwrap())
}

/// Every file under `dir`.
pub fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() { files.extend(files_under(&path)) } else { files.push(path) }
    }
    files
}

/// Fails if any file under `dir` holds `secret`.
pub fn assert_secret_in_no_file(dir: &Path, secret: &str) {
    let files = files_under(dir);
    assert!(!files.is_empty());
    for file in files {
        let bytes = std::fs::read(&file).unwrap();
        let found = bytes.windows(secret.len()).any(|w| w == secret.as_bytes());
        assert!(!found, "{} holds the key", file.display());
    }
}

/// `Kind vNN: message`: the event without the whole job.
fn describe(event: &Event) -> String {
    match event {
        Event::Submitted { job } => format!("Submitted v{:02}", job.variation),
        Event::Retrying { job, wait, message } => format!("Retrying v{:02} after {wait:?}: {message}", job.variation),
        Event::Reworded { job, reasons } => format!("Reworded v{:02}: {reasons:?}", job.variation),
        Event::Resubmitting { job, message } => format!("Resubmitting v{:02}: {message}", job.variation),
        Event::Done { job } => format!("Done v{:02}", job.variation),
        Event::Blocked { job } => format!("Blocked v{:02}", job.variation),
        Event::Failed { job } => format!("Failed v{:02}: {:?}", job.variation, job.error),
        Event::Unfinished { job } => format!("Unfinished v{:02}", job.variation),
    }
}
