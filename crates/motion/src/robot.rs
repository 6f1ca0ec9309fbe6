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

    /// The same motion through a zero-phase Gaussian low-pass of standard deviation `sigma_secs`
    /// ([`crate::smooth`]): root position, root orientation (components on one hemisphere, then
    /// renormalized) and joints. Joints stay inside the range their frames kept; the frame count
    /// and rate are unchanged. A σ under a quarter frame changes nothing.
    pub fn smoothed(&self, sigma_secs: f64) -> Self {
        let kernel = crate::smooth::gaussian_kernel(sigma_secs * self.fps.get());
        if kernel.len() == 1 {
            return self.clone();
        }
        let filter = |values: &[f64], per_frame| crate::smooth::filter_frames(values, per_frame, &kernel);
        let positions: Vec<f64> = self.root_pos.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let mut previous = Quat::identity();
        let mut components = Vec::with_capacity(4 * self.frames());
        for (t, q) in self.root_quat.iter().enumerate() {
            let q = if t > 0 && q.coords.dot(&previous.coords) < 0.0 { -q.into_inner() } else { q.into_inner() };
            components.extend(q.coords.iter());
            previous = Quat::new_unchecked(q);
        }
        let root_quat = filter(&components, 4)
            .chunks_exact(4)
            .map(|c| Quat::from_quaternion(nalgebra::Quaternion::new(c[3], c[0], c[1], c[2])))
            .collect();
        Self {
            fps: self.fps,
            joint_names: self.joint_names.clone(),
            root_pos: filter(&positions, 3).chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
            root_quat,
            joint_pos: filter(&self.joint_pos, self.joint_count()),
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
    fn smoothing_removes_a_glitch_and_keeps_the_rest() {
        let fps = Fps::new(50.0).unwrap();
        let frames = 60;
        let turn = |t: usize| Quat::from_axis_angle(&Vec3::z_axis(), 0.02 * t as f64);
        // A root walking and turning at constant rates, a joint ramping, and one frame knocked 5 cm
        // sideways and its joint 0.4 rad off: a retargeting glitch. The quaternions flip sign
        // every other frame, as some files store them.
        let mut root_pos: Vec<Vec3> = (0..frames).map(|t| Vec3::new(0.01 * t as f64, 0.0, 0.75)).collect();
        let root_quat: Vec<Quat> = (0..frames)
            .map(|t| if t % 2 == 1 { Quat::new_unchecked(-turn(t).into_inner()) } else { turn(t) })
            .collect();
        let mut joints: Vec<f64> = (0..frames).flat_map(|t| [0.01 * t as f64, 0.3]).collect();
        root_pos[30].y += 0.05;
        joints[2 * 30] += 0.4;
        let motion = RobotMotion::new(fps, names(2), root_pos, root_quat, joints).unwrap();
        let smooth = motion.smoothed(0.04);
        assert_eq!((smooth.frames(), smooth.fps()), (frames, fps));
        // The glitch shrinks to a fifth and less of itself; a constant joint stays exactly put.
        assert!(smooth.root_pos()[30].y < 0.01 && smooth.root_pos()[30].y > 0.0, "{}", smooth.root_pos()[30].y);
        assert!((smooth.joint_pos_at(30)[0] - 0.30).abs() < 0.08, "{}", smooth.joint_pos_at(30)[0]);
        assert!(smooth.joint_pos().chunks(2).all(|j| (j[1] - 0.3).abs() < 1e-15));
        // Away from it the linear walk and the steady turn come through unchanged.
        for t in 12..20 {
            assert!((smooth.root_pos()[t] - Vec3::new(0.01 * t as f64, 0.0, 0.75)).norm() < 1e-12);
            assert!(smooth.root_quat()[t].angle_to(&turn(t)) < 1e-4, "frame {t}");
        }
        // No smoothing below a quarter frame.
        assert_eq!(motion.smoothed(0.004), motion);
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
