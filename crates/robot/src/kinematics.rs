use mujoco_rs::prelude::*;
use understudy_motion::{BodyKinematics, Quat, RobotMotion, Vec3, angular_velocities, central_differences};

use crate::{Robot, RobotError};

/// Two of the robot's bodies interpenetrating: where, along which direction (from the first body
/// toward the second), and how deep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfContact {
    /// Body indices as in [`Robot::body_names`].
    pub bodies: [usize; 2],
    pub position: Vec3,
    pub normal: Vec3,
    pub depth_m: f64,
}

/// Kinematic queries on one robot through MuJoCo: set a configuration, run `mj_kinematics` and
/// `mj_comPos`, then read body poses, Jacobians and the centre of mass.
///
/// Body indices are those of [`Robot::body_names`] (the world body excluded); MuJoCo's body id is
/// the index + 1.
pub struct Kinematics<'r> {
    robot: &'r Robot,
    data: MjData<&'r MjModel>,
}

impl<'r> Kinematics<'r> {
    pub fn new(robot: &'r Robot) -> Self {
        Self { robot, data: MjData::new(robot.model()) }
    }

    pub fn robot(&self) -> &'r Robot {
        self.robot
    }

    /// Writes `qpos` from a floating base pose and joint positions (robot order).
    pub fn set_configuration(&mut self, root_pos: &Vec3, root_quat: &Quat, joint_pos: &[f64]) {
        self.robot.write_qpos(self.data.qpos_mut(), root_pos, root_quat, joint_pos);
    }

    /// Writes `qpos` directly (MuJoCo layout: position, quaternion w x y z, joints).
    pub fn set_qpos(&mut self, qpos: &[f64]) {
        self.data.qpos_mut().copy_from_slice(qpos);
    }

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Positions and orientations of all bodies, and the subtree centres of mass.
    pub fn forward(&mut self) {
        self.data.kinematics();
        self.data.com_pos();
    }

    pub fn body_pos(&self, body: usize) -> Vec3 {
        Vec3::from(self.data.xpos()[body + 1])
    }

    pub fn body_quat(&self, body: usize) -> Quat {
        let [w, x, y, z] = self.data.xquat()[body + 1];
        Quat::new_normalize(nalgebra::Quaternion::new(w, x, y, z))
    }

    /// Whole-robot centre of mass, world frame.
    pub fn center_of_mass(&self) -> Vec3 {
        Vec3::from(self.data.subtree_com()[0])
    }

    /// Translational and rotational Jacobians of a body frame's origin, each `3 × nv`, row-major:
    /// `v_body = J_p · qvel`, `ω_body = J_r · qvel` (world frame).
    pub fn body_jacobian(&self, body: usize) -> (Vec<f64>, Vec<f64>) {
        self.data.jac_body(true, true, body + 1)
    }

    /// [`Self::body_jacobian`] into caller buffers of `3 · nv` each (no allocation).
    pub fn body_jacobian_into(&self, body: usize, jacp: &mut [f64], jacr: &mut [f64]) {
        let nv = self.robot.nv();
        assert!(jacp.len() == 3 * nv && jacr.len() == 3 * nv, "Jacobian buffers must hold 3·nv values");
        assert!(body < self.robot.body_names().len(), "body index out of range");
        // SAFETY: model and data are valid and belong together; both buffers hold 3·nv values as
        // mj_jacBody requires; the body id is in range (checked above).
        unsafe {
            mujoco_rs::mujoco_c::mj_jacBody(
                self.robot.model().ffi(),
                self.data.ffi(),
                jacp.as_mut_ptr(),
                jacr.as_mut_ptr(),
                (body + 1) as i32,
            );
        }
    }

    /// Translational Jacobian (`3 · nv`) of a point fixed to `body`, given in world coordinates.
    pub fn point_jacobian_into(&self, body: usize, point_in_world: &Vec3, jacp: &mut [f64]) {
        let nv = self.robot.nv();
        assert!(jacp.len() == 3 * nv, "Jacobian buffer must hold 3·nv values");
        assert!(body < self.robot.body_names().len(), "body index out of range");
        let point = [point_in_world.x, point_in_world.y, point_in_world.z];
        // SAFETY: as in `body_jacobian_into`; a null rotational buffer tells MuJoCo to skip it.
        unsafe {
            mujoco_rs::mujoco_c::mj_jac(
                self.robot.model().ffi(),
                self.data.ffi(),
                jacp.as_mut_ptr(),
                std::ptr::null_mut(),
                &point,
                (body + 1) as i32,
            );
        }
    }

    /// Height of the lowest point of any collision geometry of the robot (spheres and capsules
    /// exactly, other shapes by their bounding sphere), world z, metres.
    pub fn lowest_collision_point(&self) -> f64 {
        self.lowest_collision_point_of(None)
    }

    /// [`Self::lowest_collision_point`] of one body's geometry (or of all, with `None`).
    pub fn lowest_collision_point_of(&self, body: Option<usize>) -> f64 {
        self.collision_low_points()
            .filter(|(owner, _)| body.is_none_or(|b| b == *owner))
            .map(|(_, point)| point.z)
            .fold(f64::INFINITY, f64::min)
    }

    /// The lowest point of each collision geometry (world frame) with the body that carries it
    /// (index as in [`Robot::body_names`]): exact for spheres and capsules, the bottom of the
    /// bounding sphere for other shapes.
    pub fn collision_low_points(&self) -> impl Iterator<Item = (usize, Vec3)> + '_ {
        let model = self.robot.model();
        (0..model.ffi().ngeom as usize).filter_map(move |g| {
            let owner = model.geom_bodyid()[g] as usize;
            if owner == 0 || (model.geom_contype()[g] == 0 && model.geom_conaffinity()[g] == 0) {
                return None;
            }
            let center = Vec3::from(self.data.geom_xpos()[g]);
            let size = model.geom_size()[g];
            let up = Vec3::z();
            let low = match model.geom_type()[g] {
                MjtGeomBase::mjGEOM_SPHERE => center - up * size[0],
                MjtGeomBase::mjGEOM_CAPSULE => {
                    // The end of the segment (the geom's local z, xmat's third column) that is
                    // lower, then the radius down.
                    let m = self.data.geom_xmat()[g];
                    let axis = Vec3::new(m[2], m[5], m[8]);
                    center - axis * (size[1] * axis.z.signum()) - up * size[0]
                }
                _ => center - up * model.geom_rbound()[g],
            };
            Some((owner - 1, low))
        })
    }

    /// Every interpenetration between two of the robot's own bodies at the current configuration
    /// (MuJoCo's collision detection; floor contacts left out).
    pub fn self_contacts(&mut self) -> Vec<SelfContact> {
        self.data.collision();
        let model = self.robot.model();
        self.data
            .contact()
            .iter()
            .filter_map(|contact| {
                let (g1, g2) = (contact.geom[0] as usize, contact.geom[1] as usize);
                let (b1, b2) = (model.geom_bodyid()[g1] as usize, model.geom_bodyid()[g2] as usize);
                (b1 != 0 && b2 != 0 && contact.dist < 0.0).then(|| SelfContact {
                    bodies: [b1 - 1, b2 - 1],
                    position: Vec3::from(contact.pos),
                    normal: Vec3::new(contact.frame[0], contact.frame[1], contact.frame[2]),
                    depth_m: -contact.dist,
                })
            })
            .collect()
    }

    /// Pairs of robot bodies whose collision geometry interpenetrates at the current configuration,
    /// with the deepest penetration of each pair in metres. Body indices as in
    /// [`Robot::body_names`], smaller first.
    pub fn self_collisions(&mut self) -> Vec<(usize, usize, f64)> {
        Self::pair_depths(&self.self_contacts())
    }

    /// Contacts grouped by body pair (smaller index first), with each pair's deepest penetration.
    pub fn pair_depths(contacts: &[SelfContact]) -> Vec<(usize, usize, f64)> {
        let mut pairs: Vec<(usize, usize, f64)> = Vec::new();
        for contact in contacts {
            let (a, b) = (contact.bodies[0].min(contact.bodies[1]), contact.bodies[0].max(contact.bodies[1]));
            match pairs.iter_mut().find(|p| p.0 == a && p.1 == b) {
                Some(p) => p.2 = p.2.max(contact.depth_m),
                None => pairs.push((a, b, contact.depth_m)),
            }
        }
        pairs
    }

    /// Joint velocities, body poses and body velocities of every frame of `motion`.
    ///
    /// Root and joint velocities follow the finite-difference rules of
    /// [`understudy_motion::central_differences`] and [`understudy_motion::angular_velocities`];
    /// body velocities are then MuJoCo's (`mj_comVel`, `mj_objectVelocity`) for that `qvel`, which is
    /// how the trainers' simulators report them.
    pub fn derive(&mut self, motion: &RobotMotion) -> Result<BodyKinematics, RobotError> {
        self.robot.check_joint_names(motion.joint_names())?;
        let dt = motion.fps().frame_time_secs();
        let joints = motion.joint_count();
        let frames = motion.frames();
        let bodies = self.robot.body_names().len();
        let root_pos_flat: Vec<f64> = motion.root_pos().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let root_lin_vel = central_differences(&root_pos_flat, 3, dt);
        let root_ang_vel = angular_velocities(motion.root_quat(), 1, dt);
        let joint_vel = motion.joint_vel();

        let mut out = BodyKinematics {
            fps: motion.fps(),
            body_names: self.robot.body_names().clone(),
            body_pos: Vec::with_capacity(frames * bodies),
            body_quat: Vec::with_capacity(frames * bodies),
            body_lin_vel: Vec::with_capacity(frames * bodies),
            body_ang_vel: Vec::with_capacity(frames * bodies),
            joint_vel: joint_vel.clone(),
        };
        for t in 0..frames {
            let root_quat = motion.root_quat()[t];
            self.set_configuration(&motion.root_pos()[t], &root_quat, motion.joint_pos_at(t));
            // A free joint's angular velocity is in the body frame, its linear velocity in the world.
            let omega_in_root = root_quat.inverse() * root_ang_vel[t];
            let qvel = self.data.qvel_mut();
            qvel[..3].copy_from_slice(&root_lin_vel[3 * t..3 * t + 3]);
            qvel[3..6].copy_from_slice(omega_in_root.as_slice());
            for (joint, value) in self.robot.joints().iter().zip(&joint_vel[t * joints..(t + 1) * joints]) {
                qvel[joint.dof_index] = *value;
            }
            self.forward();
            self.data.com_vel();
            for body in 0..bodies {
                out.body_pos.push(self.body_pos(body));
                out.body_quat.push(self.body_quat(body));
                // [angular; linear] at the body frame origin, world orientation.
                let v = self.data.object_velocity(MjtObjBase::mjOBJ_XBODY, body + 1, false);
                out.body_ang_vel.push(Vec3::new(v[0], v[1], v[2]));
                out.body_lin_vel.push(Vec3::new(v[3], v[4], v[5]));
            }
        }
        Ok(out)
    }
}
