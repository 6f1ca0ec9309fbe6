use std::sync::Arc;

use crate::{Fps, MotionError, Quat, ResamplePlan, Vec3};

/// Robot motion: per frame the floating base pose and the joint positions.
///
/// `joint_pos` is frame-major, `joint_names.len()` values per frame, radians (or metres for slide
/// joints), in the robot's joint order. Root orientation is base-to-world.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMotion {
    fps: Fps,
    joint_names: Arc<[String]>,
    root_pos: Vec<Vec3>,
    root_quat: Vec<Quat>,
    joint_pos: Vec<f64>,
}

impl RobotMotion {
    pub fn new(
        fps: Fps,
        joint_names: Arc<[String]>,
        root_pos: Vec<Vec3>,
        root_quat: Vec<Quat>,
        joint_pos: Vec<f64>,
    ) -> Result<Self, MotionError> {
        let frames = root_pos.len();
        if frames == 0 {
            return Err(MotionError::NoFrames);
        }
        let per_frame = joint_names.len();
        if root_quat.len() != frames {
            return Err(MotionError::LengthMismatch {
                what: "root_quat",
                actual: root_quat.len(),
                expected: frames,
                frames,
                per_frame: 1,
            });
        }
        if joint_pos.len() != frames * per_frame {
            return Err(MotionError::LengthMismatch {
                what: "joint_pos",
                actual: joint_pos.len(),
                expected: frames * per_frame,
                frames,
                per_frame,
            });
        }
        if let Some(bad) = root_pos.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(MotionError::NotFinite { what: "root position", frame: bad });
        }
        if let Some(bad) = joint_pos.iter().position(|x| !x.is_finite()) {
            return Err(MotionError::NotFinite { what: "joint position", frame: bad / per_frame.max(1) });
        }
        Ok(Self { fps, joint_names, root_pos, root_quat, joint_pos })
    }

    pub fn fps(&self) -> Fps {
        self.fps
    }

    pub fn frames(&self) -> usize {
        self.root_pos.len()
    }

    pub fn duration_secs(&self) -> f64 {
        (self.frames() - 1) as f64 / self.fps.get()
    }

    pub fn joint_names(&self) -> &Arc<[String]> {
        &self.joint_names
    }

    pub fn joint_count(&self) -> usize {
        self.joint_names.len()
    }

    pub fn root_pos(&self) -> &[Vec3] {
        &self.root_pos
    }

    pub fn root_quat(&self) -> &[Quat] {
        &self.root_quat
    }

    /// All joint positions, frame-major.
    pub fn joint_pos(&self) -> &[f64] {
        &self.joint_pos
    }

    /// Joint positions of one frame.
    pub fn joint_pos_at(&self, frame: usize) -> &[f64] {
        let n = self.joint_count();
        &self.joint_pos[frame * n..(frame + 1) * n]
    }

    /// The same motion at another frame rate: lerp positions and joints, slerp the root rotation.
    pub fn resample(&self, fps: Fps) -> Self {
        let plan = ResamplePlan::new(self.frames(), self.fps, fps);
        Self {
            fps,
            joint_names: self.joint_names.clone(),
            root_pos: plan.lerp_vectors(&self.root_pos, 1),
            root_quat: plan.slerp(&self.root_quat, 1),
            joint_pos: plan.lerp_scalars(&self.joint_pos, self.joint_count()),
        }
    }

    /// Joint velocities by the rule of [`crate::central_differences`], frame-major.
    pub fn joint_vel(&self) -> Vec<f64> {
        crate::central_differences(&self.joint_pos, self.joint_count(), self.fps.frame_time_secs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Arc<[String]> {
        (0..n).map(|i| format!("j{i}")).collect()
    }

    #[test]
    fn rejects_disagreeing_lengths() {
        let fps = Fps::new(30.0).unwrap();
        let err = RobotMotion::new(fps, names(2), vec![Vec3::zeros(); 3], vec![Quat::identity(); 3], vec![0.0; 5]);
        assert!(matches!(err, Err(MotionError::LengthMismatch { what: "joint_pos", expected: 6, .. })));
        let err = RobotMotion::new(fps, names(2), vec![Vec3::zeros(); 3], vec![Quat::identity(); 2], vec![0.0; 6]);
        assert!(matches!(err, Err(MotionError::LengthMismatch { what: "root_quat", .. })));
    }

    #[test]
    fn resampling_30_to_50_keeps_endpoints() {
        let fps = Fps::new(30.0).unwrap();
        let frames = 31;
        let root: Vec<Vec3> = (0..frames).map(|t| Vec3::new(t as f64 / 30.0, 0.0, 0.76)).collect();
        let quats: Vec<Quat> = (0..frames).map(|t| Quat::from_axis_angle(&Vec3::z_axis(), t as f64 * 0.01)).collect();
        let joints: Vec<f64> = (0..frames).flat_map(|t| [t as f64, -(t as f64)]).collect();
        let motion = RobotMotion::new(fps, names(2), root, quats, joints).unwrap();
        let at50 = motion.resample(Fps::new(50.0).unwrap());
        assert_eq!(at50.frames(), 51);
        assert!((at50.duration_secs() - motion.duration_secs()).abs() < 1e-12);
        assert!((at50.root_pos()[50].x - 1.0).abs() < 1e-12);
        assert!((at50.root_quat()[25].angle() - 0.15).abs() < 1e-12);
        assert!((at50.joint_pos_at(50)[1] + 30.0).abs() < 1e-12);
    }
}
