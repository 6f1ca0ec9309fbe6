//! `understudy pipeline` end to end: killed at random stages it resumes to the same artefacts as an
//! uninterrupted run; its report renders its figures in headless Chromium; a prompt goes through
//! the Veo protocol (a local server) to videos, motion and a policy; shards share a run folder.

mod common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use common::{ok, s, understudy};
use rand::{Rng, SeedableRng};
use sha2::{Digest, Sha256};
use understudy_testdata::video_api::{Faults, TEST_KEY, VideoApi};
use understudy_testdata::{scratch_dir, shared_data};

fn human_clip(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/human").join(name);
    path.canonicalize().unwrap().display().to_string()
}

/// Two tasks of authored clips (one a tracking glitch), a short training with a checkpoint every
/// iteration, so a kill can land inside training and resume from a checkpoint.
fn write_tasks(dir: &Path) -> PathBuf {
    let path = dir.join("tasks.toml");
    let text = format!(
        "[train]\nenvs = 8\niterations = 4\ncheckpoint_every = 1\neval_episodes = 2\n\n\
         [[task]]\nname = \"wave\"\nprompt = \"a person waves with the right hand\"\nmotions = [\"{}\", \"{}\", \"{}\"]\n\n\
         [[task]]\nname = \"squat\"\nprompt = \"a person does a bodyweight squat\"\nmotions = [\"{}\"]\n",
        human_clip("wave_a.toml"),
        human_clip("wave_b.toml"),
        human_clip("wave_glitch.toml"),
        human_clip("squat_b.toml"),
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn pipeline(tasks: &Path, run: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_understudy"));
    command.args(["pipeline", s(tasks), "-o", s(run)]);
    command
}

fn finish(tasks: &Path, run: &Path) -> String {
    let out = pipeline(tasks, run).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "pipeline failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

fn stage_lines(stdout: &str) -> Vec<&str> {
    stdout.lines().filter(|l| l.starts_with('[')).collect()
}

/// SHA-256 of every file a user reads from a run, but the training curve (it holds wall times).
fn artefacts(run: &Path) -> BTreeMap<String, String> {
    fn walk(dir: &Path, base: &Path, out: &mut BTreeMap<String, String>) {
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, base, out);
            } else if path.file_name().is_some_and(|n| n != "training.csv") {
                // A rerun recording carries a random recording id and the times it was written:
                // only its presence is compared.
                let digest = if path.extension().is_some_and(|e| e == "rrd") {
                    "a rerun recording".to_owned()
                } else {
                    format!("{:x}", Sha256::digest(std::fs::read(&path).unwrap()))
                };
                out.insert(path.strip_prefix(base).unwrap().display().to_string(), digest);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(&run.join("tasks"), run, &mut out);
    let batch = std::fs::read(run.join("batch.csv")).unwrap();
    out.insert("batch.csv".into(), format!("{:x}", Sha256::digest(batch)));
    out
}

/// The steps of the first task's evaluation episodes' reference (from `eval.json`).
fn report_steps(run: &Path) -> usize {
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("tasks/wave/eval.json")).unwrap()).unwrap();
    eval["reference_steps"].as_u64().unwrap() as usize
}

/// Whether a training in progress has finished writing a checkpoint (`iter_N/trainer.json`; one
/// being written is `iter_N.partial/`).
fn has_partial_checkpoint(run: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(run.join("store/.partial")) else { return false };
    entries.flatten().any(|e| {
        e.file_name().to_string_lossy().starts_with("train-")
            && std::fs::read_dir(e.path().join("checkpoints")).is_ok_and(|mut c| {
                c.any(|c| {
                    c.is_ok_and(|c| {
                        !c.file_name().to_string_lossy().ends_with(".partial")
                            && c.path().join("trainer.json").is_file()
                    })
                })
            })
    })
}

/// One uninterrupted run, shared by the tests that read it.
fn finished_run() -> &'static (PathBuf, PathBuf, String) {
    static RUN: OnceLock<(PathBuf, PathBuf, String)> = OnceLock::new();
    RUN.get_or_init(|| {
        let work = scratch_dir("cli-pipeline-whole");
        let tasks = write_tasks(&work);
        let run = work.join("run");
        let stdout = finish(&tasks, &run);
        (tasks, run, stdout)
    })
}

