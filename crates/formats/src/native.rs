//! understudy's native motion format (`.umotion`): an npz of float64 arrays that round-trips every
//! value of a [`HumanMotion`] or [`RobotMotion`] exactly, and that numpy opens as it is.
//!
//! Keys: `understudy_format` (`human-motion` or `robot-motion`), `version`, `fps`; robot:
//! `robot`, `joint_names`, `root_pos` (T,3), `root_quat_wxyz` (T,4), `joint_pos` (T,J); human:
//! `joint_names`, `parents` (J, −1 for roots), `rest_offsets` (J,3), `end_sites` (J), `positions`
//! (T,J,3), `orientations_wxyz` (T,J,4), optional `confidence` (T,J).

use std::path::Path;
use std::sync::Arc;

use understudy_motion::{Fps, HumanMotion, Quat, RobotMotion, Skeleton, SkeletonJoint, Vec3};

use crate::npz::{NpzIn, NpzOut};
use crate::{FormatError, Location, Result, quat};

pub const NATIVE_EXTENSION: &str = "umotion";
const VERSION: i64 = 1;

/// What a native file holds.
#[derive(Debug, Clone, PartialEq)]
pub enum NativeMotion {
    Human(HumanMotion),
    Robot { robot: String, motion: RobotMotion },
}

pub fn write_native_robot(path: &Path, robot: &str, motion: &RobotMotion) -> Result<()> {
    let frames = motion.frames();
    let mut out = NpzOut::new(path);
    out.strings("understudy_format", &["robot-motion".to_owned()])
        .i64("version", &[1], vec![VERSION])
        .f64("fps", &[1], vec![motion.fps().get()])
        .strings("robot", &[robot.to_owned()])
        .strings("joint_names", motion.joint_names())
        .f64("root_pos", &[frames, 3], motion.root_pos().iter().flat_map(|p| [p.x, p.y, p.z]).collect())
        .f64("root_quat_wxyz", &[frames, 4], motion.root_quat().iter().flat_map(quat::to_wxyz).collect())
        .f64("joint_pos", &[frames, motion.joint_count()], motion.joint_pos().to_vec());
    out.finish()
}

pub fn write_native_human(path: &Path, motion: &HumanMotion) -> Result<()> {
    let frames = motion.frames();
    let skeleton = motion.skeleton();
    let joints = skeleton.len();
    let names: Vec<String> = skeleton.names().map(str::to_owned).collect();
    let mut out = NpzOut::new(path);
    out.strings("understudy_format", &["human-motion".to_owned()])
        .i64("version", &[1], vec![VERSION])
        .f64("fps", &[1], vec![motion.fps().get()])
        .strings("joint_names", &names)
        .i64("parents", &[joints], skeleton.joints().iter().map(|j| j.parent.map_or(-1, |p| p as i64)).collect())
        .f64(
            "rest_offsets",
            &[joints, 3],
            skeleton.joints().iter().flat_map(|j| [j.rest_offset.x, j.rest_offset.y, j.rest_offset.z]).collect(),
        )
        .i64("end_sites", &[joints], skeleton.joints().iter().map(|j| i64::from(j.is_end_site)).collect())
        .f64("positions", &[frames, joints, 3], motion.positions().iter().flat_map(|p| [p.x, p.y, p.z]).collect())
        .f64("orientations_wxyz", &[frames, joints, 4], motion.orientations().iter().flat_map(quat::to_wxyz).collect());
    if let Some(confidence) = motion.confidence() {
        out.f64("confidence", &[frames, joints], confidence.iter().map(|&c| f64::from(c)).collect());
    }
    out.finish()
}

