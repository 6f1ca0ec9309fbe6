//! Veo on the Gemini API against a local server that speaks its protocol, faults included.

mod common;

use std::time::Duration;

use common::*;
use understudy_generate::{BackendKind, JobState};
use understudy_testdata::scratch_dir;
use understudy_testdata::video_api::{Faults, TEST_KEY, VideoApi};

#[test]
fn quota_errors_500s_a_hung_poll_and_a_cut_download_end_with_every_job_done_once() {
    let api = VideoApi::start(Faults {
        submit_429s: 2,
        poll_500s: 2,
        hung_polls: 1,
        hang: Duration::from_secs(3),
        truncated_downloads: 1,
        ..Default::default()
    });
    let backend = backend(BackendKind::Veo, api.url());
    let dir = scratch_dir("veo-faults");
    let jobs = plan(backend.as_ref(), "a person waves with the right hand", 4, 2);
    let (summary, jobs, log) = run_jobs(&dir, backend.as_ref(), jobs, &options());

    assert_eq!((summary.done, summary.submissions), (4, 4), "{log:#?}");
    let submissions = api.submissions();
    assert_eq!(submissions.len(), 4);
    let mut prompts: Vec<&str> = submissions.iter().map(|s| s.prompt.as_str()).collect();
    prompts.sort();
    prompts.dedup();
    assert_eq!(prompts.len(), 4, "each variation submitted exactly once");
    // One cut-short download was fetched again; every video was fetched through the redirect.
    assert_eq!(api.downloads(), 5);
    assert_eq!(api.leaked_credentials(), 0, "the key went to the signed-URL origin");
    let retries = log.iter().filter(|e| e.starts_with("Retrying")).count();
    assert_eq!(retries, 2 + 2 + 1 + 1, "{log:#?}");
    assert!(log.iter().any(|e| e.contains("no answer within 1.0 s")), "{log:#?}");
    assert!(log.iter().any(|e| e.contains("cut short")), "{log:#?}");
    for job in &jobs {
        assert_eq!(job.state, JobState::Done);
        assert_eq!(job.attempts.len(), 1);
        assert_eq!(job.charged_secs, 8.0);
        let info = job.info.as_ref().unwrap();
        assert_eq!((info.codec.as_str(), info.container.as_str()), ("h264", "mp4"));
        assert_eq!((info.frames, info.width, info.height, info.fps), (100, 1080, 1920, 60.0), "{info:?}");
        let saved = dir.join(job.output.as_ref().unwrap());
        assert_eq!(std::fs::metadata(&saved).unwrap().len(), info.bytes);
        assert!(saved.starts_with(dir.join("person-waves-with-right-hand")));
    }
    assert!(common::files_under(&dir).iter().all(|f| !f.to_string_lossy().ends_with(".part")));

    // Running the same jobs again sends nothing.
    let before = api.requests().len();
    let again = plan(backend.as_ref(), "a person waves with the right hand", 4, 2);
    let (summary, _, _) = run_jobs(&dir, backend.as_ref(), again, &options());
    assert_eq!((summary.done, summary.submissions), (4, 0));
    assert_eq!(api.requests().len(), before);
}

#[test]
fn a_safety_refusal_is_retried_with_a_reworded_prompt_and_not_charged() {
    let api = VideoApi::start(Faults { block_prompts_containing: Some("punches".into()), ..Default::default() });
    let backend = backend(BackendKind::Veo, api.url());
    let dir = scratch_dir("veo-safety");
    let jobs = plan(backend.as_ref(), "a man punches a heavy bag", 2, 2);
    let (summary, jobs, log) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.done, summary.blocked, summary.submissions), (2, 0, 4), "{log:#?}");
    for job in &jobs {
        assert_eq!(job.attempts.len(), 2);
        assert!(
            job.attempts[0].outcome.starts_with("blocked: The prompt could not be submitted"),
            "{:?}",
            job.attempts
        );
        assert!(job.attempts[0].prompt.contains("punches a heavy bag"));
        assert!(job.attempts[1].prompt.starts_with("A harmless, everyday activity"));
        assert!(job.attempts[1].prompt.contains("throws practice jabs at a heavy bag"));
        assert_eq!(job.attempts[1].outcome, "done");
        assert_eq!(job.charged_secs, 8.0, "the refusal is free");
    }
}

