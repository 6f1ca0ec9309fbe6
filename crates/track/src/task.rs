//! What the observations, rewards and terminations read: the robot's and the reference's state at
//! one control step ([`Snapshot`]) and the fixed facts of the task ([`TaskSpec`]). Both are plain
//! data, so every term can be tested on hand-made states without stepping physics.

use understudy_motion::{Quat, Vec3};
use understudy_robot::Robot;

use crate::TrackError;
use crate::config::{EnvConfig, RootFrame};
use crate::geometry::heading;
use crate::reference::{Bodies, BodyBuffer};

/// Indices and limits the terms need, resolved once from the robot and the config.
#[derive(Debug, Clone)]
pub struct TaskSpec {
    pub body_count: usize,
    pub joint_count: usize,
    /// Body index of the floating base (the pelvis).
    pub root: usize,
    /// Body index of BeyondMimic's anchor (the torso).
    pub anchor: usize,
    /// Hands and feet.
    pub end_effectors: Vec<usize>,
    /// BeyondMimic's 14 tracked bodies.
    pub tracked: Vec<usize>,
    pub root_frame: RootFrame,
    pub joint_range: Vec<[f64; 2]>,
    /// The centred fraction of the range BeyondMimic's limit penalty uses.
    pub soft_joint_range: Vec<[f64; 2]>,
    pub default_joint_pos: Vec<f64>,
    pub action_scale: Vec<f64>,
    /// Seconds per control step.
    pub control_dt: f64,
}

impl TaskSpec {
    pub fn new(robot: &Robot, config: &EnvConfig) -> Result<Self, TrackError> {
        let missing = |what: &str| TrackError::Config {
            origin: robot.name().to_owned(),
            message: format!("the robot config lacks {what}"),
        };
        let body = |name: &str| robot.body_index(name).ok_or_else(|| missing(&format!("body `{name}`")));
        let root = body(&robot.config().model.root_body)?;
        let anchor = body(&robot.config().model.anchor_body)?;
        let end_effectors = ["left_hand", "right_hand", "left_foot", "right_foot"]
            .iter()
            .map(|role| robot.end_effector(role).ok_or_else(|| missing(&format!("end effector `{role}`"))))
            .collect::<Result<_, _>>()?;
        let tracked = robot
            .config()
            .body_groups
            .get("tracked")
            .ok_or_else(|| missing("body group `tracked`"))?
            .iter()
            .map(|name| body(name))
            .collect::<Result<_, _>>()?;
        let joints = robot.joints();
        Ok(Self {
            body_count: robot.body_names().len(),
            joint_count: joints.len(),
            root,
            anchor,
            end_effectors,
            tracked,
            root_frame: config.root_frame,
            joint_range: joints.iter().map(|j| j.range_rad).collect(),
            soft_joint_range: robot.soft_ranges(),
            default_joint_pos: robot.default_joint_pos(),
            action_scale: joints.iter().map(|j| j.action_scale).collect(),
            control_dt: robot.config().sim.timestep_secs * config.decimation as f64,
        })
    }
}

/// One control step's state of the robot and of the reference it should match.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    /// World frame.
    pub robot: Bodies<'a>,
    pub reference: Bodies<'a>,
    pub robot_com: Vec3,
    pub reference_com: Vec3,
    pub joint_pos: &'a [f64],
    pub joint_vel: &'a [f64],
    pub reference_joint_pos: &'a [f64],
    pub reference_joint_vel: &'a [f64],
    /// Nominal joint positions of this instance (the default pose plus its randomized offset).
    pub nominal_joint_pos: &'a [f64],
    pub action: &'a [f64],
    pub last_action: &'a [f64],
    /// Links in a forbidden self-contact (seed penalty).
    pub forbidden_contact_links: usize,
    /// Bodies other than hands and feet touching anything (BeyondMimic penalty).
    pub undesired_contact_bodies: usize,
    /// Control steps since the instance's reset, this one included.
    pub episode_steps: usize,
}

/// Bodies and centre of mass expressed in a root frame (see [`RootFrame`]).
#[derive(Debug, Clone, Default)]
pub struct RootRelative {
    pub bodies: BodyBuffer,
    pub com: Vec3,
}

impl RootRelative {
    pub fn with_len(n: usize) -> Self {
        Self { bodies: BodyBuffer::with_len(n), com: Vec3::zeros() }
    }

    /// Fills `self` from world-frame bodies: positions relative to the root's position, everything
    /// rotated into the root frame.
    pub fn compute(&mut self, bodies: Bodies<'_>, com: Vec3, root: usize, frame: RootFrame) {
        let origin = bodies.pos[root];
        let rotation: Quat = match frame {
            RootFrame::Heading => heading(&bodies.quat[root]),
            RootFrame::Pelvis => bodies.quat[root],
        };
        let inverse = rotation.inverse();
        let out = &mut self.bodies;
        for i in 0..bodies.pos.len() {
            out.pos[i] = inverse * (bodies.pos[i] - origin);
            out.quat[i] = inverse * bodies.quat[i];
            out.lin_vel[i] = inverse * bodies.lin_vel[i];
            out.ang_vel[i] = inverse * bodies.ang_vel[i];
        }
        self.com = inverse * (com - origin);
    }
}

/// The reference's tracked bodies moved onto the robot the way BeyondMimic compares them: rotated by
/// the heading difference of the anchors and shifted so the anchors coincide horizontally, heights
/// kept.
pub fn reanchor(reference: Bodies<'_>, robot: Bodies<'_>, anchor: usize, body: usize) -> (Vec3, Quat) {
    let ref_anchor = reference.pos[anchor];
    let mut shift = robot.pos[anchor];
    shift.z = ref_anchor.z;
    let yaw = heading(&(robot.quat[anchor] * reference.quat[anchor].inverse()));
    (shift + yaw * (reference.pos[body] - ref_anchor), yaw * reference.quat[body])
}
