//! `understudy pipeline tasks.toml -o RUN`: prompts to policies. For each task: videos (generated,
//! or yours) → human motion → robot motion → a verdict per clip → the kept clips stitched into one
//! sequence → a policy trained on it → evaluated → exported; then the batch table and the report.
//!
//! Every stage's result lives in `RUN/store/` under the hash of its inputs ([`store`]), so a
//! re-run — after a kill, a crash, or an edit of the tasks file — redoes only what changed and
//! what was interrupted (a training from its last checkpoint), and gives the same files as a run
//! that was never stopped. What users read is copied to
//! `RUN/tasks/TASK/` (clips, `sequence.npz` for mjlab, `policy.onnx`, `eval.json`), with
//! `RUN/batch.csv`, `RUN/report.json` and `RUN/report.html` beside.

pub mod judge;
mod outputs;
pub mod store;
pub mod tasks;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use understudy_formats::any::AnyMotion;
use understudy_report::{ClipReport, EvaluationReport, RetargetSummary, RunReport, TaskReport};
use understudy_retarget::{QualityReport, RetargetMap, detect_preset, retarget};
use understudy_robot::Robot;
use understudy_vision::{PlausibilityReport, VisionError};

use crate::failure::{Failure, Outcome};
use crate::policy_run::sha256_file as file_sha256;
use crate::{BvhUnits, ReadArgs, input};
use judge::{HumanSpeeds, human_speeds};
use store::Store;
use tasks::{Task, TasksFile};

/// Command-line overrides of the tasks file's `[train]` section.
#[derive(Debug, Default, Clone, Copy)]
pub struct Overrides {
    pub iterations: Option<u64>,
    pub envs: Option<usize>,
    pub eval_episodes: Option<usize>,
}

pub struct PipelineArgs<'a> {
    pub tasks: &'a Path,
    pub output: &'a Path,
    /// `(i, n)`: only every n-th clip from the i-th, and only the per-clip stages.
    pub shard: Option<(usize, usize)>,
    pub overrides: Overrides,
    /// The command line, for the report.
    pub command: String,
}

/// Where a clip comes from.
#[derive(Debug, Clone)]
enum Source {
    Motion(PathBuf),
    Video(PathBuf),
    /// A video job that did not produce a video.
    NoVideo(String),
}

