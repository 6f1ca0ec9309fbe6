use std::path::{Path, PathBuf};
use std::sync::Arc;

use mujoco_rs::prelude::*;
use understudy_motion::{Quat, Vec3};

use crate::{RobotConfig, RobotError, mjcf};

/// Ranges in the config and the MJCF must agree to this many radians.
const RANGE_TOLERANCE_RAD: f64 = 1e-6;

/// Joint values this far outside a range are float32 storage rounding (the ulp of 3 rad is
/// 2.4e-7), not violations; used wherever motions read back from files are checked.
pub const STORAGE_TOLERANCE_RAD: f64 = 1e-6;

/// One actuated joint, with everything the config and the model say about it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotJoint {
    pub name: String,
    pub motor: String,
    /// Index into `qpos`.
    pub qpos_index: usize,
    /// Index into `qvel`.
    pub dof_index: usize,
    pub range_rad: [f64; 2],
    pub default_rad: f64,
    pub armature_kg_m2: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub effort_limit_nm: f64,
    pub velocity_limit_rad_per_sec: f64,
    pub action_scale: f64,
}

/// A robot config validated against its compiled MuJoCo model.
pub struct Robot {
    config: RobotConfig,
    model: MjModel,
    mjcf: String,
    joints: Vec<RobotJoint>,
    joint_names: Arc<[String]>,
    /// Bodies without the world body, in MuJoCo order (depth-first, MJCF order).
    body_names: Arc<[String]>,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot").field("name", &self.config.name).field("joints", &self.joints.len()).finish()
    }
}

impl RobotJoint {
    /// How far `q` lies outside the joint's range (negative: inside, by that margin).
    pub fn limit_excess(&self, q: f64) -> f64 {
        (self.range_rad[0] - q).max(q - self.range_rad[1])
    }

    /// The range shrunk about its middle to `fraction` of its width (the tracking reward's soft
    /// limits: `[actuation] soft_limit_fraction`).
    pub fn soft_range(&self, fraction: f64) -> [f64; 2] {
        let mid = 0.5 * (self.range_rad[0] + self.range_rad[1]);
        let half = 0.5 * (self.range_rad[1] - self.range_rad[0]) * fraction;
        [mid - half, mid + half]
    }

    /// Whether `q` is within the range, up to [`STORAGE_TOLERANCE_RAD`].
    pub fn within_range(&self, q: f64) -> bool {
        self.limit_excess(q) <= STORAGE_TOLERANCE_RAD
    }
}

impl Robot {
    /// Loads a built-in robot by name or a robot TOML by path, with assets under the default deps folder.
    pub fn from_name(name_or_path: &str) -> Result<Self, RobotError> {
        let deps = crate::default_deps_dir().unwrap_or_else(|| PathBuf::from(".deps"));
        Self::load(RobotConfig::resolve(name_or_path)?, &deps)
    }

    /// Composes, compiles and validates. Relative asset folders are looked up under `deps_dir`.
    pub fn load(config: RobotConfig, deps_dir: &Path) -> Result<Self, RobotError> {
        let asset_dir = if config.model.asset_dir.is_absolute() {
            config.model.asset_dir.clone()
        } else {
            std::path::absolute(deps_dir.join(&config.model.asset_dir)).unwrap_or_else(|_| deps_dir.into())
        };
        let mjcf_path = asset_dir.join(&config.model.mjcf);
        let bare = std::fs::read_to_string(&mjcf_path).map_err(|_| RobotError::MissingModel { path: mjcf_path })?;
        let robot = config.name.clone();
        let mjcf = mjcf::compose(&config, &bare, &asset_dir)
            .map_err(|message| RobotError::ConfigMismatch { robot: robot.clone(), message })?;
        let model = MjModel::from_xml_string(&mjcf)
            .map_err(|e| RobotError::Compile { robot: robot.clone(), message: e.to_string() })?;
        Self::validate(config, model, mjcf)
    }

