use std::sync::Arc;

use crate::{Fps, Quat, Vec3};

/// Everything forward kinematics derives from a [`crate::RobotMotion`]: the pose and velocity of
/// every body, world frame, per frame, plus joint velocities.
///
/// Arrays are frame-major: body `b` of frame `t` is at `t · bodies + b`. Body order is the engine's
/// (MuJoCo: depth-first, MJCF order, world body excluded); `body_names` records it so a file written
/// from this can be checked against a robot when read back.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyKinematics {
    pub fps: Fps,
    pub body_names: Arc<[String]>,
    pub body_pos: Vec<Vec3>,
    pub body_quat: Vec<Quat>,
    /// Linear velocity of each body frame's origin, m/s.
    pub body_lin_vel: Vec<Vec3>,
    /// Angular velocity, rad/s.
    pub body_ang_vel: Vec<Vec3>,
    /// Frame-major, one value per joint.
    pub joint_vel: Vec<f64>,
}

impl BodyKinematics {
    pub fn frames(&self) -> usize {
        self.body_pos.len().checked_div(self.body_names.len()).unwrap_or(0)
    }

    pub fn body_count(&self) -> usize {
        self.body_names.len()
    }
}
