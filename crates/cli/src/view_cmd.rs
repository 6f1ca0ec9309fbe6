//! `understudy view FILE… [-o OUT.rrd] [--spacing M] [--open]`: a rerun recording of any motion
//! files — human skeletons, robot motions, policy rollouts — side by side on one timeline.
//! Built with the `view` feature (the rerun SDK is a large dependency the other commands do not
//! need); without it the command says how to get it.

use std::path::{Path, PathBuf};

use crate::ReadArgs;
use crate::failure::{Failure, Outcome};

pub struct ViewArgs<'a> {
    pub files: &'a [PathBuf],
    pub output: Option<&'a Path>,
    /// Metres between neighbouring motions along y (0: all in the same place).
    #[cfg_attr(not(feature = "view"), allow(dead_code))]
    pub spacing: f64,
    pub open: bool,
    #[cfg_attr(not(feature = "view"), allow(dead_code))]
    pub read: &'a ReadArgs,
}

/// Where a recording of `files` goes without `-o`: next to the first, as `.rrd`.
fn default_output(files: &[PathBuf]) -> PathBuf {
    files.first().map_or_else(|| PathBuf::from("recording.rrd"), |f| f.with_extension("rrd"))
}

pub fn run(args: ViewArgs<'_>) -> Outcome {
    if args.files.is_empty() {
        return Err(Failure::new("no motion files given", "e.g. `understudy view walk.bvh walk.npz`"));
    }
    let output = args.output.map_or_else(|| default_output(args.files), Path::to_path_buf);
    let written = record(&args, &output)?;
    println!("wrote {} — open it with `rerun {}`", written.display(), written.display());
    if args.open {
        std::process::Command::new("rerun").arg(&written).spawn().map_err(|e| {
            Failure::new(
                format!("cannot start the rerun viewer: {e}"),
                "install it with `pip install rerun-sdk==0.36.3`, or open the file on a machine that has it",
            )
        })?;
    }
    Ok(())
}

#[cfg(feature = "view")]
fn record(args: &ViewArgs<'_>, output: &Path) -> Result<PathBuf, Failure> {
    use understudy_formats::any::AnyMotion;
    use understudy_motion::Vec3;
    use understudy_view::{Recording, palette};

    let mut recording = Recording::create(output, "understudy")?;
    let mut robots = 0;
    for (k, file) in args.files.iter().enumerate() {
        let input = crate::input::read(file, args.read)?;
        let name = file.file_stem().map_or_else(|| format!("motion{k}"), |s| s.to_string_lossy().into_owned());
        let offset = Vec3::new(0.0, -(k as f64) * args.spacing, 0.0);
        match (input.loaded.motion, input.robot) {
            (AnyMotion::Human(human), _) => recording.human(&name, &human, offset, palette::HUMAN)?,
            (AnyMotion::Robot(motion), Some(robot)) => {
                let color = if robots == 0 { palette::REFERENCE } else { palette::POLICY };
                robots += 1;
                recording.robot(&name, &robot, &motion, offset, color)?;
            }
            (AnyMotion::Robot(_), None) => {
                return Err(Failure::new(format!("{}: robot motion without a robot", file.display()), "pass --robot"));
            }
        }
    }
    Ok(recording.finish()?)
}

#[cfg(not(feature = "view"))]
fn record(_args: &ViewArgs<'_>, output: &Path) -> Result<PathBuf, Failure> {
    require_feature(output).map(|()| output.to_owned())
}

/// Starts a recording with `reference` (grey) and, when there is one, the `policy` executing it
/// (orange) in the same place; add to it, then finish it.
#[cfg(feature = "view")]
pub fn record_reference_and_policy(
    output: &Path,
    application: &'static str,
    robot: &understudy_robot::Robot,
    reference: &understudy_motion::RobotMotion,
    policy: Option<&understudy_motion::RobotMotion>,
) -> Result<understudy_view::Recording, Failure> {
    use understudy_motion::Vec3;
    use understudy_view::{Recording, palette};
    let mut recording = Recording::create(output, application)?;
    recording.robot("reference", robot, reference, Vec3::zeros(), palette::REFERENCE)?;
    if let Some(policy) = policy {
        recording.robot("policy", robot, policy, Vec3::zeros(), palette::POLICY)?;
    }
    Ok(recording)
}

/// Fails, before any work, where `output` is a recording this build cannot write.
pub fn require_feature(output: &Path) -> Outcome {
    if cfg!(feature = "view") {
        return Ok(());
    }
    Err(Failure::new(
        format!("cannot write {}: this understudy was built without rerun recordings", output.display()),
        "build it with them: `cargo install --path crates/cli --features view` (or `cargo run --release -p understudy-cli --features view -- view …`)",
    ))
}
