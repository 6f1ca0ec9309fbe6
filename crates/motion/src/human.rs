use crate::{Fps, MotionError, Quat, ResamplePlan, Skeleton, Vec3};

/// Human motion: a skeleton and, per frame, the global pose of every joint.
///
/// Z-up world, metres. `positions` and `orientations` are frame-major: joint `j` of frame `t` is at
/// index `t · joints + j`. Orientation is the joint frame's rotation to the world.
#[derive(Debug, Clone, PartialEq)]
pub struct HumanMotion {
    skeleton: Skeleton,
    fps: Fps,
    positions: Vec<Vec3>,
    orientations: Vec<Quat>,
    /// Per joint and frame, in 0..1; `None` for mocap, where every value is measured.
    confidence: Option<Vec<f32>>,
}

impl HumanMotion {
    pub fn new(
        skeleton: Skeleton,
        fps: Fps,
        positions: Vec<Vec3>,
        orientations: Vec<Quat>,
        confidence: Option<Vec<f32>>,
    ) -> Result<Self, MotionError> {
        let per_frame = skeleton.len();
        if per_frame == 0 || positions.is_empty() {
            return Err(MotionError::NoFrames);
        }
        let frames = positions.len() / per_frame;
        let check = |what, actual: usize| {
            if actual == frames * per_frame && frames > 0 {
                Ok(())
            } else {
                Err(MotionError::LengthMismatch { what, actual, expected: frames * per_frame, frames, per_frame })
            }
        };
        check("positions", positions.len())?;
        check("orientations", orientations.len())?;
        if let Some(c) = &confidence {
            check("confidence", c.len())?;
        }
        if let Some(bad) = positions.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(MotionError::NotFinite { what: "joint position", frame: bad / per_frame });
        }
        Ok(Self { skeleton, fps, positions, orientations, confidence })
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    pub fn fps(&self) -> Fps {
        self.fps
    }

    pub fn frames(&self) -> usize {
        self.positions.len() / self.skeleton.len()
    }

    pub fn duration_secs(&self) -> f64 {
        (self.frames() - 1) as f64 / self.fps.get()
    }

    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    pub fn orientations(&self) -> &[Quat] {
        &self.orientations
    }

    pub fn confidence(&self) -> Option<&[f32]> {
        self.confidence.as_deref()
    }

    pub fn position(&self, frame: usize, joint: usize) -> Vec3 {
        self.positions[frame * self.skeleton.len() + joint]
    }

    pub fn orientation(&self, frame: usize, joint: usize) -> Quat {
        self.orientations[frame * self.skeleton.len() + joint]
    }

    /// Length of each joint's bone (distance to its parent) at `frame`; 0 for roots.
    pub fn bone_lengths(&self, frame: usize) -> Vec<f64> {
        self.skeleton
            .joints()
            .iter()
            .enumerate()
            .map(|(j, joint)| match joint.parent {
                Some(p) => (self.position(frame, j) - self.position(frame, p)).norm(),
                None => 0.0,
            })
            .collect()
    }

    /// The same motion at another frame rate: lerp positions, slerp orientations.
    pub fn resample(&self, fps: Fps) -> Self {
        let plan = ResamplePlan::new(self.frames(), self.fps, fps);
        let n = self.skeleton.len();
        let confidence = self.confidence.as_ref().map(|c| {
            let wide: Vec<f64> = c.iter().map(|&x| f64::from(x)).collect();
            plan.lerp_scalars(&wide, n).into_iter().map(|x| x as f32).collect()
        });
        Self {
            skeleton: self.skeleton.clone(),
            fps,
            positions: plan.lerp_vectors(&self.positions, n),
            orientations: plan.slerp(&self.orientations, n),
            confidence,
        }
    }
}
