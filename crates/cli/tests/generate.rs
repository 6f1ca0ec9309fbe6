//! `understudy generate` and `understudy jobs` end to end, against a local server that speaks the
//! Gemini API's Veo protocol.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::s;
use understudy_testdata::video_api::{Faults, TEST_KEY, VideoApi};
use understudy_testdata::{scratch_dir, shared_data};

fn generate(args: &[&str], home: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_understudy"));
    command
        .arg("generate")
        .args(args)
        .env("HOME", home)
        .env("GEMINI_API_KEY", TEST_KEY)
        .env_remove("XDG_CONFIG_HOME")
        .env_remove("UNDERSTUDY_GENERATE_CONFIG")
        .env_remove("GOOGLE_API_KEY");
    command
}

fn wait_until(what: &str, mut condition: impl FnMut() -> bool) {
    let started = Instant::now();
    while !condition() {
        assert!(started.elapsed() < Duration::from_secs(60), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn files_under(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() { files.extend(files_under(&path)) } else { files.push(path) }
    }
    files
}

#[test]
fn a_batch_killed_midway_resumes_and_every_video_is_paid_for_once() {
    let api = VideoApi::start(Faults { gate_after: Some(3), ..Default::default() });
    let work = scratch_dir("cli-generate-kill");
    let config = work.join("generate.toml");
    std::fs::write(
        &config,
        "[veo]\nmax_concurrent = 2\nrequests_per_minute = 6000\n\n[run]\npoll_interval_secs = 0.05\n\
         request_timeout_secs = 2\nbackoff_initial_secs = 0.01\nbackoff_max_secs = 0.1\nmin_video_bytes = 1000\n",
    )
    .unwrap();
    let out = work.join("videos");
    let args = [
        "a person waves with both hands",
        "--variations",
        "6",
        "--endpoint",
        api.url(),
        "--config",
        s(&config),
        "-o",
        s(&out),
    ];

    let mut child = generate(&args, &work).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    // Two workers: three submissions accepted, the fourth held at the server, some videos saved.
    wait_until("a held submission and a saved video", || {
        api.held() >= 1 && files_under(&out).iter().any(|f| f.extension().is_some_and(|x| x == "mp4"))
    });
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(api.submissions().len(), 3);
    let listing = common::ok(&["jobs", s(&out), "--json"]);
    let report: serde_json::Value = serde_json::from_str(&listing).unwrap();
    assert_eq!(report["jobs"], 6);
    assert!(report["done"].as_u64().unwrap() >= 1 && report["pending"].as_u64().unwrap() >= 3, "{report:#}");

    api.set_faults(Faults::default());
    api.release_gate();
    let resumed = generate(&args, &work).output().unwrap();
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains("6 jobs on veo (veo-3.0-generate-001)"), "{stderr}");
    assert!(stderr.contains("6 done, 0 blocked, 0 failed, 0 still running; 3 submissions this run"), "{stderr}");

    let submissions = api.submissions();
    assert_eq!(submissions.len(), 6, "each video paid for once");
    let mut prompts: Vec<&str> = submissions.iter().map(|s| s.prompt.as_str()).collect();
    prompts.sort();
    prompts.dedup();
    assert_eq!(prompts.len(), 6);
    let report: serde_json::Value = serde_json::from_str(&common::ok(&["jobs", s(&out), "--json"])).unwrap();
    assert_eq!(
        (report["done"].as_u64(), report["charged_usd"].as_f64()),
        (Some(6), Some(19.2)),
        "6 videos × 8 s × $0.40"
    );
    let videos: Vec<_> = files_under(&out).into_iter().filter(|f| f.extension().is_some_and(|x| x == "mp4")).collect();
    assert_eq!(videos.len(), 6);
    assert!(files_under(&out).iter().all(|f| !f.to_string_lossy().ends_with(".part")));

    // No file the tool wrote, and nothing it printed, holds the key.
    for file in files_under(&out) {
        let bytes = std::fs::read(&file).unwrap();
        assert!(!bytes.windows(TEST_KEY.len()).any(|w| w == TEST_KEY.as_bytes()), "{} holds the key", file.display());
    }
    assert!(!stderr.contains(TEST_KEY) && !String::from_utf8_lossy(&resumed.stdout).contains(TEST_KEY));
}

#[test]
fn a_dry_run_shows_ten_different_prompts_and_sends_nothing() {
    let work = scratch_dir("cli-generate-dry");
    let output =
        generate(&["a person picks up a box and puts it on a table", "--dry-run", "-o", s(&work.join("v"))], &work)
            .env_remove("GEMINI_API_KEY")
            .output()
            .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.ends_with("10 jobs, nothing sent\n"), "{stdout}");
    let prompts: std::collections::HashSet<&str> = stdout.lines().filter(|l| l.starts_with("  A single")).collect();
    assert_eq!(prompts.len(), 10);
    assert!(!work.join("v").exists());
}

#[test]
fn a_missing_key_and_a_bad_tasks_file_are_explained() {
    let work = scratch_dir("cli-generate-errors");
    let output =
        generate(&["a person waves", "-o", s(&work.join("v"))], &work).env_remove("GEMINI_API_KEY").output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.starts_with("error: no Gemini API key\nhint: export GEMINI_API_KEY"), "{stderr}");

    let tasks = work.join("tasks.toml");
    std::fs::write(&tasks, "[[task]]\nprompt = \"a person waves\"\nvariatons = 2\n").unwrap();
    let output = generate(&["--tasks", s(&tasks), "-o", s(&work.join("v"))], &work).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("tasks.toml: line 3: unknown field `variatons`"), "{stderr}");
}

#[test]
fn a_tasks_file_over_a_folder_of_videos_fills_each_task_and_jobs_lists_them() {
    let work = scratch_dir("cli-generate-folder");
    let tasks = work.join("tasks.toml");
    std::fs::write(&tasks, "[[task]]\nname = \"walk\"\nprompt = \"a person walks\"\nvariations = 2\n\n[[task]]\nname = \"wave\"\nprompt = \"a person waves\"\nvariations = 1\n").unwrap();
    let out = work.join("v");
    let videos = shared_data().join("video");
    let output =
        generate(&["--tasks", s(&tasks), "--backend", "folder", "--endpoint", s(&videos), "-o", s(&out)], &work)
            .output()
            .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let listing = common::ok(&["jobs", s(&out)]);
    assert!(
        listing.contains("3 jobs: 3 done, 0 pending, 0 submitted, 0 blocked, 0 failed; charged ≈ $0.00"),
        "{listing}"
    );
    let rows: Vec<&str> = listing.lines().filter(|l| l.contains(" done ")).collect();
    assert_eq!(rows.len(), 3, "{listing}");
    assert!(rows[0].starts_with("walk") && rows[2].starts_with("wave"), "{listing}");
}
