//! `understudy retarget`: human motion files → robot motion, one file or many in parallel.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use understudy_formats::any::AnyMotion;
use understudy_retarget::{QualityReport, RetargetMap, SkeletonPreset, detect_preset, retarget};
use understudy_robot::Robot;

use crate::failure::{Failure, Outcome};
use crate::{OutputFormat, ReadArgs, convert, input};

/// One clip's input and either its output file and report, or why it failed.
type ClipOutcome = (PathBuf, Result<(PathBuf, QualityReport), Failure>);

pub struct RetargetArgs<'a> {
    pub inputs: &'a [PathBuf],
    pub output: &'a Path,
    pub to: Option<OutputFormat>,
    pub map: Option<&'a str>,
    pub preset: Option<&'a Path>,
    pub json: bool,
    pub read: &'a ReadArgs,
}

/// Expands folders into the motion files they hold (sorted).
fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, Failure> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let entries = std::fs::read_dir(input)
                .map_err(|e| Failure::new(format!("cannot list {}: {e}", input.display()), "check the folder"))?;
            let mut found: Vec<PathBuf> = entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.extension()
                        .and_then(|e| e.to_str())
                        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "bvh" | "npz" | "umotion"))
                })
                .collect();
            found.sort();
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    if files.is_empty() {
        return Err(Failure::new(
            "no motion files to retarget",
            "pass .bvh, .npz (AMASS, GVHMR) or .umotion files, or folders of them",
        ));
    }
    Ok(files)
}

pub fn run(args: RetargetArgs<'_>) -> Outcome {
    let files = expand(args.inputs)?;
    let robot = Robot::from_name(&args.read.robot)?;
    let map = RetargetMap::resolve(args.map.unwrap_or(robot.name()), &robot)
        .map_err(|e| Failure::new(e, "pass a map TOML with --map (see crates/retarget/maps/g1.toml)"))?;
    let preset = match args.preset {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Failure::new(format!("cannot read {}: {e}", path.display()), "check the path"))?;
            Some(
                SkeletonPreset::from_toml(&text, &path.display().to_string())
                    .map_err(|e| Failure::new(e.to_string(), e.hint()))?,
            )
        }
        None => None,
    };
    let single = files.len() == 1 && !args.output.is_dir() && args.output.extension().is_some();
    let format = args.to.unwrap_or(if single {
        convert::format_from_extension(args.output).unwrap_or(OutputFormat::Npz)
    } else {
        OutputFormat::Npz
    });
    if !single {
        std::fs::create_dir_all(args.output).map_err(|e| {
            Failure::new(format!("cannot create {}: {e}", args.output.display()), "choose another -o folder")
        })?;
    }
    let progress = ProgressBar::new(files.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} clips  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Rayon's collect keeps the input order.
    let results: Vec<ClipOutcome> = files
        .par_iter()
        .map(|file| {
            let outcome = retarget_one(file, &args, &robot, &map, preset.as_ref(), format, single);
            progress.set_message(file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
            progress.inc(1);
            (file.clone(), outcome)
        })
        .collect();
    progress.finish_and_clear();
    let failed = results.iter().filter(|(_, r)| r.is_err()).count();
    if args.json {
        let reports: Vec<serde_json::Value> = results
            .iter()
            .map(|(file, r)| match r {
                Ok((out, report)) => serde_json::json!({ "input": file, "output": out, "report": report }),
                Err(f) => serde_json::json!({ "input": file, "error": f.message, "hint": f.hint }),
            })
            .collect();
        let text = serde_json::to_string_pretty(&reports).map_err(|e| Failure::new(e.to_string(), ""))?;
        println!("{text}");
    } else {
        println!(
            "{:<36} {:<13} {:>6} {:>8} {:>9} {:>9} {:>9} {:>8}",
            "clip", "preset", "frames", "err m", "max err", "margin", "v/v_max", "slide"
        );
        for (file, r) in &results {
            let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            match r {
                Ok((_, q)) => println!(
                    "{name:<36} {:<13} {:>6} {:>8.3} {:>9.3} {:>9.3} {:>9.2} {:>8.3}",
                    q.preset,
                    q.frames,
                    q.keypoint_error_mean_m,
                    q.keypoint_error_max_m,
                    q.joints.joint_limit_margin_rad,
                    q.joints.max_speed_to_limit,
                    q.foot_slide_median_m_per_sec
                ),
                Err(f) => println!("{name:<36} failed: {}", f.message),
            }
        }
    }
    if failed > 0 {
        return Err(Failure::new(
            format!("{failed} of {} clips failed", results.len()),
            "see the failures above; the other clips were written",
        ));
    }
    Ok(())
}

fn retarget_one(
    file: &Path,
    args: &RetargetArgs<'_>,
    robot: &Robot,
    map: &RetargetMap,
    preset: Option<&SkeletonPreset>,
    format: OutputFormat,
    single: bool,
) -> Result<(PathBuf, QualityReport), Failure> {
    let input = input::read(file, args.read)?;
    let AnyMotion::Human(human) = &input.loaded.motion else {
        return Err(Failure::new(
            format!("{} already holds robot motion", file.display()),
            "use `understudy convert` for robot motion",
        ));
    };
    let detected;
    let preset = match preset {
        Some(p) => p,
        None => {
            detected = detect_preset(human.skeleton())
                .map_err(|e| Failure::new(format!("{}: {e}", file.display()), e.hint()))?;
            &detected
        }
    };
    let result =
        retarget(robot, map, preset, human).map_err(|e| Failure::new(format!("{}: {e}", file.display()), e.hint()))?;
    let output = if single {
        args.output.to_path_buf()
    } else {
        let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "clip".into());
        args.output.join(format!("{stem}.{}", convert::extension_of(format)))
    };
    if format == OutputFormat::Npz {
        convert::write_mjlab_npz(&output, &result.motion, robot)?;
    } else {
        convert::write_robot(&output, format, &result.motion, robot)?;
    }
    Ok((output, result.report))
}
