use std::path::Path;

use understudy_formats::any::AnyMotion;
use understudy_formats::{bvh, gmr_pickle, mjlab_npz, native, robot_csv};
use understudy_motion::{Fps, MotionError};
use understudy_robot::{Kinematics, Robot};

use crate::failure::{Failure, Outcome};
use crate::{OutputFormat, ReadArgs, input};

/// The tracking trainers (BeyondMimic, mjlab) read motion at 50 fps.
pub const MJLAB_FPS: f64 = 50.0;

/// `--to` if given, else the format `output`'s extension names.
pub fn output_format(to: Option<OutputFormat>, output: &Path) -> Result<OutputFormat, Failure> {
    to.or_else(|| format_from_extension(output)).ok_or_else(|| {
        Failure::new(
            format!("cannot tell the output format of {}", output.display()),
            "use an extension (.npz, .csv, .pkl, .bvh, .umotion) or pass --to",
        )
    })
}

pub fn format_from_extension(path: &Path) -> Option<OutputFormat> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "npz" => Some(OutputFormat::Npz),
        "csv" => Some(OutputFormat::Csv),
        "pkl" | "pickle" => Some(OutputFormat::Pkl),
        "bvh" => Some(OutputFormat::Bvh),
        e if e == native::NATIVE_EXTENSION => Some(OutputFormat::Native),
        _ => None,
    }
}

/// The file extension of a format.
pub fn extension_of(format: OutputFormat) -> &'static str {
    match format {
        OutputFormat::Npz => "npz",
        OutputFormat::Csv => "csv",
        OutputFormat::Pkl => "pkl",
        OutputFormat::Native => native::NATIVE_EXTENSION,
        OutputFormat::Bvh => "bvh",
    }
}

/// `--smooth-secs` must be a standard deviation in seconds.
pub fn check_smooth_secs(smooth_secs: Option<f64>) -> Result<(), Failure> {
    match smooth_secs {
        Some(secs) if !(secs.is_finite() && secs >= 0.0) => Err(Failure::new(
            format!("--smooth-secs {secs} is not a duration"),
            "give the Gaussian's standard deviation in seconds, e.g. --smooth-secs 0.04",
        )),
        _ => Ok(()),
    }
}

/// `--from` / `--until`: the part of the input to keep (seconds; either end open).
#[derive(Debug, Clone, Copy, Default)]
pub struct Window {
    pub from: Option<f64>,
    pub until: Option<f64>,
}

impl Window {
    /// The window's ends in a clip of `duration_secs` (open ends at the clip's own); `None` for
    /// the whole clip. `RobotMotion::window` / `HumanMotion::window` check them.
    fn ends(self, duration_secs: f64) -> Option<(f64, f64)> {
        (self.from.is_some() || self.until.is_some())
            .then(|| (self.from.unwrap_or(0.0), self.until.unwrap_or(duration_secs)))
    }
}

/// A window the motion refused, named by the file.
fn window_failure(input: &Path, error: MotionError) -> Failure {
    match error {
        MotionError::BadWindow { from_secs, to_secs, duration_secs } => Failure::new(
            format!(
                "{}: --from {from_secs} --until {to_secs} is not a part of the clip, which lasts 0 … {duration_secs:.3} s",
                input.display()
            ),
            "give seconds into the clip with --from before --until (at least a frame apart), both within its duration",
        ),
        other => Failure::new(format!("{}: {other}", input.display()), "this is a bug in understudy"),
    }
}