#[test]
fn a_run_keeps_the_plausible_clips_and_says_why_it_dropped_the_other() {
    let (_, run, stdout) = finished_run();
    let batch = std::fs::read_to_string(run.join("batch.csv")).unwrap();
    assert!(
        batch.contains(
            "wave,a person waves with the right hand,3,2,0.667,wave_glitch: pelvis moves 24.0 m/s at frame 60"
        ),
        "{batch}"
    );
    assert!(batch.contains("squat,a person does a bodyweight squat,1,1,1.000,\n"), "{batch}");
    for file in [
        "wave/sequence.npz",
        "wave/policy.onnx",
        "wave/eval.json",
        "wave/rollout.npz",
        "wave/clips/wave_a.npz",
        "wave/training.png",
        "wave/figures/joints_upper.png",
        "wave/figures/joints_lower.png",
        "wave/figures/hands_feet_height.png",
        "wave/figures/torques.png",
        "wave/figures/errors.png",
        "wave/figures/errors_over_time.png",
        "squat/policy.onnx",
    ] {
        assert!(run.join("tasks").join(file).is_file(), "{file} missing:\n{stdout}");
    }
    // The rollout is the first evaluation episode as executed, at the trainers' 50 fps.
    let rollout = run.join("tasks/wave/rollout.npz");
    let inspected =
        Command::new(env!("CARGO_BIN_EXE_understudy")).arg("inspect").arg(&rollout).arg("--json").output().unwrap();
    let inspected: serde_json::Value = serde_json::from_slice(&inspected.stdout).unwrap();
    assert_eq!(inspected["fps"], 50.0, "{inspected}");
    let steps = report_steps(run);
    assert!(inspected["frames"].as_u64().unwrap() as usize <= steps, "{inspected} vs {steps} steps");
    #[cfg(feature = "view")]
    {
        let recording = run.join("tasks/wave/recording.rrd");
        assert!(recording.is_file(), "no recording:\n{stdout}");
        let html = std::fs::read_to_string(run.join("report.html")).unwrap();
        assert!(html.contains("tasks/wave/recording.rrd"), "the report does not link the recording");
    }
    assert!(run.join("tasks/wave/clips/rejected/wave_glitch.npz").is_file());
    // Two kept clips make one stitched sequence with one seam; the squat's single clip is its own.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["tasks"][0]["sequence"]["seams"].as_array().unwrap().len(), 1);
    assert_eq!(report["tasks"][1]["sequence"]["seams"].as_array().unwrap().len(), 0);
    assert_eq!(report["tasks"][0]["training"]["iterations"], 4);
    assert_eq!(report["tasks"][0]["evaluation"]["episodes"], 2);
    // The error bar of the per-task figure: the spread of two episodes' errors.
    let spread = report["tasks"][0]["evaluation"]["body_pos_std_m"].as_f64().unwrap();
    assert!((0.0..1.0).contains(&spread), "{spread}");
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(html.contains("data-figure=\"policy-errors\"") && html.contains("tasks/wave/figures/torques.png"));
    let trace = &report["tasks"][0]["evaluation"]["trace"];
    assert!(!trace["policy_rad"].as_array().unwrap().is_empty(), "{trace}");
}

#[test]
fn killed_at_random_stages_the_pipeline_resumes_to_identical_artefacts() {
    let (tasks, whole, stdout) = finished_run();
    let expected = artefacts(whole);
    let stages = stage_lines(stdout).len();
    assert!(stages >= 14, "{stdout}");

    let seed: u64 = std::env::var("UNDERSTUDY_KILL_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
    });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let run = scratch_dir("cli-pipeline-killed").join("run");
    // First inside the first training, once it has a checkpoint (it writes one every iteration),
    // so the next run resumes the training; then at a random stage line, a random moment later.
    let first_training = stage_lines(stdout).iter().position(|l| l.contains("] train") && l.ends_with('…')).unwrap();
    let targets = [(first_training, None), (rng.gen_range(0..stages), Some(rng.gen_range(0..400)))];
    let mut kills = Vec::new();
    let mut resumed_training = false;
    for (at, delay_ms) in targets {
        let mut child = pipeline(tasks, &run).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().unwrap();
        // Read on another thread to the end, so the pipeline never blocks on (or dies of) a
        // closed stdout: only the kill stops it.
        let (lines, received) = std::sync::mpsc::channel();
        let stdout_pipe = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout_pipe).lines().map_while(Result::ok) {
                if lines.send(line).is_err() {
                    break;
                }
            }
        });
        let mut seen = 0;
        let mut last = String::new();
        for line in received.iter() {
            resumed_training |= line.starts_with("resuming from iteration");
            if line.starts_with('[') {
                if seen == at {
                    last = line;
                    break;
                }
                seen += 1;
            }
        }
        let waited = match delay_ms {
            Some(ms) => {
                std::thread::sleep(Duration::from_millis(ms));
                format!("{ms} ms")
            }
            None => {
                let started = std::time::Instant::now();
                while !has_partial_checkpoint(&run) && started.elapsed() < Duration::from_secs(60) {
                    std::thread::sleep(Duration::from_millis(5));
                }
                "its first checkpoint".to_owned()
            }
        };
        child.kill().ok();
        child.wait().unwrap();
        resumed_training |= received.try_iter().any(|l| l.starts_with("resuming from iteration"));
        reader.join().unwrap();
        kills.push(format!("after stage line {at} (`{last}`) + {waited}"));
    }
    let resumed = finish(tasks, &run);
    let context = format!("seed {seed} (UNDERSTUDY_KILL_SEED reproduces it), killed {kills:?}\n{resumed}");
    assert_eq!(artefacts(&run), expected, "{context}");
    // The first kill came after a checkpoint: a later run resumed from it (and still matched).
    resumed_training |= resumed.contains("\nresuming from iteration");
    assert!(resumed_training, "no run resumed the interrupted training: {context}");
    println!("seed {seed}: killed {kills:?}");

    // A run with nothing changed does no stage again.
    let again = finish(tasks, &run);
    for line in stage_lines(&again) {
        let work = ["retarget", "stitch", "eval", "export", "view"].iter().any(|w| line.contains(&format!("] {w}")));
        assert!(!work || line.contains("(done earlier)"), "redone: {line}\n{again}");
    }
    assert!(!again.contains("training g1"), "training ran again:\n{again}");
}