#[test]
fn a_prompt_refused_after_every_rewording_ends_blocked_and_costs_nothing() {
    let api = VideoApi::start(Faults { block_prompts_containing: Some("heavy bag".into()), ..Default::default() });
    let backend = backend(BackendKind::Veo, api.url());
    let dir = scratch_dir("veo-blocked");
    let jobs = plan(backend.as_ref(), "a man punches a heavy bag", 1, 2);
    let (summary, jobs, _) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.done, summary.blocked, summary.submissions), (0, 1, 3));
    assert_eq!(jobs[0].state, JobState::Blocked);
    assert_eq!(jobs[0].charged_secs, 0.0);
    assert!(jobs[0].error.as_ref().unwrap().starts_with("refused by the safety filter 3 times"));
    // A re-run does not try again: the job is over.
    let (summary, _, _) =
        run_jobs(&dir, backend.as_ref(), plan(backend.as_ref(), "a man punches a heavy bag", 1, 2), &options());
    assert_eq!((summary.blocked, summary.submissions), (1, 0));
    assert_eq!(api.submissions().len(), 3);
}

#[test]
fn an_operation_that_never_finishes_is_left_for_the_next_run_which_polls_it_without_paying_again() {
    let api = VideoApi::start(Faults { never_finish_containing: Some("sits down".into()), ..Default::default() });
    let backend = backend(BackendKind::Veo, api.url());
    let dir = scratch_dir("veo-unfinished");
    let mut options = options();
    options.operation_timeout = Duration::from_millis(300);
    let jobs = plan(backend.as_ref(), "a person sits down on a chair", 2, 1);
    let (summary, jobs, _) = run_jobs(&dir, backend.as_ref(), jobs, &options);
    assert_eq!((summary.done, summary.unfinished, summary.submissions), (0, 2, 2));
    for job in &jobs {
        assert_eq!(job.state, JobState::Submitted);
        assert!(job.operation.as_ref().unwrap().starts_with("models/veo-3.0-generate-001/operations/op"));
        assert!(job.error.as_ref().unwrap().contains("re-run to keep polling"));
    }
    api.set_faults(Faults::default());
    let (summary, jobs, _) =
        run_jobs(&dir, backend.as_ref(), plan(backend.as_ref(), "a person sits down on a chair", 2, 1), &options);
    assert_eq!((summary.done, summary.submissions), (2, 0));
    assert_eq!(api.submissions().len(), 2, "nothing paid twice");
    assert!(jobs.iter().all(|j| j.state == JobState::Done && j.attempts.len() == 1));
}

#[test]
fn a_failed_operation_is_submitted_again_and_a_bad_key_fails_at_once_and_no_key_is_written() {
    let api = VideoApi::start(Faults {
        fail_prompts_containing: Some("jumps".into()),
        submit_500s_echoing_key: 1,
        ..Default::default()
    });
    let backend = backend(BackendKind::Veo, api.url());
    let dir = scratch_dir("veo-failures");
    let jobs = plan(backend.as_ref(), "a person jumps in place", 1, 1);
    let (summary, jobs, log) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.failed, summary.submissions), (1, 2), "one resubmission after the failed operation");
    let error = jobs[0].error.as_ref().unwrap();
    assert!(error.starts_with("the operation failed 13: internal failure for key <redacted>"), "{error}");
    assert!(log.iter().any(|e| e.contains("Internal error while handling key <redacted>")), "{log:#?}");

    let wrong = backend_with_key(BackendKind::Veo, api.url(), "wrong-key-SECRET-0001");
    let dir_wrong = scratch_dir("veo-wrong-key");
    let jobs = plan(wrong.as_ref(), "a person waves", 1, 1);
    let before = api.requests().len();
    let (summary, jobs, _) = run_jobs(&dir_wrong, wrong.as_ref(), jobs, &options());
    assert_eq!(summary.failed, 1);
    assert_eq!(api.requests().len(), before + 1, "a 403 is not retried");
    assert_eq!(
        jobs[0].error.as_deref(),
        Some("submit: HTTP 403 PERMISSION_DENIED: API key not valid: <redacted>. Please pass a valid API key.")
    );
    assert_secret_in_no_file(&dir, TEST_KEY);
    assert_secret_in_no_file(&dir_wrong, "wrong-key-SECRET-0001");
}

#[test]
fn concurrency_and_rate_limits_hold() {
    let api = VideoApi::start(Faults::default());
    let mut config = common::config(api.url());
    config.veo.max_concurrent = 2;
    config.veo.requests_per_minute = 240.0;
    let backend = common::backend_from(&config, BackendKind::Veo, api.url(), TEST_KEY);
    let dir = scratch_dir("veo-limits");
    let jobs = plan(backend.as_ref(), "a person claps", 5, 0);
    // Each operation takes one 400 ms poll interval, longer than the submission spacing, so a third
    // worker would have had work.
    let mut options = options();
    options.poll_interval = Duration::from_millis(400);
    let started = std::time::Instant::now();
    let (summary, _, _) = run_jobs(&dir, backend.as_ref(), jobs, &options);
    assert_eq!(summary.done, 5);
    assert_eq!(api.max_in_flight(), 2);
    // Five submissions 60/240 s apart: at least four gaps.
    assert!(started.elapsed() >= Duration::from_millis(4 * 250), "{:?}", started.elapsed());
}