pub fn run(
    input_path: &Path,
    output: &Path,
    to: Option<OutputFormat>,
    fps: Option<f64>,
    smooth_secs: Option<f64>,
    window: Window,
    args: &ReadArgs,
) -> Outcome {
    check_smooth_secs(smooth_secs)?;
    let format = output_format(to, output)?;
    let target_fps = match (fps, format) {
        (Some(f), _) => Some(f),
        (None, OutputFormat::Npz) => Some(MJLAB_FPS),
        (None, _) => None,
    };
    let target_fps = target_fps
        .map(|f| Fps::new(f).map_err(|e| Failure::new(e.to_string(), "--fps must be a positive number")))
        .transpose()?;
    let input = input::read(input_path, args)?;
    for warning in &input.loaded.warnings {
        eprintln!("warning: {warning}");
    }
    match (&input.loaded.motion, input.robot.as_ref()) {
        (AnyMotion::Robot(motion), Some(robot)) => {
            let mut motion = match target_fps {
                Some(f) if f != motion.fps() => motion.resample(f),
                _ => motion.clone(),
            };
            if let Some(secs) = smooth_secs {
                motion = motion.smoothed(secs);
            }
            let bounds = window.ends(motion.duration_secs());
            if let Some((from, until)) = bounds {
                motion = motion.window(from, until).map_err(|e| window_failure(input_path, e))?;
            }
            write_robot(output, format, &motion, robot)?;
            let smoothed = smooth_secs.map(|s| format!(", smoothed by a Gaussian of σ {s} s")).unwrap_or_default();
            let part = bounds.map(|(from, until)| format!(", {from} … {until} s of the input")).unwrap_or_default();
            println!(
                "wrote {} ({} frames at {} fps, {}{smoothed}{part})",
                output.display(),
                motion.frames(),
                motion.fps(),
                robot.name()
            );
            Ok(())
        }
        (AnyMotion::Human(_), _) if smooth_secs.is_some() => Err(Failure::new(
            format!("{} holds human motion; --smooth-secs smooths robot motion", input_path.display()),
            format!(
                "retarget it first (`understudy retarget {} -o robot.npz`), then smooth that",
                input_path.display()
            ),
        )),
        (AnyMotion::Human(motion), _) => {
            let mut motion = match target_fps {
                Some(f) if f != motion.fps() => motion.resample(f),
                _ => motion.clone(),
            };
            if let Some((from, until)) = window.ends(motion.duration_secs()) {
                motion = motion.window(from, until).map_err(|e| window_failure(input_path, e))?;
            }
            match format {
                OutputFormat::Bvh => bvh::write_bvh(output, &motion)?,
                OutputFormat::Native => native::write_native_human(output, &motion)?,
                _ => {
                    return Err(Failure::new(
                        format!("{} holds human motion; {:?} holds robot motion", input_path.display(), format),
                        "human motion becomes robot motion by retargeting; convert it to .bvh or .umotion here",
                    ));
                }
            }
            println!(
                "wrote {} ({} frames at {} fps, {} joints)",
                output.display(),
                motion.frames(),
                motion.fps(),
                motion.skeleton().len()
            );
            Ok(())
        }
        (AnyMotion::Robot(_), None) => Err(Failure::new("robot motion without a robot", "pass --robot")),
    }
}

/// `motion` at the trainers' rate ([`MJLAB_FPS`]), as an mjlab npz; returns what was written.
pub fn write_mjlab_npz(
    output: &Path,
    motion: &understudy_motion::RobotMotion,
    robot: &Robot,
) -> Result<understudy_motion::RobotMotion, Failure> {
    let fps = Fps::new(MJLAB_FPS).map_err(|e| Failure::new(e.to_string(), "this is a bug in understudy"))?;
    let motion = motion.resample(fps);
    write_robot(output, OutputFormat::Npz, &motion, robot)?;
    Ok(motion)
}

pub fn write_robot(
    output: &Path,
    format: OutputFormat,
    motion: &understudy_motion::RobotMotion,
    robot: &Robot,
) -> Outcome {
    match format {
        OutputFormat::Npz => {
            let kinematics = Kinematics::new(robot).derive(motion)?;
            mjlab_npz::write_mjlab_npz(output, motion, &kinematics)?;
        }
        OutputFormat::Csv => robot_csv::write_robot_csv(output, motion)?,
        OutputFormat::Pkl => gmr_pickle::write_gmr_pickle(output, motion)?,
        OutputFormat::Native => native::write_native_robot(output, robot.name(), motion)?,
        OutputFormat::Bvh => {
            return Err(Failure::new(
                "BVH holds human motion, not robot motion",
                "write robot motion as .npz, .csv, .pkl or .umotion",
            ));
        }
    }
    Ok(())
}
