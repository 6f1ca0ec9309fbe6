//! What a run leaves for its users: each task's files copied out of the store into
//! `RUN/tasks/TASK/`, and the run's batch table and report. Every file is written whole or not at
//! all (a temporary file, then a rename).

use std::path::{Path, PathBuf};

use understudy_formats::any::AnyMotion;
use understudy_formats::atomic::write_atomically;
use understudy_report::{RunReport, SeamRow, SequenceReport};

use crate::failure::Failure;
use crate::{OutputFormat, ReadArgs, convert, input};

pub const SEQUENCE_FILE: &str = "sequence.npz";
pub const SEGMENTS_FILE: &str = "sequence.segments.json";
pub const EVAL_FILE: &str = "eval.json";
pub const POLICY_FILE: &str = "policy.onnx";
/// The first evaluation episode as executed (mjlab npz at the control rate, 50 fps for the G1).
pub const ROLLOUT_FILE: &str = "rollout.npz";
/// The evaluation's figures (`understudy eval --plots`), a folder of PNG files.
pub const FIGURES_DIR: &str = "figures";
/// The task's rerun recording: kept human clips, the reference sequence and the rollout.
#[cfg(feature = "view")]
pub const RECORDING_FILE: &str = "recording.rrd";

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| Failure::new(format!("cannot create {}: {e}", parent.display()), "check the run folder"))?;
    }
    Ok(write_atomically(path, |w| std::io::Write::write_all(w, bytes))?)
}

fn copy(from: &Path, to: &Path) -> Result<(), Failure> {
    let bytes = std::fs::read(from)
        .map_err(|e| Failure::new(format!("cannot read {}: {e}", from.display()), "re-run the pipeline"))?;
    write_bytes(to, &bytes)
}

fn relative(path: &Path, base: &Path) -> String {
    path.strip_prefix(base).unwrap_or(path).display().to_string()
}

fn read_robot(
    path: &Path,
    read: &ReadArgs,
) -> Result<(understudy_motion::RobotMotion, understudy_robot::Robot), Failure> {
    let input = input::read(path, read)?;
    match (input.loaded.motion, input.robot) {
        (AnyMotion::Robot(m), Some(robot)) => Ok((m, robot)),
        _ => Err(Failure::new(format!("{} holds no robot motion", path.display()), "this is a bug in understudy")),
    }
}

/// The kept clips into one sequence (`sequence.npz` at 50 fps, mjlab's format, and its
/// `sequence.segments.json`); one kept clip is the sequence by itself.
pub fn stitch_sequence(
    dir: &Path,
    kept: &[&PathBuf],
    transition_secs: &str,
    smooth_secs: Option<f64>,
    read: &ReadArgs,
) -> Result<SequenceReport, Failure> {
    let output = dir.join(SEQUENCE_FILE);
    if let [only] = kept {
        let (motion, robot) = read_robot(only, read)?;
        convert::check_smooth_secs(smooth_secs)?;
        let motion = match smooth_secs {
            Some(secs) => motion.smoothed(secs),
            None => motion,
        };
        let motion = convert::write_mjlab_npz(&output, &motion, &robot)?;
        return Ok(SequenceReport {
            frames: motion.frames(),
            fps: motion.fps().get(),
            duration_secs: motion.duration_secs(),
            seams: Vec::new(),
        });
    }
    let inputs: Vec<PathBuf> = kept.iter().map(|p| (*p).clone()).collect();
    let stitched = crate::stitch_cmd::stitch_files(&crate::stitch_cmd::StitchArgs {
        inputs: &inputs,
        output: &output,
        to: Some(OutputFormat::Npz),
        transition_secs,
        from: &[],
        until: &[],
        mirror: &[],
        fps: Some(convert::MJLAB_FPS),
        smooth_secs,
        json: false,
        read,
    })?;
    let motion = &stitched.sequence.motion;
    Ok(SequenceReport {
        frames: motion.frames(),
        fps: motion.fps().get(),
        duration_secs: motion.duration_secs(),
        seams: stitched
            .seams
            .iter()
            .map(|s| SeamRow {
                from: s.from.clone(),
                to: s.to.clone(),
                transition_secs: s.transition_secs,
                max_speed_to_limit: s.max_speed_to_limit,
                limits_respected: s.limits_respected,
                self_collision_frames_interpolated: s.self_collision_frames_interpolated,
                self_collision_frames: s.self_collision_frames,
                self_collision_depth_m: s.self_collision_depth_m,
                limits: s.limits_summary(),
                self_collision: s.self_collision_summary(),
            })
            .collect(),
    })
}

/// Every clip's mjlab npz (written by its retarget stage) copied to `clips/NAME.npz` when kept,
/// `clips/rejected/NAME.npz` otherwise; returns each clip's file relative to the run folder.
pub fn write_clips<'a>(
    task_dir: &Path,
    run_dir: &Path,
    clips: impl Iterator<Item = (&'a String, Option<PathBuf>, bool)>,
) -> Result<Vec<Option<String>>, Failure> {
    let mut links = Vec::new();
    for (name, npz, kept) in clips {
        let Some(npz) = npz else {
            links.push(None);
            continue;
        };
        let folder = if kept { task_dir.join("clips") } else { task_dir.join("clips").join("rejected") };
        let out = folder.join(format!("{name}.npz"));
        copy(&npz, &out)?;
        links.push(Some(relative(&out, run_dir)));
    }
    Ok(links)
}

