//! One entry point for every format: detect a file's format, read it into a human or robot motion.

use std::path::Path;
use std::sync::Arc;

use understudy_motion::{BodyKinematics, Fps, HumanMotion, RobotMotion};

use crate::bvh::{BvhOptions, read_bvh};
use crate::mjlab_npz::{ExpectedOrder, read_mjlab_npz};
use crate::native::{NATIVE_EXTENSION, NativeMotion, read_native};
use crate::npz::NpzIn;
use crate::smpl::{BodyModel, read_amass, read_gvhmr};
use crate::{FormatError, Result, gmr_pickle, robot_csv};

/// A motion file format understudy reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Bvh,
    MjlabNpz,
    RobotCsv,
    GmrPickle,
    AmassNpz,
    GvhmrNpz,
    Native,
    /// Keyframes in TOML that the project authors (`examples/*.toml`); sampled by the CLI, which
    /// knows the robot and the authored skeleton.
    Keyframes,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Self::Bvh => "bvh",
            Self::MjlabNpz => "mjlab-npz",
            Self::RobotCsv => "unitree-csv",
            Self::GmrPickle => "gmr-pkl",
            Self::AmassNpz => "amass-npz",
            Self::GvhmrNpz => "gvhmr-npz",
            Self::Native => "native",
            Self::Keyframes => "keyframes",
        }
    }

    /// Whether the format holds robot (rather than human) motion.
    pub fn is_robot(self) -> bool {
        matches!(self, Self::MjlabNpz | Self::RobotCsv | Self::GmrPickle)
    }
}

/// Decides a file's format from its extension and, for `.npz`, the arrays it holds.
pub fn detect(path: &Path) -> Result<Format> {
    if path.is_dir() {
        return Err(FormatError::new(path, None, "a folder, not a motion file", "name one motion file inside it"));
    }
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    match extension.as_str() {
        "bvh" => Ok(Format::Bvh),
        "csv" => Ok(Format::RobotCsv),
        "pkl" | "pickle" => Ok(Format::GmrPickle),
        e if e == NATIVE_EXTENSION => Ok(Format::Native),
        "toml" => Ok(Format::Keyframes),
        "npz" => {
            let npz = NpzIn::open(path)?;
            if npz.has("body_pos_w") {
                Ok(Format::MjlabNpz)
            } else if npz.has("world_global_orient") {
                Ok(Format::GvhmrNpz)
            } else if npz.has("trans") && (npz.has("poses") || npz.has("pose_body")) {
                Ok(Format::AmassNpz)
            } else if npz.has("understudy_format") {
                Ok(Format::Native)
            } else {
                Err(FormatError::new(
                    path,
                    None,
                    format!("an npz with arrays {} is no motion format understudy knows", npz.names().join(", ")),
                    "known npz layouts: mjlab/BeyondMimic (body_pos_w), AMASS (poses, trans), GVHMR (world_global_orient)",
                ))
            }
        }
        _ => Err(FormatError::new(
            path,
            None,
            if extension.is_empty() {
                "no extension to tell its format by".to_owned()
            } else {
                format!("unknown extension `.{extension}`")
            },
            "known: .bvh, .csv (Unitree), .npz (mjlab, AMASS, GVHMR), .pkl (GMR), .umotion (native), .toml (authored keyframes)",
        )),
    }
}

/// What reading needs to know beyond the file.
#[derive(Debug, Clone, Copy)]
pub struct ReadContext<'a> {
    /// The robot's joint and body order (robot formats are checked against it).
    pub joints: &'a [String],
    pub bodies: &'a [String],
    /// Frame rate of formats that do not store one (CSV).
    pub csv_fps: Fps,
    pub bvh: BvhOptions,
    /// The user's SMPL-X body-model file, for AMASS and GVHMR.
    pub body_model: Option<&'a Path>,
}

#[derive(Debug, Clone)]
pub enum AnyMotion {
    Human(HumanMotion),
    Robot(RobotMotion),
}

impl AnyMotion {
    pub fn frames(&self) -> usize {
        match self {
            Self::Human(m) => m.frames(),
            Self::Robot(m) => m.frames(),
        }
    }

    pub fn fps(&self) -> Fps {
        match self {
            Self::Human(m) => m.fps(),
            Self::Robot(m) => m.fps(),
        }
    }

    pub fn duration_secs(&self) -> f64 {
        match self {
            Self::Human(m) => m.duration_secs(),
            Self::Robot(m) => m.duration_secs(),
        }
    }
}

/// A motion read from a file, with what the reader noticed.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub format: Format,
    pub motion: AnyMotion,
    /// Body kinematics stored in the file (mjlab npz).
    pub kinematics: Option<BodyKinematics>,
    /// The robot named in the file (native).
    pub robot: Option<String>,
    /// Whether stored body/joint names were checked against the robot (mjlab npz).
    pub names_checked: bool,
    pub warnings: Vec<String>,
}

pub fn read_any(path: &Path, format: Format, context: &ReadContext<'_>) -> Result<Loaded> {
    let joint_names: Arc<[String]> = context.joints.into();
    let plain =
        |motion| Loaded { format, motion, kinematics: None, robot: None, names_checked: false, warnings: Vec::new() };
    match format {
        Format::Bvh => {
            let clip = read_bvh(path, context.bvh)?;
            Ok(Loaded { warnings: clip.warnings, ..plain(AnyMotion::Human(clip.motion)) })
        }
        Format::RobotCsv => {
            let motion = robot_csv::read_robot_csv(path, joint_names, context.csv_fps)?;
            Ok(plain(AnyMotion::Robot(motion)))
        }
        Format::Keyframes => Err(FormatError::new(
            path,
            None,
            "keyframe TOML is sampled by the understudy command line, not read as a motion file",
            "pass it to `understudy convert`, `retarget` or `pipeline`",
        )),
        Format::GmrPickle => Ok(plain(AnyMotion::Robot(gmr_pickle::read_gmr_pickle(path, joint_names)?))),
        Format::MjlabNpz => {
            let read = read_mjlab_npz(path, ExpectedOrder { joints: context.joints, bodies: context.bodies })?;
            let mut warnings = Vec::new();
            if !read.names_checked {
                warnings.push("the file stores no body or joint names; only their counts could be checked".to_owned());
            }
            Ok(Loaded {
                kinematics: Some(read.kinematics),
                names_checked: read.names_checked,
                warnings,
                ..plain(AnyMotion::Robot(read.motion))
            })
        }
        Format::Native => match read_native(path)? {
            NativeMotion::Human(motion) => Ok(plain(AnyMotion::Human(motion))),
            NativeMotion::Robot { robot, motion } => {
                Ok(Loaded { robot: Some(robot), ..plain(AnyMotion::Robot(motion)) })
            }
        },
        Format::AmassNpz | Format::GvhmrNpz => {
            let model_path = context.body_model.ok_or_else(|| {
                FormatError::new(
                    path,
                    None,
                    "SMPL poses need a body model to become joint positions",
                    "pass your SMPL-X model file with --body-model (SMPLX_NEUTRAL.npz, licensed from smpl-x.is.tue.mpg.de; understudy never ships it)",
                )
            })?;
            let model = BodyModel::load(model_path)?;
            let motion = if format == Format::AmassNpz { read_amass(path, &model)? } else { read_gvhmr(path, &model)? };
            Ok(plain(AnyMotion::Human(motion)))
        }
    }
}
