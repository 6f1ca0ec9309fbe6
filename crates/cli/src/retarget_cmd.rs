//! `understudy retarget`: human motion files → robot motion, one file or many in parallel.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use understudy_formats::any::AnyMotion;
use understudy_motion::{Quat, RobotMotion, Vec3};
use understudy_retarget::{QualityReport, RetargetMap, SkeletonPreset, detect_preset, retarget};
use understudy_robot::{Kinematics, Robot};
use understudy_stitch::{Clip, StitchOptions, stitch};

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
    pub blend_in: bool,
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
    let format =
        if single { convert::output_format(args.to, args.output)? } else { args.to.unwrap_or(OutputFormat::Npz) };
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
                    q.feet.foot_slide_median_m_per_sec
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
    let motion = if args.blend_in {
        let blend = blend_in(robot, &result.motion)
            .map_err(|e| Failure::new(format!("{}: blend-in: {e}", file.display()), "retarget without --blend-in"))?;
        if blend.touching_frames > 0 {
            eprintln!(
                "warning: {}: {} of the {} blend-in frames touch the robot itself (up to {:.0} mm): the blend \
                 is a joint-space transition, not separated like the clip; a lying or crouched start blends poorly",
                file.display(),
                blend.touching_frames,
                blend.frames,
                1000.0 * blend.deepest_touch_m
            );
        }
        blend.motion
    } else {
        result.motion
    };
    let output = if single {
        args.output.to_path_buf()
    } else {
        let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "clip".into());
        args.output.join(format!("{stem}.{}", convert::extension_of(format)))
    };
    if format == OutputFormat::Npz {
        convert::write_mjlab_npz(&output, &motion, robot)?;
    } else {
        convert::write_robot(&output, format, &motion, robot)?;
    }
    Ok((output, result.report))
}

/// A clip with a blend-in from standing, and how many of the blend's frames touch the robot itself.
pub struct BlendIn {
    pub motion: RobotMotion,
    /// Frames before the clip's first.
    pub frames: usize,
    pub touching_frames: usize,
    pub deepest_touch_m: f64,
}

/// `motion` preceded by the robot's default standing pose and a transition into its first frame
/// (`understudy stitch`'s, within half the velocity limits); a blend frame whose lowest collision
/// point is below the floor is lifted by that much.
pub fn blend_in(robot: &Robot, motion: &RobotMotion) -> Result<BlendIn, understudy_stitch::StitchError> {
    let first = motion.root_quat()[0] * Vec3::x();
    let facing = Quat::from_axis_angle(&Vec3::z_axis(), first.y.atan2(first.x));
    let start = motion.root_pos()[0];
    let standing_height = robot.default_root_pos().z;
    let standing = RobotMotion::new(
        motion.fps(),
        motion.joint_names().clone(),
        vec![Vec3::new(start.x, start.y, standing_height)],
        vec![facing],
        robot.default_joint_pos(),
    )?;
    let clips =
        [Clip { name: "standing".into(), motion: standing }, Clip { name: "clip".into(), motion: motion.clone() }];
    let (sequence, _) = stitch(robot, &clips, &StitchOptions::default())?;
    let blended = &sequence.motion;
    let clip_start = sequence.clips().nth(1).map_or(0, |s| s.start_frame);
    let mut root_pos = blended.root_pos().to_vec();
    let mut kin = Kinematics::new(robot);
    let (mut touching_frames, mut deepest_touch_m) = (0, 0.0_f64);
    for (t, root) in root_pos.iter_mut().enumerate().take(clip_start) {
        kin.set_configuration(root, &blended.root_quat()[t], blended.joint_pos_at(t));
        kin.forward();
        root.z -= kin.lowest_collision_point().min(0.0);
        let touches = kin.self_collisions();
        if !touches.is_empty() {
            touching_frames += 1;
            deepest_touch_m = touches.iter().map(|(_, _, depth)| *depth).fold(deepest_touch_m, f64::max);
        }
    }
    let motion = RobotMotion::new(
        blended.fps(),
        blended.joint_names().clone(),
        root_pos,
        blended.root_quat().to_vec(),
        blended.joint_pos().to_vec(),
    )?;
    Ok(BlendIn { motion, frames: clip_start, touching_frames, deepest_touch_m })
}