/// Copies the task's results out of the store; returns (label, path relative to the run folder).
pub fn publish_task(
    task_dir: &Path,
    stitch_dir: &Path,
    train_dir: &Path,
    eval_dir: &Path,
    export_dir: &Path,
    run_dir: &Path,
) -> Result<Vec<(String, String)>, Failure> {
    let curves = crate::policy_run::CURVES_FILE;
    let curves_figure = crate::policy_run::CURVES_FIGURE;
    let mut files: Vec<(String, PathBuf, String)> = [
        ("sequence (mjlab npz)", stitch_dir.join(SEQUENCE_FILE), SEQUENCE_FILE),
        ("segments", stitch_dir.join(SEGMENTS_FILE), SEGMENTS_FILE),
        ("policy (ONNX)", export_dir.join(POLICY_FILE), POLICY_FILE),
        ("evaluation", eval_dir.join(EVAL_FILE), EVAL_FILE),
        ("policy rollout (mjlab npz)", eval_dir.join(ROLLOUT_FILE), ROLLOUT_FILE),
        ("training curve", train_dir.join(curves), curves),
        ("figure: training", train_dir.join(curves_figure), curves_figure),
    ]
    .into_iter()
    .map(|(label, from, name)| (label.to_owned(), from, name.to_owned()))
    .collect();
    for name in crate::eval_figures::FILES {
        let label = format!("figure: {}", name.trim_end_matches(".png").replace('_', " "));
        files.push((label, eval_dir.join(FIGURES_DIR).join(name), format!("{FIGURES_DIR}/{name}")));
    }
    let mut links = Vec::new();
    for (label, from, name) in files {
        if !from.is_file() {
            continue;
        }
        let to = task_dir.join(name);
        copy(&from, &to)?;
        links.push((label, relative(&to, run_dir)));
    }
    links.push(("training run".into(), relative(train_dir, run_dir)));
    Ok(links)
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text.to_owned() }
}

/// `batch.csv` (per prompt: clips, kept, share, reasons), `report.json` and `report.html`.
pub fn write_run_files(run_dir: &Path, report: &RunReport) -> Result<(), Failure> {
    let mut csv = String::from("task,prompt,clips,kept,plausible_share,rejected\n");
    for task in &report.tasks {
        let reasons: Vec<String> =
            task.clips.iter().filter(|c| !c.kept).map(|c| format!("{}: {}", c.name, c.reasons.join("; "))).collect();
        csv.push_str(&format!(
            "{},{},{},{},{:.3},{}\n",
            csv_field(&task.name),
            csv_field(&task.prompt),
            task.clips.len(),
            task.kept(),
            task.kept() as f64 / task.clips.len().max(1) as f64,
            csv_field(&reasons.join(" | "))
        ));
    }
    write_bytes(&run_dir.join("batch.csv"), csv.as_bytes())?;
    let json = serde_json::to_string_pretty(report).map_err(|e| Failure::new(e.to_string(), ""))?;
    write_bytes(&run_dir.join("report.json"), json.as_bytes())?;
    let html = understudy_report::render_html(report)
        .map_err(|e| Failure::new(e.to_string(), "this is a bug in understudy"))?;
    write_bytes(&run_dir.join("report.html"), html.as_bytes())
}

/// Writes the task's recording: the reference sequence (grey) and the policy's rollout (orange)
/// in the same place, each kept human clip (blue) beside them, all from time 0.
#[cfg(feature = "view")]
pub fn record_task(
    output: &Path,
    sequence: &Path,
    rollout: &Path,
    humans: &[&PathBuf],
    read: &ReadArgs,
) -> Result<(), Failure> {
    use understudy_motion::Vec3;
    use understudy_view::palette;

    let (reference, robot) = read_robot(sequence, read)?;
    let policy = if rollout.is_file() { Some(read_robot(rollout, read)?.0) } else { None };
    let mut recording = crate::view_cmd::record_reference_and_policy(
        output,
        "understudy pipeline",
        &robot,
        &reference,
        policy.as_ref(),
    )?;
    for (k, path) in humans.iter().enumerate() {
        let AnyMotion::Human(human) = input::read(path, read)?.loaded.motion else { continue };
        let name = format!("human_{k}_{}", path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default());
        recording.human(&name, &human, Vec3::new(0.0, 1.5 * (k + 1) as f64, 0.0), palette::HUMAN)?;
    }
    recording.finish()?;
    Ok(())
}

/// Copies the recording into the task folder; its link for the report.
#[cfg(feature = "view")]
pub fn publish_recording(task_dir: &Path, view_dir: &Path, run_dir: &Path) -> Result<Vec<(String, String)>, Failure> {
    let to = task_dir.join(RECORDING_FILE);
    copy(&view_dir.join(RECORDING_FILE), &to)?;
    Ok(vec![("rerun recording (`rerun FILE`)".to_owned(), relative(&to, run_dir))])
}
