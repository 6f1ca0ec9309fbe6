//! `understudy stitch`: robot clips → one continuous sequence, with a seam report.

use std::path::{Path, PathBuf};

use understudy_formats::any::AnyMotion;
use understudy_motion::Fps;
use understudy_retarget::FootSlide;
use understudy_robot::Robot;
use understudy_stitch::{
    Clip, MotionSequence, SeamReport, SegmentKind, StitchOptions, TransitionLength, mirror, stitch, trim,
};

use crate::failure::{Failure, Outcome};
use crate::{OutputFormat, ReadArgs, convert, input};

pub struct StitchArgs<'a> {
    pub inputs: &'a [PathBuf],
    pub output: &'a Path,
    pub to: Option<OutputFormat>,
    pub transition_secs: &'a str,
    pub from: &'a [f64],
    pub until: &'a [f64],
    pub mirror: &'a [usize],
    pub fps: Option<f64>,
    /// Smooth the whole sequence by a zero-phase Gaussian of this σ (seconds) before writing it.
    pub smooth_secs: Option<f64>,
    pub json: bool,
    pub read: &'a ReadArgs,
}

/// What a stitch wrote: the sequence, its seams, and the sidecar's path and text.
pub struct Stitched {
    pub sequence: MotionSequence,
    pub seams: Vec<SeamReport>,
    /// Each foot slide over the floor that a transition holds.
    pub slides: Vec<TransitionSlide>,
    pub sidecar: PathBuf,
    pub sidecar_json: String,
}

/// Stitches the clips and writes the sequence and its `.segments.json`.
pub fn stitch_files(args: &StitchArgs<'_>) -> Result<Stitched, Failure> {
    if args.inputs.len() < 2 {
        return Err(Failure::new("stitch needs at least two clips", "pass the clips in the order they should play"));
    }
    let transition = match args.transition_secs {
        "auto" => TransitionLength::Auto,
        text => TransitionLength::Secs(text.parse::<f64>().ok().filter(|x| *x >= 0.0).ok_or_else(|| {
            Failure::new(format!("--transition-secs `{text}` is not a duration"), "use `auto` or seconds, e.g. 0.5")
        })?),
    };
    convert::check_smooth_secs(args.smooth_secs)?;
    for list in [args.from, args.until] {
        if !list.is_empty() && list.len() != args.inputs.len() {
            return Err(Failure::new(
                format!("{} trim values for {} clips", list.len(), args.inputs.len()),
                "give --from and --to once per clip, in clip order (use 0 and a large value to keep a clip whole)",
            ));
        }
    }
    if let Some(n) = args.mirror.iter().find(|&&n| n == 0 || n > args.inputs.len()) {
        return Err(Failure::new(
            format!("--mirror {n} names no clip: there are {}", args.inputs.len()),
            format!("clips count from 1 in the order given, so 1 to {}", args.inputs.len()),
        ));
    }
    let mut clips = Vec::with_capacity(args.inputs.len());
    let mut robot = None;
    for (i, path) in args.inputs.iter().enumerate() {
        let read = input::read(path, args.read)?;
        let AnyMotion::Robot(motion) = read.loaded.motion else {
            return Err(Failure::new(
                format!("{} holds human motion", path.display()),
                "retarget it first: `understudy retarget`",
            ));
        };
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| format!("clip{i}"));
        let mut motion = motion;
        if !args.from.is_empty() {
            let until = args.until.get(i).copied().unwrap_or(f64::INFINITY).min(motion.duration_secs());
            motion = trim(&name, &motion, args.from[i], until)
                .map_err(|e| Failure::new(e.to_string(), "trim times are seconds from the clip's start"))?;
        } else if !args.until.is_empty() {
            motion = trim(&name, &motion, 0.0, args.until[i].min(motion.duration_secs()))
                .map_err(|e| Failure::new(e.to_string(), "trim times are seconds from the clip's start"))?;
        }
        if let Some(robot) = &read.robot
            && args.mirror.contains(&(i + 1))
        {
            motion = mirror(robot, &motion)
                .map_err(|e| Failure::new(e.to_string(), "add a [mirror] table to the robot TOML"))?;
        }
        robot = robot.or(read.robot);
        clips.push(Clip { name, motion });
    }
    let robot = robot.ok_or_else(|| Failure::new("no robot", "pass --robot"))?;
    let fps = args.fps.map(Fps::new).transpose().map_err(|e| Failure::new(e.to_string(), "--fps must be positive"))?;
    let options = StitchOptions { transition, fps, ..StitchOptions::default() };
    let (mut sequence, seams) =
        stitch(&robot, &clips, &options).map_err(|e| Failure::new(e.to_string(), "check the clips"))?;
    if let Some(secs) = args.smooth_secs {
        sequence.motion = sequence.motion.smoothed(secs);
    }
    let format = args.to.or_else(|| convert::format_from_extension(args.output)).unwrap_or(OutputFormat::Npz);
    convert::write_robot(args.output, format, &sequence.motion, &robot)?;
    let sidecar = args.output.with_extension("segments.json");
    // The sidecar sits beside its sequence, so it names the file, not the path it was written by.
    let slides = transition_slides(&robot, &sequence);
    let report = serde_json::json!({ "output": args.output.file_name().map(|n| n.to_string_lossy()), "fps": sequence.motion.fps().get(), "frames": sequence.motion.frames(), "segments": sequence.segments, "seams": seams, "foot_slides": slides });
    let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::new(e.to_string(), ""))?;
    understudy_formats::atomic::write_atomically(&sidecar, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(Stitched { sequence, seams, slides, sidecar, sidecar_json: text })
}