#[derive(Debug, Clone)]
struct Clip {
    task: usize,
    name: String,
    source: Source,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct ExtractResult {
    failure: Option<String>,
    report: Option<PlausibilityReport>,
    /// Why the overlay video could not be written (the motion is kept all the same).
    overlay_failure: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct RetargetResult {
    failure: Option<String>,
    frames: usize,
    duration_secs: f64,
    speeds: Option<HumanSpeeds>,
    quality: Option<QualityReport>,
}

/// What the per-clip stages found.
#[derive(Debug, Clone)]
struct ClipOutcome {
    clip: Clip,
    video: Option<PlausibilityReport>,
    retargeted: Option<RetargetResult>,
    /// The robot motion (`NAME.umotion`, with `NAME.npz` beside), when retargeting succeeded.
    robot_motion: Option<PathBuf>,
    /// The video with the landmarks and skeleton drawn, for clips from video.
    overlay: Option<PathBuf>,
    /// The human motion the clip was retargeted from.
    #[cfg_attr(not(feature = "view"), allow(dead_code))]
    human: Option<PathBuf>,
    reasons: Vec<String>,
}

const HUMAN_FILE: &str = "human.umotion";
const OVERLAY_FILE: &str = "overlay.mp4";

fn say(task: &str, what: &str, detail: &str) {
    println!("[{task}] {what:<28} {detail}");
}

fn cached(done: bool) -> &'static str {
    if done { " (done earlier)" } else { "" }
}

pub fn run(args: &PipelineArgs<'_>) -> Outcome {
    let started = Instant::now();
    let (mut file, mut tasks) = tasks::load(args.tasks)?;
    let o = args.overrides;
    if let Some(iterations) = o.iterations {
        file.train.iterations = iterations;
        tasks.iter_mut().for_each(|t| t.iterations = None);
    }
    file.train.envs = o.envs.unwrap_or(file.train.envs);
    file.train.eval_episodes = o.eval_episodes.unwrap_or(file.train.eval_episodes);
    if let Some((i, n)) = args.shard
        && (n == 0 || i >= n)
    {
        return Err(Failure::new(
            format!("--shard {i}/{n} is not a shard"),
            "give I/N with 0 ≤ I < N, e.g. --shard 0/4",
        ));
    }
    std::fs::create_dir_all(args.output).map_err(|e| {
        Failure::new(format!("cannot create {}: {e}", args.output.display()), "choose another -o folder")
    })?;
    let store = Store::open(&args.output.join("store"))?;
    let robot = Robot::from_name(&file.robot.name)?;
    let read = ReadArgs {
        robot: robot.name().to_owned(),
        input_fps: understudy_formats::robot_csv::CSV_DEFAULT_FPS,
        bvh_units: BvhUnits::Auto,
        body_model: None,
    };

    let clips = sources(&file, &tasks, args.output)?;
    let mine: Vec<Clip> = clips
        .iter()
        .enumerate()
        .filter(|(k, _)| args.shard.is_none_or(|(i, n)| k % n == i))
        .map(|(_, c)| c.clone())
        .collect();
    let outcomes = clip_stages(&store, &file, &tasks, &robot, &read, &mine)?;
    if let Some((i, n)) = args.shard {
        println!(
            "shard {i}/{n}: {} of {} clips done; run without --shard (on the same RUN folder) to stitch, train and report",
            outcomes.len(),
            clips.len()
        );
        return Ok(());
    }

    let mut report = RunReport {
        title: format!("understudy run: {}", args.tasks.display()),
        command: args.command.clone(),
        tasks_file: args.tasks.display().to_string(),
        tasks_toml: std::fs::read_to_string(args.tasks).unwrap_or_default(),
        robot: robot.name().to_owned(),
        ..RunReport::default()
    };
    for (t, task) in tasks.iter().enumerate() {
        let mine: Vec<&ClipOutcome> = outcomes.iter().filter(|o| o.clip.task == t).collect();
        report.tasks.push(task_stages(&store, &file, task, &mine, &read, args.output)?);
    }
    report.wall_secs = started.elapsed().as_secs_f64();
    report.notes.push(format!(
        "training: {} PPO iterations × {} environments per task unless the task says (BeyondMimic trains for tens of thousands on a GPU; \
         `sequence.npz` is ready for mjlab: see docs/PIPELINE.md)",
        file.train.iterations, file.train.envs
    ));
    outputs::write_run_files(args.output, &report)?;
    print_summary(&report);
    println!(
        "done in {:.1} s: {} · {} · {}",
        report.wall_secs,
        args.output.join("report.html").display(),
        args.output.join("batch.csv").display(),
        args.output.join("tasks").display()
    );
    Ok(())
}

/// Every task's clips, in order: its motions, its videos, or the videos generated for it.
fn sources(file: &TasksFile, tasks: &[Task], run_dir: &Path) -> Result<Vec<Clip>, Failure> {
    let mut clips = Vec::new();
    let generated = generate_videos(file, tasks, run_dir)?;
    for (t, task) in tasks.iter().enumerate() {
        let mut names = std::collections::BTreeSet::new();
        let mut add = |stem: String, source: Source| {
            let mut name = stem.clone();
            let mut k = 2;
            while !names.insert(name.clone()) {
                name = format!("{stem}-{k}");
                k += 1;
            }
            clips.push(Clip { task: t, name, source });
        };
        let stem = |p: &Path| p.file_stem().map_or_else(|| "clip".to_owned(), |s| s.to_string_lossy().into_owned());
        for path in &task.motions {
            add(stem(path), Source::Motion(path.clone()));
        }
        for path in &task.videos {
            add(stem(path), Source::Video(path.clone()));
        }
        for (name, source) in generated.iter().filter(|(task_index, ..)| *task_index == t).map(|(_, n, s)| (n, s)) {
            add(name.clone(), source.clone());
        }
    }
    Ok(clips)
}

/// Generates the videos of the tasks that bring none, through `understudy generate`'s job folder
/// (`RUN/generate`): a re-run polls what was submitted and pays for nothing twice.
fn generate_videos(file: &TasksFile, tasks: &[Task], run_dir: &Path) -> Result<Vec<(usize, String, Source)>, Failure> {
    let wanted: Vec<(usize, &Task)> = tasks.iter().enumerate().filter(|(_, t)| t.generates()).collect();
    if wanted.is_empty() {
        return Ok(Vec::new());
    }
    let g = &file.generate;
    let config = crate::generate_cmd::load_config(g.config.as_deref())?;
    let backend = config.backend(g.backend.kind(), g.endpoint.as_deref(), &crate::generate_cmd::env_var)?;
    let specs: Vec<understudy_generate::tasks::TaskSpec> = wanted
        .iter()
        .map(|(_, t)| understudy_generate::tasks::TaskSpec {
            name: Some(t.name.clone()),
            prompt: t.prompt.clone(),
            variations: Some(t.variations),
            duration_secs: t.duration_secs,
            aspect_ratio: None,
            resolution: None,
        })
        .collect();
    let defaults = understudy_generate::VideoParams {
        duration_secs: g.duration_secs,
        aspect_ratio: g.aspect_ratio.clone(),
        resolution: g.resolution.clone(),
    };
    let planned = understudy_generate::tasks::plan_jobs(
        &specs,
        g.variations,
        &defaults,
        &understudy_generate::Prompts::built_in(),
        config.run.safety_rewordings,
        backend.name(),
        backend.model(),
    );
    let ids: Vec<String> = planned.iter().map(|j| j.id.clone()).collect();
    let folder = run_dir.join("generate");
    let (summary, jobs) = crate::generate_cmd::run_batch(&folder, backend.as_ref(), planned, &config, false)?;
    if summary.unfinished > 0 {
        return Err(Failure::new(
            format!("{} videos are still being generated", summary.unfinished),
            "re-run the same command later: submitted operations are polled again, not paid for again",
        ));
    }
    let mut out = Vec::new();
    for job in jobs.iter().filter(|j| ids.contains(&j.id)) {
        let Some(t) = wanted.iter().find(|(_, t)| t.name == job.task).map(|(i, _)| *i) else { continue };
        let name = format!("v{:02}", job.variation);
        let source = match (&job.state, &job.output) {
            (understudy_generate::JobState::Done, Some(video)) => Source::Video(folder.join(video)),
            _ => Source::NoVideo(format!(
                "no video: {}",
                job.error.clone().unwrap_or_else(|| format!("{:?}", job.state).to_lowercase())
            )),
        };
        out.push((t, name, source));
    }
    out.sort_by(|a, b| (a.0, &a.1).cmp(&(b.0, &b.1)));
    Ok(out)
}

/// A clip's human motion, or why it has none.
#[derive(Default)]
struct Human {
    motion: Option<PathBuf>,
    video: Option<PlausibilityReport>,
    overlay: Option<PathBuf>,
    failure: Option<String>,
}

/// The extract stage: the pose model is loaded (and its file hashed) once per run, on the first
/// video that needs it.
struct Extractor<'a> {
    file: &'a TasksFile,
    /// The model, its path and its SHA-256.
    model: Option<(understudy_vision::PoseModel, PathBuf, String)>,
}

