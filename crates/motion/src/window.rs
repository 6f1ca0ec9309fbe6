//! Parts of a motion by time: the frames between two instants, as stitching and `convert` cut them.

use std::ops::RangeInclusive;

use crate::{Fps, HumanMotion, MotionError, RobotMotion};

/// Frames closer than this fraction of a frame to the clip's end still count as inside it (a
/// duration printed with three decimals).
const END_SLACK_SECS: f64 = 1e-9;

/// The frames of a `frames`-long clip at `fps` from `from_secs` to `to_secs`, both rounded to the
/// nearest frame and both kept. `to_secs` may be the clip's duration; it must lie after `from_secs`.
pub fn frames_between(
    fps: Fps,
    frames: usize,
    from_secs: f64,
    to_secs: f64,
) -> Result<RangeInclusive<usize>, MotionError> {
    let duration_secs = frames.saturating_sub(1) as f64 / fps.get();
    let inside = |t: f64| t.is_finite() && (0.0..=duration_secs + END_SLACK_SECS).contains(&t);
    if frames == 0 || !inside(from_secs) || !inside(to_secs) || to_secs <= from_secs {
        return Err(MotionError::BadWindow { from_secs, to_secs, duration_secs });
    }
    let first = (from_secs * fps.get()).round() as usize;
    let last = ((to_secs * fps.get()).round() as usize).min(frames - 1);
    if last <= first {
        return Err(MotionError::BadWindow { from_secs, to_secs, duration_secs });
    }
    Ok(first..=last)
}

impl RobotMotion {
    /// The part from `from_secs` to `to_secs` ([`frames_between`]).
    pub fn window(&self, from_secs: f64, to_secs: f64) -> Result<Self, MotionError> {
        let range = frames_between(self.fps(), self.frames(), from_secs, to_secs)?;
        let n = self.joint_count();
        let joints = &self.joint_pos()[range.start() * n..(range.end() + 1) * n];
        Self::new(
            self.fps(),
            self.joint_names().clone(),
            self.root_pos()[range.clone()].to_vec(),
            self.root_quat()[range].to_vec(),
            joints.to_vec(),
        )
    }
}

impl HumanMotion {
    /// The part from `from_secs` to `to_secs` ([`frames_between`]), confidences included.
    pub fn window(&self, from_secs: f64, to_secs: f64) -> Result<Self, MotionError> {
        let range = frames_between(self.fps(), self.frames(), from_secs, to_secs)?;
        let n = self.skeleton().len();
        let values = range.start() * n..(range.end() + 1) * n;
        Self::new(
            self.skeleton().clone(),
            self.fps(),
            self.positions()[values.clone()].to_vec(),
            self.orientations()[values.clone()].to_vec(),
            self.confidence().map(|c| c[values].to_vec()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Quat, Vec3};

    fn ramp(frames: usize) -> RobotMotion {
        let fps = Fps::new(50.0).unwrap();
        let names: std::sync::Arc<[String]> = vec!["a".to_owned(), "b".to_owned()].into();
        let root = (0..frames).map(|t| Vec3::new(t as f64, 0.0, 0.8)).collect();
        let joints = (0..frames).flat_map(|t| [t as f64, -(t as f64)]).collect();
        RobotMotion::new(fps, names, root, vec![Quat::identity(); frames], joints).unwrap()
    }

    #[test]
    fn a_window_keeps_both_ends_rounded_to_frames() {
        let motion = ramp(401); // 8 s at 50 fps
        let part = motion.window(1.0, 3.011).unwrap();
        assert_eq!(part.frames(), 102); // frames 50 ..= 151
        assert_eq!(part.root_pos()[0].x, 50.0);
        assert_eq!(part.joint_pos_at(101), &[151.0, -151.0]);
        // The clip's duration is its last frame.
        assert_eq!(motion.window(0.0, 8.0).unwrap(), motion);
    }

    #[test]
    fn windows_outside_the_clip_or_backwards_are_errors_naming_the_duration() {
        let motion = ramp(101); // 2 s
        for (from, to) in [(-0.1, 1.0), (0.0, 2.5), (1.0, 1.0), (1.5, 0.5), (0.0, f64::NAN), (1.0, 1.005)] {
            let error = motion.window(from, to).unwrap_err();
            assert!(
                matches!(error, MotionError::BadWindow { duration_secs, .. } if duration_secs == 2.0),
                "{from} … {to}"
            );
        }
    }
}