/// Pixels within a small distance of `rgb`.
fn count_colour(pixels: &[u8], channels: usize, rgb: [u8; 3]) -> usize {
    pixels.chunks_exact(channels).filter(|p| (0..3).all(|c| (i32::from(p[c]) - i32::from(rgb[c])).abs() <= 6)).count()
}

fn chromium() -> String {
    if let Ok(path) = std::env::var("UNDERSTUDY_CHROMIUM") {
        return path;
    }
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        if Command::new(name).arg("--version").output().is_ok_and(|o| o.status.success()) {
            return name.into();
        }
    }
    panic!("no Chromium: `apt-get install chromium` (cargo xtask setup installs it), or set UNDERSTUDY_CHROMIUM");
}

#[test]
fn the_report_renders_its_figures_in_headless_chromium() {
    let (_, run, _) = finished_run();
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    for figure in ["plausible-share", "retarget-errors", "training", "joint-trace"] {
        assert!(html.contains(&format!("data-figure=\"{figure}\"")), "{figure} missing");
    }
    let shot = tempfile::tempdir().unwrap();
    let png = shot.path().join("report.png");
    let out = Command::new(chromium())
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1200,4200"])
        .arg(format!("--user-data-dir={}", shot.path().join("profile").display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", run.join("report.html").canonicalize().unwrap().display()))
        .output()
        .unwrap();
    assert!(png.is_file(), "no screenshot:\n{}", String::from_utf8_lossy(&out.stderr));
    let decoder = png::Decoder::new(std::fs::File::open(&png).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    let channels = info.color_type.samples();
    assert_eq!((info.width, info.height), (1200, 4200));
    // Bars and lines in the figures' colours: the kept bars (blue), the rejected clip's bar (red),
    // the episode-length and policy curves (orange). Text and tables are black and grey.
    let blue = count_colour(&pixels, channels, [0x1f, 0x77, 0xb4]);
    let red = count_colour(&pixels, channels, [0xd6, 0x27, 0x28]);
    let orange = count_colour(&pixels, channels, [0xff, 0x7f, 0x0e]);
    assert!(blue > 50_000, "blue {blue}");
    assert!(red > 5_000, "red {red}");
    assert!(orange > 500, "orange {orange}");
}

#[test]
fn a_prompt_becomes_videos_motion_and_a_policy_through_the_veo_protocol() {
    let api = VideoApi::start(Faults { submit_429s: 1, ..Default::default() });
    let work = scratch_dir("cli-pipeline-veo");
    let config = work.join("generate.toml");
    std::fs::write(
        &config,
        "[veo]\nrequests_per_minute = 6000\n\n[run]\npoll_interval_secs = 0.05\nrequest_timeout_secs = 5\n\
         backoff_initial_secs = 0.01\nbackoff_max_secs = 0.1\nmin_video_bytes = 1000\n",
    )
    .unwrap();
    let model = shared_data().join("models/pose_landmark_lite.onnx");
    // A second task with a video of no one: rejected with the reason, and the task stops there.
    let nobody = work.join("testsrc.mp4");
    let made = Command::new("ffmpeg")
        .args(["-v", "error", "-f", "lavfi", "-i", "testsrc=duration=1:size=320x240:rate=10", "-pix_fmt", "yuv420p"])
        .arg(&nobody)
        .status()
        .unwrap();
    assert!(made.success());
    let tasks = work.join("tasks.toml");
    std::fs::write(
        &tasks,
        format!(
            "[generate]\nbackend = \"veo\"\nendpoint = \"{}\"\nconfig = \"{}\"\nvariations = 2\n\n[extract]\nmodel = \"{}\"\n\n\
             [train]\nenvs = 4\niterations = 1\neval_episodes = 1\n\n[[task]]\nname = \"walk\"\nprompt = \"a person walks across the room\"\n\n\
             [[task]]\nname = \"nobody\"\nprompt = \"a test pattern\"\nvideos = [\"testsrc.mp4\"]\n",
            api.url(),
            config.display(),
            model.display()
        ),
    )
    .unwrap();
    let run = work.join("run");
    let home = work.join("home");
    std::fs::create_dir_all(&home).unwrap();
    let go = || {
        let out = pipeline(&tasks, &run)
            .env("HOME", &home)
            .env("GEMINI_API_KEY", TEST_KEY)
            .env_remove("XDG_CONFIG_HOME")
            .env_remove("UNDERSTUDY_GENERATE_CONFIG")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        stdout
    };
    let stdout = go();
    assert_eq!(api.submissions().len(), 2, "{stdout}");
    // The server sends the same real video twice: the second extraction is the first's result.
    let extracts: Vec<&str> = stage_lines(&stdout).into_iter().filter(|l| l.contains("] extract v0")).collect();
    assert!(extracts.iter().any(|l| l.contains("extract v01") && l.contains("person on 100 % of frames")), "{stdout}");
    assert!(extracts.iter().any(|l| l.contains("extract v02") && l.contains("(done earlier)")), "{stdout}");
    let batch = std::fs::read_to_string(run.join("batch.csv")).unwrap();
    assert!(
        batch.starts_with("task,prompt,clips,kept,plausible_share,rejected\nwalk,a person walks across the room,2,"),
        "{batch}"
    );
    assert!(batch.contains("nobody,a test pattern,1,0,0.000,testsrc: "), "{batch}");
    assert!(batch.contains("testsrc.mp4: no person found in any of its 10 frames"), "{batch}");
    assert!(stdout.contains("[nobody] stopped"), "{stdout}");
    // Re-running pays for nothing again.
    go();
    assert_eq!(api.submissions().len(), 2);
}

#[test]
fn shards_split_the_clips_and_a_final_run_reuses_their_work() {
    let work = scratch_dir("cli-pipeline-shards");
    let tasks = work.join("tasks.toml");
    // A clip that cannot be read is rejected with the reader's message, not a failed run.
    std::fs::write(work.join("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n").unwrap();
    std::fs::write(
        &tasks,
        format!(
            "[train]\nenvs = 4\niterations = 1\neval_episodes = 1\n\n[[task]]\nname = \"wave\"\nprompt = \"a person waves\"\nmotions = [\"{}\", \"{}\", \"{}\", \"broken.bvh\"]\n",
            human_clip("wave_a.toml"),
            human_clip("wave_b.toml"),
            human_clip("wave_glitch.toml")
        ),
    )
    .unwrap();
    let run = work.join("run");
    for shard in ["0/2", "1/2"] {
        let stdout = ok(&["pipeline", s(&tasks), "-o", s(&run), "--shard", shard]);
        let expected = "2 of 4 clips";
        assert!(stdout.contains(&format!("shard {shard}: {expected} done")), "{stdout}");
        assert!(!run.join("report.html").exists(), "a shard does not report");
    }
    let stdout = finish(&tasks, &run);
    let retargets: Vec<&str> = stage_lines(&stdout).into_iter().filter(|l| l.contains("] retarget")).collect();
    assert_eq!(retargets.len(), 4, "{stdout}");
    assert!(retargets.iter().all(|l| l.contains("(done earlier)")), "{stdout}");
    assert!(run.join("report.html").is_file());
    let batch = std::fs::read_to_string(run.join("batch.csv")).unwrap();
    assert!(
        batch.contains("wave,a person waves,4,2,0.500,")
            && batch.contains("broken: retargeting failed: ")
            && batch.contains("broken.bvh, line 3: file ends where `}` was expected"),
        "{batch}"
    );
    let bad = understudy(&["pipeline", s(&tasks), "-o", s(&run), "--shard", "2/2"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--shard 2/2 is not a shard"));
}