impl Extractor<'_> {
    fn model_identity(&mut self) -> Result<(PathBuf, String), Failure> {
        if let Some((_, path, sha)) = &self.model {
            return Ok((path.clone(), sha.clone()));
        }
        let path = understudy_vision::resolve_model(&self.file.extract.model)?;
        let sha = file_sha256(&path)?;
        let model = understudy_vision::PoseModel::load(&path, 0)?;
        self.model = Some((model, path.clone(), sha.clone()));
        Ok((path, sha))
    }

    fn extract(&mut self, store: &Store, task: &str, clip: &str, video: &Path) -> Result<Human, Failure> {
        let x = &self.file.extract;
        let (_, model_sha) = self.model_identity()?;
        let key = Store::key("extract", &(file_sha256(video)?, model_sha, x.fps, x.fov_deg));
        let clock = Instant::now();
        let label = format!("extract {clip}");
        let done = store.run("extract", &key, false, |dir| {
            say(task, &label, "…");
            let Some((model, ..)) = self.model.as_mut() else { unreachable!("identified above") };
            extract_video(
                dir,
                video,
                model,
                crate::extract_cmd::options(x.fps, x.fov_deg, understudy_vision::ExtractOptions::default().max_side)?,
            )
        })?;
        let r = done.result;
        let detail = match (&r.failure, &r.report) {
            (Some(f), _) => format!("failed: {f}"),
            (None, Some(p)) => format!("person on {:.0} % of frames", 100.0 * p.person_fraction),
            _ => String::new(),
        };
        say(task, &label, &format!("{detail}, {:.1} s{}", clock.elapsed().as_secs_f64(), cached(done.cached)));
        let overlay = (r.failure.is_none() && r.overlay_failure.is_none()).then(|| done.dir.join(OVERLAY_FILE));
        Ok(match r.failure {
            Some(f) => Human { video: r.report, failure: Some(f), ..Human::default() },
            None => Human { motion: Some(done.dir.join(HUMAN_FILE)), video: r.report, overlay, failure: None },
        })
    }
}

