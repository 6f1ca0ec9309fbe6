//! Veo on Vertex AI, ComfyUI and the folder backend against local servers and files.

mod common;

use common::*;
use understudy_generate::{BackendKind, JobState};
use understudy_testdata::video_api::{Faults, TEST_KEY, VideoApi};
use understudy_testdata::{scratch_dir, shared_data};

#[test]
fn vertex_videos_arrive_inline_or_in_cloud_storage_and_both_are_saved_whole() {
    let api = VideoApi::start(Faults { submit_429s: 1, truncated_downloads: 1, ..Default::default() });
    let backend = backend(BackendKind::Vertex, api.url());
    let dir = scratch_dir("vertex");
    let jobs = plan(backend.as_ref(), "a person picks up a box and puts it on a table", 4, 1);
    let (summary, jobs, log) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.done, summary.submissions), (4, 4), "{log:#?}");
    let submissions = api.submissions();
    assert!(submissions.iter().all(|s| s.path
        == "/v1/projects/test-project/locations/us-central1/publishers/google/models/veo-3.0-generate-001:predictLongRunning"));
    let requests = api.requests();
    let polls = requests.iter().filter(|r| r.ends_with(":fetchPredictOperation")).count();
    assert!(polls >= 8, "{requests:#?}");
    // op0002 and op0004 answered with gs:// objects (one download cut short, fetched again); the
    // others inline.
    let storage = requests.iter().filter(|r| r.starts_with("GET /storage/v1/b/test-bucket/o/op000")).count();
    assert_eq!(storage, 3, "{requests:#?}");
    for job in &jobs {
        assert_eq!(job.state, JobState::Done);
        assert_eq!(job.info.as_ref().unwrap().frames, 100);
        assert!(job.operation.as_ref().unwrap().starts_with("projects/test-project/locations/us-central1/"));
    }
    let gcs =
        jobs.iter().filter(|j| matches!(j.video, Some(understudy_generate::job::VideoSource::Gcs { .. }))).count();
    assert_eq!(gcs, 2);
    assert_secret_in_no_file(&dir, TEST_KEY);
}

#[test]
fn comfyui_runs_the_filled_workflow_and_a_failed_run_is_retried_then_reported() {
    let api = VideoApi::start(Faults { fail_prompts_containing: Some("falls".into()), ..Default::default() });
    let backend = backend(BackendKind::ComfyUi, api.url());
    let dir = scratch_dir("comfyui");
    let jobs = plan(backend.as_ref(), "a person waves", 2, 0);
    let (summary, jobs, log) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.done, summary.submissions), (2, 2), "{log:#?}");
    let workflow = &api.submissions()[0].body["prompt"];
    assert_eq!(workflow["4"]["inputs"]["text"], jobs[0].prompt.as_str());
    assert_eq!(workflow["5"]["inputs"]["text"], jobs[0].negative_prompt.as_str());
    assert_eq!(workflow["8"]["inputs"]["seed"], jobs[0].seed);
    // 8 s at Wan's 16 fps, rounded up to 4k + 1 frames; 720p landscape.
    assert_eq!(workflow["6"]["inputs"]["length"], 129);
    assert_eq!(
        (workflow["6"]["inputs"]["width"].as_u64(), workflow["6"]["inputs"]["height"].as_u64()),
        (Some(1280), Some(720))
    );
    assert_eq!(workflow["11"]["inputs"]["filename_prefix"], format!("understudy/{}", jobs[0].id));
    assert_eq!(api.submissions()[0].body["client_id"], format!("understudy-{}", jobs[0].id));
    assert!(api.requests().iter().any(|r| r == "GET /view"));
    assert!(jobs.iter().all(|j| j.output.as_ref().unwrap().ends_with(".mp4") && j.charged_secs == 8.0));

    let dir = scratch_dir("comfyui-failed");
    let jobs = plan(backend.as_ref(), "a person falls and gets up", 1, 0);
    let (summary, jobs, _) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.failed, summary.submissions), (1, 2));
    assert_eq!(jobs[0].error.as_deref(), Some("ComfyUI: CUDA out of memory."));
    assert_eq!(jobs[0].attempts.len(), 2);
}

#[test]
fn a_folder_of_videos_stands_in_for_a_generator_and_a_missing_video_is_reported() {
    let videos = shared_data().join("video");
    let backend = backend(BackendKind::Folder, videos.to_str().unwrap());
    let dir = scratch_dir("folder");
    let jobs = plan(backend.as_ref(), "a person moves", 5, 0);
    let (summary, jobs, _) = run_jobs(&dir, backend.as_ref(), jobs, &options());
    assert_eq!((summary.done, summary.failed), (4, 1));
    let codecs: Vec<&str> = jobs[..4].iter().map(|j| j.info.as_ref().unwrap().codec.as_str()).collect();
    assert_eq!(codecs, ["h264", "h264", "h264", "vp9"], "mmpose, pose2sim ×2, sports2d by name");
    assert!(jobs[3].output.as_ref().unwrap().ends_with(".mp4"));
    let error = jobs[4].error.as_deref().unwrap();
    assert!(error.ends_with("holds 4 videos (mp4/webm/mov/mkv), not the 5 this task asks for"), "{error}");
    assert!(jobs.iter().all(|j| j.charged_secs == 8.0 || j.state != JobState::Done));
}

#[test]
fn a_file_that_is_not_a_whole_video_is_told_apart() {
    use understudy_generate::video_check::{CheckOptions, check_video};
    let dir = scratch_dir("video-check");
    let video = std::fs::read(shared_data().join("video/pose2sim_singleperson_cam01.mp4")).unwrap();
    let check = CheckOptions { min_bytes: 1000, decode: true };
    let cut = dir.join("cut.mp4");
    std::fs::write(&cut, &video[..video.len() * 3 / 4]).unwrap();
    let err = check_video(&cut, check).unwrap_err();
    assert!(err.contains("cut short"), "{err}");
    let html = dir.join("error.mp4");
    std::fs::write(&html, format!("<html>{}</html>", "x".repeat(2000))).unwrap();
    assert!(check_video(&html, check).unwrap_err().starts_with("neither MP4 nor WebM"));
    std::fs::write(&html, b"tiny").unwrap();
    assert_eq!(check_video(&html, check).unwrap_err(), "4 bytes is too small for a video (at least 1000 expected)");
    // A structurally whole MP4 whose media bytes are garbage does not decode.
    let mut garbled = video.clone();
    let mdat = garbled.windows(4).position(|w| w == b"mdat").unwrap();
    for byte in &mut garbled[mdat + 4..] {
        *byte = 0;
    }
    let zeroed = dir.join("zeroed.mp4");
    std::fs::write(&zeroed, &garbled).unwrap();
    let outcome = check_video(&zeroed, check);
    assert!(outcome.is_err() || outcome.as_ref().unwrap().frames < 100, "{outcome:?}");
    let webm = check_video(&shared_data().join("video/sports2d_demo.mp4"), check).unwrap();
    assert_eq!((webm.container.as_str(), webm.codec.as_str(), webm.frames), ("mp4", "vp9", 230));
}
