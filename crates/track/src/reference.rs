//! The reference motion as the environment consumes it: resampled to the control rate, with every
//! body's pose and velocity and the centre of mass derived once through MuJoCo.

use std::sync::Arc;

use understudy_motion::{BodyKinematics, Fps, Quat, RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::TrackError;

/// A named frame range `[start, end)` of the reference (a clip of a stitched sequence, or a
/// transition); adaptive start sampling keeps its bins inside one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReferenceClip {
    pub name: String,
    pub start: usize,
    pub end: usize,
}

/// Poses and velocities of a robot's bodies, world frame, in [`Robot::body_names`] order.
#[derive(Debug, Clone, Copy)]
pub struct Bodies<'a> {
    pub pos: &'a [Vec3],
    pub quat: &'a [Quat],
    pub lin_vel: &'a [Vec3],
    pub ang_vel: &'a [Vec3],
}

/// Owned [`Bodies`], reused from step to step.
#[derive(Debug, Clone, Default)]
pub struct BodyBuffer {
    pub pos: Vec<Vec3>,
    pub quat: Vec<Quat>,
    pub lin_vel: Vec<Vec3>,
    pub ang_vel: Vec<Vec3>,
}

impl BodyBuffer {
    pub fn with_len(n: usize) -> Self {
        Self {
            pos: vec![Vec3::zeros(); n],
            quat: vec![Quat::identity(); n],
            lin_vel: vec![Vec3::zeros(); n],
            ang_vel: vec![Vec3::zeros(); n],
        }
    }

    pub fn view(&self) -> Bodies<'_> {
        Bodies { pos: &self.pos, quat: &self.quat, lin_vel: &self.lin_vel, ang_vel: &self.ang_vel }
    }
}

/// A robot motion prepared for tracking.
#[derive(Debug, Clone)]
pub struct TrackingReference {
    motion: RobotMotion,
    kinematics: BodyKinematics,
    com: Vec<Vec3>,
    clips: Vec<ReferenceClip>,
}

impl TrackingReference {
    /// Resamples `motion` to `control_fps` and derives its body kinematics. `clips` are frame ranges
    /// of `motion` at its own rate (empty: the whole motion is one clip named `motion`).
    pub fn new(
        robot: &Robot,
        motion: &RobotMotion,
        clips: &[ReferenceClip],
        control_fps: Fps,
    ) -> Result<Self, TrackError> {
        robot.check_joint_names(motion.joint_names())?;
        let resampled = if motion.fps() == control_fps { motion.clone() } else { motion.resample(control_fps) };
        let frames = resampled.frames();
        if frames < 2 {
            return Err(TrackError::Reference {
                message: format!("{frames} frame at {control_fps} fps; tracking needs at least two"),
            });
        }
        let scale = control_fps.get() / motion.fps().get();
        let to_control = |f: usize| (((f as f64) * scale).round() as usize).min(frames);
        let mut converted: Vec<ReferenceClip> = clips
            .iter()
            .map(|c| ReferenceClip { name: c.name.clone(), start: to_control(c.start), end: to_control(c.end) })
            .filter(|c| c.end > c.start)
            .collect();
        if converted.is_empty() {
            converted.push(ReferenceClip { name: "motion".into(), start: 0, end: frames });
        }
        for pair in converted.windows(2) {
            if pair[1].start < pair[0].end {
                return Err(TrackError::Reference {
                    message: format!("clips `{}` and `{}` overlap", pair[0].name, pair[1].name),
                });
            }
        }

        let mut fk = Kinematics::new(robot);
        let kinematics = fk.derive(&resampled)?;
        let com = (0..frames)
            .map(|t| {
                fk.set_configuration(&resampled.root_pos()[t], &resampled.root_quat()[t], resampled.joint_pos_at(t));
                fk.forward();
                fk.center_of_mass()
            })
            .collect();
        Ok(Self { motion: resampled, kinematics, com, clips: converted })
    }

    /// The robot standing still in its default pose for `secs`.
    pub fn standing(robot: &Robot, secs: f64, control_fps: Fps) -> Result<Self, TrackError> {
        let frames = ((secs * control_fps.get()).round() as usize).max(2);
        let joints = robot.default_joint_pos();
        let motion = RobotMotion::new(
            control_fps,
            robot.joint_names().clone(),
            vec![robot.default_root_pos(); frames],
            vec![robot.default_root_quat(); frames],
            joints.iter().copied().cycle().take(frames * joints.len()).collect(),
        )
        .map_err(|e| TrackError::Reference { message: e.to_string() })?;
        Self::new(robot, &motion, &[ReferenceClip { name: "standing".into(), start: 0, end: frames }], control_fps)
    }

    pub fn fps(&self) -> Fps {
        self.motion.fps()
    }

    pub fn frames(&self) -> usize {
        self.motion.frames()
    }

    /// The frame a control step taken at `frame` heads to (the last frame heads to itself).
    pub fn next_frame(&self, frame: usize) -> usize {
        (frame + 1).min(self.frames() - 1)
    }

    pub fn motion(&self) -> &RobotMotion {
        &self.motion
    }

    pub fn clips(&self) -> &[ReferenceClip] {
        &self.clips
    }

    pub fn body_names(&self) -> &Arc<[String]> {
        &self.kinematics.body_names
    }

    pub fn bodies(&self, frame: usize) -> Bodies<'_> {
        let n = self.kinematics.body_count();
        let range = frame * n..(frame + 1) * n;
        Bodies {
            pos: &self.kinematics.body_pos[range.clone()],
            quat: &self.kinematics.body_quat[range.clone()],
            lin_vel: &self.kinematics.body_lin_vel[range.clone()],
            ang_vel: &self.kinematics.body_ang_vel[range],
        }
    }

    pub fn joint_pos(&self, frame: usize) -> &[f64] {
        self.motion.joint_pos_at(frame)
    }

    pub fn joint_vel(&self, frame: usize) -> &[f64] {
        let n = self.motion.joint_count();
        &self.kinematics.joint_vel[frame * n..(frame + 1) * n]
    }

    pub fn com(&self, frame: usize) -> Vec3 {
        self.com[frame]
    }

    pub fn root_pos(&self, frame: usize) -> Vec3 {
        self.motion.root_pos()[frame]
    }

    pub fn root_quat(&self, frame: usize) -> Quat {
        self.motion.root_quat()[frame]
    }

    /// The root's linear velocity (world) and angular velocity (world) at `frame`.
    pub fn root_velocity(&self, frame: usize) -> (Vec3, Vec3) {
        let b = self.bodies(frame);
        (b.lin_vel[0], b.ang_vel[0])
    }
}