pub fn read_native(path: &Path) -> Result<NativeMotion> {
    let mut npz = NpzIn::open(path)?;
    let kind = npz.strings_opt("understudy_format")?.and_then(|k| k.into_iter().next()).ok_or_else(|| {
        FormatError::new(
            path,
            Some(Location::Key("understudy_format".into())),
            "not an understudy motion file",
            "native files are written by `understudy convert --to native`",
        )
    })?;
    let version = npz.numeric("version")?.data.first().copied().unwrap_or(0.0) as i64;
    if version > VERSION {
        return Err(FormatError::new(
            path,
            Some(Location::Key("version".into())),
            format!("format version {version}, this understudy reads up to {VERSION}"),
            "upgrade understudy",
        ));
    }
    let fps_value = npz.numeric("fps")?.data.first().copied().unwrap_or(0.0);
    let fps = Fps::new(fps_value).map_err(|e| {
        FormatError::new(path, Some(Location::Key("fps".into())), e.to_string(), "fps must be positive")
    })?;
    let names: Vec<String> = npz.strings_opt("joint_names")?.unwrap_or_default();
    let invalid =
        |e: understudy_motion::MotionError| FormatError::new(path, None, e.to_string(), "the file's arrays disagree");
    match kind.as_str() {
        "robot-motion" => {
            let robot = npz.strings_opt("robot")?.and_then(|r| r.into_iter().next()).unwrap_or_default();
            let root_pos = npz.shaped("root_pos", &[None, Some(3)])?;
            let frames = root_pos.shape[0];
            let root_quat = npz.shaped("root_quat_wxyz", &[Some(frames), Some(4)])?;
            let joint_pos = npz.shaped("joint_pos", &[Some(frames), Some(names.len())])?;
            let motion = RobotMotion::new(
                fps,
                Arc::from(names),
                vec3s(&root_pos.data),
                quats(path, &root_quat.data, 1)?,
                joint_pos.data,
            )
            .map_err(invalid)?;
            Ok(NativeMotion::Robot { robot, motion })
        }
        "human-motion" => {
            let joints = names.len();
            let parents = npz.shaped("parents", &[Some(joints)])?;
            let rest = npz.shaped("rest_offsets", &[Some(joints), Some(3)])?;
            let end_sites = npz.shaped("end_sites", &[Some(joints)])?;
            let positions = npz.shaped("positions", &[None, Some(joints), Some(3)])?;
            let frames = positions.shape[0];
            let orientations = npz.shaped("orientations_wxyz", &[Some(frames), Some(joints), Some(4)])?;
            let confidence = npz.numeric_opt("confidence")?.map(|c| c.data.into_iter().map(|x| x as f32).collect());
            let rest = vec3s(&rest.data);
            let skeleton = Skeleton::new(
                names
                    .into_iter()
                    .enumerate()
                    .map(|(j, name)| SkeletonJoint {
                        name,
                        parent: usize::try_from(parents.data[j] as i64).ok(),
                        rest_offset: rest[j],
                        is_end_site: end_sites.data[j] != 0.0,
                    })
                    .collect(),
            )
            .map_err(invalid)?;
            let motion = HumanMotion::new(
                skeleton,
                fps,
                vec3s(&positions.data),
                quats(path, &orientations.data, joints)?,
                confidence,
            )
            .map_err(invalid)?;
            Ok(NativeMotion::Human(motion))
        }
        other => Err(FormatError::new(
            path,
            Some(Location::Key("understudy_format".into())),
            format!("unknown content `{other}`"),
            "expected human-motion or robot-motion",
        )),
    }
}

fn vec3s(data: &[f64]) -> Vec<Vec3> {
    data.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
}

fn quats(path: &Path, data: &[f64], per_frame: usize) -> Result<Vec<Quat>> {
    data.chunks_exact(4)
        .enumerate()
        .map(|(i, c)| {
            quat::from_wxyz([c[0], c[1], c[2], c[3]]).ok_or_else(|| {
                FormatError::new(
                    path,
                    Some(Location::Frame(i / per_frame.max(1))),
                    "zero quaternion",
                    "quaternions must have non-zero norm",
                )
            })
        })
        .collect()
}
