use std::path::Path;

use understudy_motion::{Fps, HumanMotion, Quat, Skeleton, SkeletonJoint, Vec3};

use super::SmplPoses;
use crate::bvh::z_up_from_y_up;
use crate::npz::NpzIn;
use crate::{FormatError, Location, Result};

/// SMPL-X body joints read from a model (hands and face are not used).
pub const BODY_JOINTS: usize = 22;

pub const SMPLX_BODY_JOINT_NAMES: [&str; BODY_JOINTS] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// Parent of each body joint (−1: root), as in every SMPL-family kinematic tree.
pub const SMPLX_BODY_PARENTS: [i32; BODY_JOINTS] =
    [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19];

/// The part of a SMPL-family body model that forward kinematics needs.
#[derive(Debug, Clone)]
pub struct BodyModel {
    /// `v_template`, `V × 3`.
    vertices: Vec<Vec3>,
    /// `shapedirs`, `V × 3 × B`, row-major.
    shapedirs: Vec<f64>,
    betas: usize,
    /// `J_regressor` rows of the body joints, each `V` long.
    regressor: Vec<Vec<f64>>,
}

impl BodyModel {
    /// Reads a body-model npz (SMPL-X `SMPLX_NEUTRAL.npz` or a file of the same schema).
    pub fn load(path: &Path) -> Result<Self> {
        let hint = "pass the SMPL-X model file (SMPLX_NEUTRAL.npz from smpl-x.is.tue.mpg.de) with --body-model";
        let mut npz = NpzIn::open(path).map_err(|mut e| {
            e.hint = hint.into();
            e
        })?;
        let template = npz.shaped("v_template", &[None, Some(3)])?;
        let vertex_count = template.shape[0];
        let shapedirs = npz.shaped("shapedirs", &[Some(vertex_count), Some(3), None])?;
        let regressor = npz.shaped("J_regressor", &[None, Some(vertex_count)])?;
        let kintree = npz.shaped("kintree_table", &[Some(2), None])?;
        let joints = regressor.shape[0];
        if joints < BODY_JOINTS || kintree.shape[1] != joints {
            return Err(FormatError::new(
                path,
                Some(Location::Key("J_regressor".into())),
                format!("{joints} joints, at least {BODY_JOINTS} expected with a matching kintree_table"),
                hint,
            ));
        }
        for (j, &expected) in SMPLX_BODY_PARENTS.iter().enumerate().skip(1) {
            let parent = kintree.data[j];
            if parent as i32 != expected {
                return Err(FormatError::new(
                    path,
                    Some(Location::Key("kintree_table".into())),
                    format!("joint {j} has parent {parent}, SMPL body joints need {expected}"),
                    hint,
                ));
            }
        }
        Ok(Self {
            vertices: template.data.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
            betas: shapedirs.shape[2],
            shapedirs: shapedirs.data,
            regressor: regressor.data.chunks_exact(vertex_count).take(BODY_JOINTS).map(<[f64]>::to_vec).collect(),
        })
    }

    /// Rest positions of the body joints for shape `betas` (extra coefficients are ignored, missing
    /// ones are zero).
    pub fn rest_joints(&self, betas: &[f64]) -> Vec<Vec3> {
        let used = betas.len().min(self.betas);
        let shaped: Vec<Vec3> = self
            .vertices
            .iter()
            .enumerate()
            .map(|(v, rest)| {
                let mut p = *rest;
                for axis in 0..3 {
                    let row = &self.shapedirs[(v * 3 + axis) * self.betas..][..used];
                    p[axis] += row.iter().zip(betas).map(|(d, b)| d * b).sum::<f64>();
                }
                p
            })
            .collect();
        self.regressor.iter().map(|weights| weights.iter().zip(&shaped).map(|(w, p)| p * *w).sum()).collect()
    }

    /// Forward kinematics of a clip into a Z-up human motion of the 22 body joints.
    pub fn pose(&self, poses: &SmplPoses, path: &Path) -> Result<HumanMotion> {
        let rest = self.rest_joints(&poses.betas);
        let frames = poses.transl.len();
        let world_from_source = if poses.y_up { z_up_from_y_up() } else { Quat::identity() };
        let mut positions = Vec::with_capacity(frames * BODY_JOINTS);
        let mut orientations = Vec::with_capacity(frames * BODY_JOINTS);
        let mut global_rot = [Quat::identity(); BODY_JOINTS];
        let mut global_pos = [Vec3::zeros(); BODY_JOINTS];
        for t in 0..frames {
            let angles = &poses.axis_angles[t * 3 * BODY_JOINTS..(t + 1) * 3 * BODY_JOINTS];
            for j in 0..BODY_JOINTS {
                let local = Quat::from_scaled_axis(Vec3::new(angles[3 * j], angles[3 * j + 1], angles[3 * j + 2]));
                match usize::try_from(SMPLX_BODY_PARENTS[j]) {
                    Ok(p) => {
                        global_rot[j] = global_rot[p] * local;
                        global_pos[j] = global_pos[p] + global_rot[p] * (rest[j] - rest[p]);
                    }
                    Err(_) => {
                        global_rot[j] = local;
                        global_pos[j] = rest[0] + Vec3::from(poses.transl[t]);
                    }
                }
            }
            positions.extend(global_pos.iter().map(|p| world_from_source * p));
            orientations.extend(global_rot.iter().map(|q| world_from_source * q));
        }
        let skeleton = Skeleton::new(
            (0..BODY_JOINTS)
                .map(|j| SkeletonJoint {
                    name: SMPLX_BODY_JOINT_NAMES[j].to_owned(),
                    parent: usize::try_from(SMPLX_BODY_PARENTS[j]).ok(),
                    rest_offset: usize::try_from(SMPLX_BODY_PARENTS[j]).map_or(rest[j], |p| rest[j] - rest[p]),
                    is_end_site: false,
                })
                .collect(),
        )
        .map_err(|e| FormatError::new(path, None, e.to_string(), "internal skeleton error"))?;
        let fps = Fps::new(poses.fps)
            .map_err(|e| FormatError::new(path, None, e.to_string(), "the file's frame rate must be positive"))?;
        HumanMotion::new(skeleton, fps, positions, orientations, None)
            .map_err(|e| FormatError::new(path, None, e.to_string(), "the poses are not usable"))
    }
}