    fn validate(config: RobotConfig, model: MjModel, mjcf: String) -> Result<Self, RobotError> {
        let mismatch = |message: String| RobotError::ConfigMismatch { robot: config.name.clone(), message };
        let body_names: Arc<[String]> = (1..model.ffi().nbody as usize)
            .map(|i| model.id_to_name(MjtObjBase::mjOBJ_BODY, i).unwrap_or_default().to_owned())
            .collect();
        let root_id = model
            .name_to_id(MjtObjBase::mjOBJ_BODY, &config.model.root_body)
            .ok_or_else(|| mismatch(format!("no root body `{}`", config.model.root_body)))?;
        if model.jnt_type()[0] != MjtJoint::mjJNT_FREE || model.jnt_bodyid()[0] as usize != root_id {
            return Err(mismatch(format!("the first joint must be a free joint on `{}`", config.model.root_body)));
        }
        let expected_nq = 7 + config.joints.len();
        if model.ffi().nq as usize != expected_nq {
            return Err(mismatch(format!(
                "the model has nq = {}, the config's {} joints need {expected_nq}",
                model.ffi().nq,
                config.joints.len()
            )));
        }
        let mut joints = Vec::with_capacity(config.joints.len());
        for (i, joint) in config.joints.iter().enumerate() {
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &joint.name)
                .ok_or_else(|| mismatch(format!("no joint `{}`", joint.name)))?;
            let qpos_index = model.jnt_qposadr()[id] as usize;
            if qpos_index != 7 + i {
                return Err(mismatch(format!(
                    "joint `{}` is number {i} in the config but at qpos[{qpos_index}] in the model; \
                     list the joints in qpos order",
                    joint.name
                )));
            }
            let range = model.jnt_range()[id];
            if (range[0] - joint.range_rad[0]).abs() > RANGE_TOLERANCE_RAD
                || (range[1] - joint.range_rad[1]).abs() > RANGE_TOLERANCE_RAD
            {
                return Err(mismatch(format!(
                    "joint `{}` has range {:?} in the config, {:?} in the MJCF",
                    joint.name, joint.range_rad, range
                )));
            }
            let motor = config.motor(&joint.motor).ok_or_else(|| mismatch(format!("no motor `{}`", joint.motor)))?;
            let a = &config.actuation;
            joints.push(RobotJoint {
                name: joint.name.clone(),
                motor: joint.motor.clone(),
                qpos_index,
                dof_index: model.jnt_dofadr()[id] as usize,
                range_rad: joint.range_rad,
                default_rad: joint.default_rad,
                armature_kg_m2: motor.armature_kg_m2,
                stiffness: a.stiffness(motor),
                damping: a.damping(motor),
                effort_limit_nm: motor.effort_limit_nm,
                velocity_limit_rad_per_sec: motor.velocity_limit_rad_per_sec,
                action_scale: a.action_scale(motor),
            });
        }
        let named_bodies = config
            .end_effectors
            .values()
            .chain(config.body_groups.values().flatten())
            .chain(std::iter::once(&config.model.anchor_body));
        for body in named_bodies {
            if !body_names.contains(body) {
                return Err(mismatch(format!("no body `{body}`")));
            }
        }
        if let Some(mirror) = &config.mirror {
            for joint in mirror.pairs.iter().flatten().chain(&mirror.negate) {
                if !config.joints.iter().any(|j| &j.name == joint) {
                    return Err(mismatch(format!("mirror table names unknown joint `{joint}`")));
                }
            }
        }
        for joint in config.joint_groups.values().flatten() {
            if !config.joints.iter().any(|j| &j.name == joint) {
                return Err(mismatch(format!("joint group names unknown joint `{joint}`")));
            }
        }
        let joint_names = joints.iter().map(|j| j.name.clone()).collect();
        Ok(Self { config, model, mjcf, joints, joint_names, body_names })
    }

    pub fn name(&self) -> &str {
        &self.config.name
    }

    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    pub fn model(&self) -> &MjModel {
        &self.model
    }

    /// Compiles the model without its visual geometry (every geom of the config's `visual_class`, and the meshes only they used): same
    /// dynamics and collisions, a fraction of the memory. The tracking environment simulates this.
    pub fn compile_physics_model(&self) -> Result<MjModel, RobotError> {
        let mjcf = crate::mjcf::strip_visuals(&self.mjcf, &self.config.model.visual_class);
        MjModel::from_xml_string(&mjcf)
            .map_err(|e| RobotError::Compile { robot: self.name().to_owned(), message: e.to_string() })
    }

    /// The composed MJCF the model was compiled from.
    pub fn mjcf(&self) -> &str {
        &self.mjcf
    }

    pub fn joints(&self) -> &[RobotJoint] {
        &self.joints
    }

    /// Every joint's soft range (the tracking reward's limits: `[actuation] soft_limit_fraction`
    /// of its range), in joint order.
    pub fn soft_ranges(&self) -> Vec<[f64; 2]> {
        let fraction = self.config().actuation.soft_limit_fraction;
        self.joints.iter().map(|joint| joint.soft_range(fraction)).collect()
    }

    pub fn joint_names(&self) -> &Arc<[String]> {
        &self.joint_names
    }

    /// Bodies without the world body, MuJoCo order.
    pub fn body_names(&self) -> &Arc<[String]> {
        &self.body_names
    }

    /// Index into [`Self::body_names`].
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.body_names.iter().position(|b| b == name)
    }

    pub fn nq(&self) -> usize {
        self.model.ffi().nq as usize
    }

    pub fn nv(&self) -> usize {
        self.model.ffi().nv as usize
    }

    pub fn nu(&self) -> usize {
        self.model.ffi().nu as usize
    }

    pub fn total_mass_kg(&self) -> f64 {
        self.model.totalmass()
    }

    pub fn default_root_pos(&self) -> Vec3 {
        Vec3::from(self.config.default_root.pos_m)
    }

    pub fn default_root_quat(&self) -> Quat {
        let [w, x, y, z] = self.config.default_root.quat_wxyz;
        Quat::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
    }

    /// Writes a MuJoCo `qpos` (position, quaternion `w x y z`, joints at their `qpos_index`) from a
    /// floating-base pose and joint positions in robot order.
    pub fn write_qpos(&self, qpos: &mut [f64], root_pos: &Vec3, root_quat: &Quat, joint_pos: &[f64]) {
        qpos[..3].copy_from_slice(root_pos.as_slice());
        let q = root_quat.quaternion();
        qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        for (joint, value) in self.joints.iter().zip(joint_pos) {
            qpos[joint.qpos_index] = *value;
        }
    }

    pub fn default_joint_pos(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.default_rad).collect()
    }

    /// Indices (into [`Self::joints`]) of a named joint group.
    pub fn joint_group(&self, group: &str) -> Option<Vec<usize>> {
        let names = self.config.joint_groups.get(group)?;
        Some(names.iter().filter_map(|n| self.joints.iter().position(|j| &j.name == n)).collect())
    }

    /// Body index of an end-effector role such as `left_foot`.
    pub fn end_effector(&self, role: &str) -> Option<usize> {
        self.body_index(self.config.end_effectors.get(role)?)
    }

    /// The body a joint moves (the one it sits in; index into [`Self::body_names`]).
    pub fn joint_body(&self, joint: usize) -> usize {
        self.model.dof_bodyid()[self.joints[joint].dof_index] as usize - 1
    }

    /// Mass of a body and everything it carries, kg.
    pub fn subtree_mass_kg(&self, body: usize) -> f64 {
        self.model.body_subtreemass()[body + 1]
    }

    /// Whether `body` is `ancestor` or hangs below it in the kinematic tree.
    pub fn is_in_subtree(&self, body: usize, ancestor: usize) -> bool {
        let parents = self.model.body_parentid();
        let mut id = body + 1;
        while id != 0 {
            if id == ancestor + 1 {
                return true;
            }
            id = parents[id] as usize;
        }
        false
    }

    /// Checks that a motion was made for this robot (same joints, same order).
    pub fn check_joint_names(&self, names: &[String]) -> Result<(), RobotError> {
        if names.len() != self.joints.len() {
            return Err(RobotError::JointCount {
                robot: self.name().to_owned(),
                expected: self.joints.len(),
                actual: names.len(),
            });
        }
        if let Some((i, (ours, theirs))) = self.joint_names.iter().zip(names).enumerate().find(|(_, (a, b))| a != b) {
            return Err(RobotError::ConfigMismatch {
                robot: self.name().to_owned(),
                message: format!("joint {i} is `{theirs}` in the motion, `{ours}` in the robot"),
            });
        }
        Ok(())
    }
}