/// One video → `dir/human.umotion` and `dir/overlay.mp4`, with a progress bar on stderr (only on
/// a terminal: the stage lines on stdout stay a log).
fn extract_video(
    dir: &Path,
    video: &Path,
    model: &mut understudy_vision::PoseModel,
    options: understudy_vision::ExtractOptions,
) -> Result<ExtractResult, Failure> {
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let extracted = understudy_vision::extract(video, model, &options, &mut |done, expected| {
        bar.set_length(expected.unwrap_or(done).max(done) as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    match extracted {
        Ok(extraction) => {
            understudy_formats::native::write_native_human(&dir.join(HUMAN_FILE), &extraction.motion)?;
            let overlay = understudy_vision::overlay::write_overlay(
                video,
                &extraction.plan,
                &extraction.detections,
                &dir.join(OVERLAY_FILE),
            );
            Ok(ExtractResult {
                failure: None,
                report: Some(extraction.report),
                overlay_failure: overlay.err().map(|e| e.to_string()),
            })
        }
        // What is wrong with the video is the clip's verdict (kept with the result); what is wrong
        // with this machine (no ffmpeg, no runtime, no model, a full disk) stops the run, so a
        // re-run after the fix extracts the clip.
        Err(
            e @ (VisionError::NotAVideo { .. }
            | VisionError::NoVideoStream { .. }
            | VisionError::EmptyVideo { .. }
            | VisionError::Decode { .. }
            | VisionError::NoPerson { .. }
            | VisionError::TooFewFrames { .. }),
        ) => Ok(ExtractResult { failure: Some(e.to_string()), report: None, overlay_failure: None }),
        Err(e) => Err(e.into()),
    }
}

/// Extraction (one video at a time: the pose model uses all but one core), then retargeting (all
/// clips in parallel), then each clip's verdict.
fn clip_stages(
    store: &Store,
    file: &TasksFile,
    tasks: &[Task],
    robot: &Robot,
    read: &ReadArgs,
    clips: &[Clip],
) -> Result<Vec<ClipOutcome>, Failure> {
    let mut extractor = Extractor { file, model: None };
    let mut humans: Vec<Human> = Vec::new();
    for clip in clips {
        humans.push(match &clip.source {
            Source::Motion(path) => Human { motion: Some(path.clone()), ..Human::default() },
            Source::NoVideo(reason) => Human { failure: Some(reason.clone()), ..Human::default() },
            Source::Video(video) => extractor.extract(store, &tasks[clip.task].name, &clip.name, video)?,
        });
    }
    let map = RetargetMap::resolve(robot.name(), robot).map_err(|e| Failure::new(e, ""))?;
    let retargeted: Vec<Result<Option<(RetargetResult, PathBuf)>, Failure>> = clips
        .par_iter()
        .zip(&humans)
        .map(|(clip, human)| {
            let Some(human) = &human.motion else { return Ok(None) };
            let task = &tasks[clip.task].name;
            let key = Store::key("retarget", &(file_sha256(human)?, robot.name(), &clip.name));
            let clock = Instant::now();
            let done =
                store.run("retarget", &key, false, |dir| retarget_clip(dir, human, &clip.name, robot, &map, read))?;
            let r = &done.result;
            let detail = match (&r.failure, &r.quality) {
                (Some(f), _) => format!("failed: {f}"),
                (None, Some(q)) => format!("keypoint error {:.3} m, {} frames", q.keypoint_error_mean_m, q.frames),
                _ => String::new(),
            };
            say(
                task,
                &format!("retarget {}", clip.name),
                &format!("{detail}, {:.1} s{}", clock.elapsed().as_secs_f64(), cached(done.cached)),
            );
            Ok(Some((done.result, done.dir.join(format!("{}.umotion", clip.name)))))
        })
        .collect();
    let mut outcomes = Vec::new();
    for ((clip, human), retargeted) in clips.iter().zip(humans).zip(retargeted) {
        let (retargeted, robot_motion) = match retargeted? {
            Some((r, path)) => {
                let written = r.failure.is_none().then_some(path);
                (Some(r), written)
            }
            None => (None, None),
        };
        let Human { video, overlay, failure, motion: human } = human;
        let reasons = match (&failure, &retargeted) {
            (Some(f), _) => vec![f.clone()],
            (None, Some(r)) => match (&r.failure, &r.speeds) {
                (Some(f), _) => vec![format!("retargeting failed: {f}")],
                (None, Some(speeds)) => {
                    judge::judge(&file.judge, r.duration_secs, speeds, video.as_ref(), r.quality.as_ref())
                }
                _ => vec!["nothing measured".into()],
            },
            (None, None) => vec!["no human motion".into()],
        };
        let verdict = if reasons.is_empty() { "kept".to_owned() } else { format!("rejected: {}", reasons.join("; ")) };
        say(&tasks[clip.task].name, &format!("judge {}", clip.name), &verdict);
        outcomes.push(ClipOutcome { clip: clip.clone(), video, retargeted, robot_motion, overlay, human, reasons });
    }
    Ok(outcomes)
}

fn retarget_clip(
    dir: &Path,
    human: &Path,
    name: &str,
    robot: &Robot,
    map: &RetargetMap,
    read: &ReadArgs,
) -> Result<RetargetResult, Failure> {
    let failed =
        |f: String| RetargetResult { failure: Some(f), frames: 0, duration_secs: 0.0, speeds: None, quality: None };
    let motion = match input::read(human, read) {
        Ok(input) => match input.loaded.motion {
            AnyMotion::Human(h) => h,
            AnyMotion::Robot(_) => return Ok(failed(format!("{} holds robot motion", human.display()))),
        },
        Err(f) => return Ok(failed(f.message)),
    };
    let speeds = human_speeds(&motion);
    let preset = match detect_preset(motion.skeleton()) {
        Ok(p) => p,
        Err(e) => return Ok(failed(e.to_string())),
    };
    let result = match retarget(robot, map, &preset, &motion) {
        Ok(r) => r,
        Err(e) => return Ok(failed(e.to_string())),
    };
    understudy_formats::native::write_native_robot(&dir.join(format!("{name}.umotion")), robot.name(), &result.motion)?;
    crate::convert::write_mjlab_npz(&dir.join(format!("{name}.npz")), &result.motion, robot)?;
    Ok(RetargetResult {
        failure: None,
        frames: motion.frames(),
        duration_secs: motion.duration_secs(),
        speeds: Some(speeds),
        quality: Some(result.report),
    })
}

/// Stitch, train, evaluate and export one task's kept clips; the task's part of the report.
fn task_stages(
    store: &Store,
    file: &TasksFile,
    task: &Task,
    clips: &[&ClipOutcome],
    read: &ReadArgs,
    run_dir: &Path,
) -> Result<TaskReport, Failure> {
    let name = &task.name;
    let mut report = TaskReport { name: name.clone(), prompt: task.prompt.clone(), ..TaskReport::default() };
    // Published afresh from the store each run, so nothing of an earlier run's clips lingers.
    let task_dir = run_dir.join("tasks").join(name);
    if task_dir.exists() {
        std::fs::remove_dir_all(&task_dir).map_err(|e| {
            Failure::new(format!("cannot clear {}: {e}", task_dir.display()), "check the run folder's permissions")
        })?;
    }
    for o in clips {
        report.clips.push(clip_report(o));
    }
    let kept: Vec<&PathBuf> =
        clips.iter().filter(|o| o.reasons.is_empty()).filter_map(|o| o.robot_motion.as_ref()).collect();
    let links = outputs::write_clips(
        &task_dir,
        run_dir,
        clips
            .iter()
            .map(|o| (&o.clip.name, o.robot_motion.as_ref().map(|p| p.with_extension("npz")), o.reasons.is_empty())),
    )?;
    for ((clip, link), o) in report.clips.iter_mut().zip(links).zip(clips) {
        clip.artefacts.extend(link.map(|l| ("robot npz".to_owned(), l)));
        if let Some(overlay) = &o.overlay {
            let path = overlay.strip_prefix(run_dir).unwrap_or(overlay).display().to_string();
            clip.artefacts.push(("overlay video".to_owned(), path));
        }
    }
    if kept.is_empty() {
        report.stopped = Some("no clip passed the judge; see the reasons above".into());
        say(name, "stopped", "no plausible clip");
        return Ok(report);
    }
    let mut train = file.train.clone();
    train.iterations = task.iterations.unwrap_or(train.iterations);
    let t = &train;

    let mut hashes = Vec::new();
    for path in &kept {
        hashes.push(file_sha256(path)?);
    }
    // Without smoothing the key is the one stores made before the setting existed.
    let smooth = (t.smooth_secs != 0.0).then_some(t.smooth_secs);
    let key = match smooth {
        None => Store::key("stitch", &(&hashes, &t.transition_secs, &read.robot)),
        Some(secs) => Store::key("stitch", &(&hashes, &t.transition_secs, &read.robot, secs)),
    };
    let stitched = store
        .run("stitch", &key, false, |dir| outputs::stitch_sequence(dir, &kept, &t.transition_secs, smooth, read))?;
    let sequence_path = stitched.dir.join(outputs::SEQUENCE_FILE);
    let seq = &stitched.result;
    say(
        name,
        "stitch",
        &format!(
            "{} clips → {} frames ({:.1} s){}{}",
            kept.len(),
            seq.frames,
            seq.duration_secs,
            smooth.map(|s| format!(", smoothed by σ {s} s")).unwrap_or_default(),
            cached(stitched.cached)
        ),
    );
    report.sequence = Some(stitched.result.clone());

    let config_hash = |p: &Option<PathBuf>| p.as_deref().map(file_sha256).transpose();
    let train_key = Store::key(
        "train",
        &(
            file_sha256(&sequence_path)?,
            file_sha256(&stitched.dir.join(outputs::SEGMENTS_FILE)).ok(),
            t.envs,
            t.iterations,
            t.checkpoint_every,
            config_hash(&t.env_config)?,
            config_hash(&t.ppo_config)?,
        ),
    );
    say(name, "train", &format!("{} iterations × {} environments …", t.iterations, t.envs));
    // Resumed from its last checkpoint when interrupted: a checkpoint holds the learner and the
    // environments' episodes in progress, so the policy is the one an uninterrupted run gives.
    let trained = store.run("train", &train_key, true, |dir| {
        crate::train_cmd::run(&crate::train_cmd::TrainArgs {
            motion: &sequence_path,
            output: dir,
            envs: t.envs,
            iterations: Some(t.iterations),
            budget_mins: None,
            checkpoint_every: t.checkpoint_every.min(t.iterations).max(1),
            keep_every: 0,
            env_config: t.env_config.as_deref(),
            ppo_config: t.ppo_config.as_deref(),
            init_from: None,
            threads: None,
            read,
        })
    })?;
    say(name, "train", &format!("iteration {}{}", t.iterations, cached(trained.cached)));
    report.training = Some(crate::policy_run::read_training(&trained.dir, t.envs)?);

    // The rollout file and the figures are part of the key: stores from before they were written
    // redo the stage.
    let eval_key = Store::key("eval", &(&train_key, t.eval_episodes, outputs::ROLLOUT_FILE, outputs::FIGURES_DIR));
    let evaluated = store.run("eval", &eval_key, false, |dir| {
        let mut e = crate::eval_cmd::evaluate(&crate::eval_cmd::EvalArgs {
            run: &trained.dir,
            motion: None,
            episodes: t.eval_episodes,
            payload_kg: None,
            payload_body: "right_hand",
            clean: false,
            seed: None,
            json: false,
            trace: true,
            segments: true,
            rollout: Some(&dir.join(outputs::ROLLOUT_FILE)),
            plots: None,
            recording: None,
            checkpoints: false,
        })?;
        crate::eval_figures::write(&dir.join(outputs::FIGURES_DIR), &e, None)?;
        e.motion = outputs::SEQUENCE_FILE.into();
        let text = serde_json::to_string_pretty(&e).map_err(|e| Failure::new(e.to_string(), ""))?;
        crate::policy_run::write_text(&dir.join(outputs::EVAL_FILE), &text)?;
        Ok(EvaluationReport {
            episodes: e.episodes,
            success_rate: e.success_rate,
            body_pos_m: e.errors.body_pos_m,
            body_pos_std_m: e.mean_and_spread(|e| e.body_pos_m).1,
            upper_body_pos_m: e.errors.upper_body_pos_m,
            lower_body_pos_m: e.errors.lower_body_pos_m,
            joint_pos_rad: e.errors.joint_pos_rad,
            end_effector_pos_m: e.errors.end_effector_pos_m,
            anchored_body_pos_m: e.errors.anchored_body_pos_m,
            segments: e
                .per_segment
                .iter()
                .map(|g| understudy_report::SegmentEvaluation {
                    name: g.name.clone(),
                    steps: g.end_frame - g.start_frame,
                    success_rate: g.success_rate,
                    body_pos_m: g.errors.body_pos_m,
                })
                .collect(),
            trace: e.trace,
        })
    })?;
    let e = &evaluated.result;
    say(
        name,
        "eval",
        &format!(
            "success {:.0} % of {} episodes, body error {:.3} m{}",
            100.0 * e.success_rate,
            e.episodes,
            e.body_pos_m,
            cached(evaluated.cached)
        ),
    );
    report.evaluation = Some(evaluated.result.clone());

    let exported = store.run("export", &Store::key("export", &train_key), false, |dir| {
        crate::export_cmd::run(&trained.dir, &dir.join(outputs::POLICY_FILE))?;
        Ok(())
    })?;
    say(name, "export", &format!("policy.onnx{}", cached(exported.cached)));
    report.artefacts =
        outputs::publish_task(&task_dir, &stitched.dir, &trained.dir, &evaluated.dir, &exported.dir, run_dir)?;
    #[cfg(feature = "view")]
    {
        let humans: Vec<&PathBuf> =
            clips.iter().filter(|o| o.reasons.is_empty()).filter_map(|o| o.human.as_ref()).collect();
        let mut human_hashes = Vec::new();
        for path in &humans {
            human_hashes.push(file_sha256(path)?);
        }
        let view_key = Store::key("view", &(&eval_key, &human_hashes));
        let recorded = store.run("view", &view_key, false, |dir| {
            outputs::record_task(
                &dir.join(outputs::RECORDING_FILE),
                &sequence_path,
                &evaluated.dir.join(outputs::ROLLOUT_FILE),
                &humans,
                read,
            )
        })?;
        say(name, "view", &format!("{}{}", outputs::RECORDING_FILE, cached(recorded.cached)));
        report.artefacts.extend(outputs::publish_recording(&task_dir, &recorded.dir, run_dir)?);
    }
    Ok(report)
}

fn print_summary(report: &RunReport) {
    println!();
    println!("{:<24} {:>5} {:>5}  {:>8} {:>10}  rejected", "task", "clips", "kept", "success", "body err");
    for t in &report.tasks {
        let (success, error) = t.evaluation.as_ref().map_or(("–".to_owned(), "–".to_owned()), |e| {
            (format!("{:.0} %", 100.0 * e.success_rate), format!("{:.3} m", e.body_pos_m))
        });
        let rejected: Vec<&str> = t.clips.iter().filter(|c| !c.kept).map(|c| c.name.as_str()).collect();
        println!(
            "{:<24} {:>5} {:>5}  {success:>8} {error:>10}  {}",
            t.name,
            t.clips.len(),
            t.kept(),
            rejected.join(", ")
        );
    }
}

fn clip_report(o: &ClipOutcome) -> ClipReport {
    let source = match &o.clip.source {
        Source::Motion(p) => format!("motion {}", p.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()),
        Source::Video(p) => format!("video {}", p.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()),
        Source::NoVideo(_) => "video (not generated)".into(),
    };
    let r = o.retargeted.as_ref();
    ClipReport {
        name: o.clip.name.clone(),
        source,
        kept: o.reasons.is_empty(),
        reasons: o.reasons.clone(),
        frames: r.map_or(0, |r| r.frames),
        duration_secs: r.map_or(0.0, |r| r.duration_secs),
        retarget: r.and_then(|r| r.quality.as_ref()).map(|q| RetargetSummary {
            keypoint_error_mean_m: q.keypoint_error_mean_m,
            keypoint_error_max_m: q.keypoint_error_max_m,
            joint_limit_margin_rad: q.joints.joint_limit_margin_rad,
            max_speed_to_limit: q.joints.max_speed_to_limit,
            penetration_m: q.penetration_m,
            foot_slide_median_m_per_sec: q.feet.foot_slide_median_m_per_sec,
            self_collision_frames: q.self_collisions.iter().map(|c| c.frames).max().unwrap_or(0),
        }),
        person_fraction: o.video.as_ref().map(|v| v.person_fraction),
        artefacts: Vec::new(),
    }
}