/// A foot slide over the floor and the transition that holds it.
#[derive(serde::Serialize)]
pub struct TransitionSlide {
    pub transition: String,
    #[serde(flatten)]
    pub slide: FootSlide,
}

/// The sequence's foot slides over the floor (`understudy inspect`'s measure) that overlap a
/// transition: the clips stood differently where they meet, and the transition, a move in joint
/// space, drags the feet from one stance to the other.
fn transition_slides(robot: &Robot, sequence: &MotionSequence) -> Vec<TransitionSlide> {
    let Ok(map) = understudy_retarget::RetargetMap::resolve(robot.name(), robot) else {
        return Vec::new();
    };
    understudy_retarget::foot_slides(robot, &map, &sequence.motion)
        .into_iter()
        .filter_map(|slide| {
            let transition = sequence.segments.iter().find(|s| {
                s.kind == SegmentKind::Transition && s.start_frame <= slide.to_frame && slide.from_frame < s.end_frame
            })?;
            Some(TransitionSlide { transition: transition.name.clone(), slide })
        })
        .collect()
}

pub fn run(args: StitchArgs<'_>) -> Outcome {
    let Stitched { sequence, seams, slides, sidecar, sidecar_json } = stitch_files(&args)?;
    let fps = sequence.motion.fps().get();
    for TransitionSlide { transition, slide } in &slides {
        eprintln!("warning: the transition {transition}: {}", crate::inspect::slide_line(slide, fps));
    }
    if !slides.is_empty() {
        eprintln!(
            "hint: the clips stand differently where they meet, and a policy keeps the foot where it is; trim them \
             (--from/--to) to end and begin in similar stances, or put a clip that steps between them"
        );
    }
    if args.json {
        println!("{sidecar_json}");
        return Ok(());
    }
    println!(
        "wrote {} ({} frames at {} fps) and {}",
        args.output.display(),
        sequence.motion.frames(),
        sequence.motion.fps(),
        sidecar.display()
    );
    println!(
        "  {:<28} {:>8} {:>9} {:>9} {:>10} {:>8} {:>9}  {:<18}  self-collision",
        "seam", "secs", "gap m", "heading°", "v/v_max", "acc", "clips acc", "limits"
    );
    for seam in &seams {
        println!(
            "  {:<28} {:>8.2} {:>9.1e} {:>9.1e} {:>10.2} {:>8.1} {:>9.1}  {:<18}  {}",
            format!("{} → {}", seam.from, seam.to),
            seam.transition_secs,
            seam.root_position_gap_m,
            seam.heading_gap_deg,
            seam.max_speed_to_limit,
            seam.max_joint_acc_rad_per_sec2,
            seam.clip_ends_joint_acc_rad_per_sec2,
            seam.limits_summary(),
            seam.self_collision_summary()
        );
    }
    Ok(())
}
