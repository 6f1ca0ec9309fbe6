//! mjlab / BeyondMimic motion npz: the input of the tracking trainers.
//!
//! Layout (float32, Z-up world, `body_quat_w` **w x y z**): `fps` (1,) int64, `joint_pos` (T, J),
//! `joint_vel` (T, J), `body_pos_w` (T, B, 3), `body_quat_w` (T, B, 4), `body_lin_vel_w` (T, B, 3),
//! `body_ang_vel_w` (T, B, 3) for **all** B bodies in the engine's order. understudy also stores
//! `joint_names` and `body_names` (numpy `str` arrays; the trainers ignore extra keys), so a file
//! whose order does not match the robot — the classic Isaac breadth-first vs MuJoCo depth-first
//! mix-up — is refused on reading instead of silently failing to train.

use std::path::Path;
use std::sync::Arc;

use understudy_motion::{BodyKinematics, Fps, Quat, RobotMotion, Vec3};

use crate::npz::{NpzIn, NpzOut};
use crate::{FormatError, Location, Result, quat};

/// The joint and body order a file must have (the robot's).
#[derive(Debug, Clone, Copy)]
pub struct ExpectedOrder<'a> {
    pub joints: &'a [String],
    pub bodies: &'a [String],
}

/// A motion read from an mjlab npz, with the body kinematics stored in it.
#[derive(Debug, Clone)]
pub struct MjlabMotion {
    pub motion: RobotMotion,
    pub kinematics: BodyKinematics,
    /// Whether the file carried `joint_names`/`body_names` (files from other tools do not; then
    /// only the counts could be checked).
    pub names_checked: bool,
}

pub fn write_mjlab_npz(path: &Path, motion: &RobotMotion, kinematics: &BodyKinematics) -> Result<()> {
    let frames = motion.frames();
    let joints = motion.joint_count();
    let bodies = kinematics.body_count();
    if kinematics.frames() != frames {
        return Err(FormatError::new(
            path,
            None,
            format!("kinematics has {} frames, motion {frames}", kinematics.frames()),
            "derive the kinematics from this motion",
        ));
    }
    let fps = motion.fps().get();
    let mut out = NpzOut::new(path);
    if fps.fract() == 0.0 {
        out.i64("fps", &[1], vec![fps as i64]);
    } else {
        out.f64("fps", &[1], vec![fps]);
    }
    let f32s = |values: &[f64]| values.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let vectors =
        |values: &[Vec3]| values.iter().flat_map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect::<Vec<f32>>();
    out.f32("joint_pos", &[frames, joints], f32s(motion.joint_pos()))
        .f32("joint_vel", &[frames, joints], f32s(&kinematics.joint_vel))
        .f32("body_pos_w", &[frames, bodies, 3], vectors(&kinematics.body_pos))
        .f32(
            "body_quat_w",
            &[frames, bodies, 4],
            kinematics.body_quat.iter().flat_map(|q| quat::to_wxyz(q).map(|x| x as f32)).collect(),
        )
        .f32("body_lin_vel_w", &[frames, bodies, 3], vectors(&kinematics.body_lin_vel))
        .f32("body_ang_vel_w", &[frames, bodies, 3], vectors(&kinematics.body_ang_vel))
        .strings("joint_names", motion.joint_names())
        .strings("body_names", &kinematics.body_names);
    out.finish()
}

pub fn read_mjlab_npz(path: &Path, expected: ExpectedOrder<'_>) -> Result<MjlabMotion> {
    let mut npz = NpzIn::open(path)?;
    let fps_array = npz.numeric("fps")?;
    let fps_value = fps_array.data.first().copied().unwrap_or(0.0);
    let fps = Fps::new(fps_value).map_err(|e| {
        FormatError::new(path, Some(Location::Key("fps".into())), e.to_string(), "fps must be a positive number")
    })?;
    let joint_pos = npz
        .shaped("joint_pos", &[None, Some(expected.joints.len())])
        .map_err(|e| count_hint(e, "joints", expected.joints.len()))?;
    let frames = joint_pos.shape[0];
    let bodies = expected.bodies.len();
    let joint_vel = npz.shaped("joint_vel", &[Some(frames), Some(expected.joints.len())])?;
    let shape3 = [Some(frames), Some(bodies), Some(3)];
    let body_pos = npz.shaped("body_pos_w", &shape3).map_err(|e| count_hint(e, "bodies", bodies))?;
    let body_quat = npz.shaped("body_quat_w", &[Some(frames), Some(bodies), Some(4)])?;
    let body_lin_vel = npz.shaped("body_lin_vel_w", &shape3)?;
    let body_ang_vel = npz.shaped("body_ang_vel_w", &shape3)?;
    if frames == 0 {
        return Err(FormatError::new(
            path,
            Some(Location::Key("joint_pos".into())),
            "no frames",
            "the file holds an empty motion",
        ));
    }

    let joint_names = npz.strings_opt("joint_names")?;
    let body_names = npz.strings_opt("body_names")?;
    for (key, stored, wanted) in
        [("joint_names", &joint_names, expected.joints), ("body_names", &body_names, expected.bodies)]
    {
        if let Some(stored) = stored
            && let Some(i) = (0..wanted.len()).find(|&i| stored.get(i) != Some(&wanted[i]))
        {
            return Err(FormatError::new(
                path,
                Some(Location::Key(key.into())),
                format!(
                    "entry {i} is `{}`, the robot has `{}` there",
                    stored.get(i).map_or("(missing)", String::as_str),
                    wanted[i]
                ),
                "the file uses another order (Isaac Lab writes breadth-first, MuJoCo depth-first); re-export it in the robot's MuJoCo order",
            ));
        }
    }

    let vec3s = |data: &[f64]| data.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect::<Vec<Vec3>>();
    let mut quats = Vec::with_capacity(frames * bodies);
    for (i, c) in body_quat.data.chunks_exact(4).enumerate() {
        let q = quat::from_wxyz([c[0], c[1], c[2], c[3]]).ok_or_else(|| {
            FormatError::new(
                path,
                Some(Location::Frame(i / bodies)),
                format!("body {} has a zero quaternion in body_quat_w", i % bodies),
                "quaternions must be w x y z with non-zero norm",
            )
        })?;
        quats.push(q);
    }
    let positions = vec3s(&body_pos.data);
    let root_pos: Vec<Vec3> = (0..frames).map(|t| positions[t * bodies]).collect();
    let root_quat: Vec<Quat> = (0..frames).map(|t| quats[t * bodies]).collect();
    let names: Arc<[String]> = expected.joints.into();
    let motion = RobotMotion::new(fps, names, root_pos, root_quat, joint_pos.data)
        .map_err(|e| FormatError::new(path, None, e.to_string(), "the arrays disagree"))?;
    let kinematics = BodyKinematics {
        fps,
        body_names: expected.bodies.into(),
        body_pos: positions,
        body_quat: quats,
        body_lin_vel: vec3s(&body_lin_vel.data),
        body_ang_vel: vec3s(&body_ang_vel.data),
        joint_vel: joint_vel.data,
    };
    Ok(MjlabMotion { motion, kinematics, names_checked: joint_names.is_some() && body_names.is_some() })
}

fn count_hint(mut error: FormatError, what: &str, count: usize) -> FormatError {
    error.hint = format!("the robot has {count} {what}; pass the robot the file was written for (--robot)");
    error
}
