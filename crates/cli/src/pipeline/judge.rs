//! Which clips a policy should learn from. The seed paper judged its generated videos by eye; here
//! each clip is measured — the human motion against human limits, the video against how much of it
//! shows the person, the robot motion against what the G1 can do — and every rejection names the
//! measurement, its value and the limit, so a user can see why and loosen a limit knowingly.

use serde::{Deserialize, Serialize};
use understudy_motion::HumanMotion;
use understudy_retarget::QualityReport;
use understudy_vision::PlausibilityReport;

/// The limits, in the `[judge]` section of the tasks file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JudgeLimits {
    /// Pelvis speed frame to frame; a sprinter peaks near 10 m/s, so more is a tracking jump.
    pub max_root_speed_m_per_sec: f64,
    /// Any joint frame to frame; a baseball pitch's hand peaks near 25 m/s.
    pub max_joint_speed_m_per_sec: f64,
    /// Shortest usable clip.
    pub min_duration_secs: f64,
    /// Share of video frames the person must be found on.
    pub min_person_fraction: f64,
    /// Longest run of frames without the person that may be interpolated.
    pub max_gap_secs: f64,
    /// Mean distance between the human's keypoints and the robot's after retargeting (scaled).
    pub max_keypoint_error_m: f64,
    /// Deepest foot or body below the floor.
    pub max_penetration_m: f64,
    /// Share of frames with a self-collision.
    pub max_self_collision_fraction: f64,
    /// Median horizontal speed of a foot that should be planted.
    pub max_foot_slide_m_per_sec: f64,
}

impl Default for JudgeLimits {
    fn default() -> Self {
        Self {
            max_root_speed_m_per_sec: understudy_vision::extract::MAX_ROOT_SPEED_M_PER_S,
            max_joint_speed_m_per_sec: understudy_vision::extract::MAX_JOINT_SPEED_M_PER_S,
            min_duration_secs: 1.0,
            min_person_fraction: 0.8,
            max_gap_secs: 1.0,
            max_keypoint_error_m: 0.12,
            max_penetration_m: 0.03,
            max_self_collision_fraction: 0.1,
            max_foot_slide_m_per_sec: 0.3,
        }
    }
}

/// The fastest pelvis and joint of a human motion, frame to frame (a one-frame jump shows at its
/// full size, where a central difference would halve it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HumanSpeeds {
    pub root_m_per_sec: f64,
    pub root_frame: usize,
    pub joint_m_per_sec: f64,
    pub joint: String,
    pub joint_frame: usize,
}

pub fn human_speeds(motion: &HumanMotion) -> HumanSpeeds {
    let fps = motion.fps().get();
    let mut out =
        HumanSpeeds { root_m_per_sec: 0.0, root_frame: 0, joint_m_per_sec: 0.0, joint: String::new(), joint_frame: 0 };
    let mut fastest = 0;
    for t in 1..motion.frames() {
        for j in 0..motion.skeleton().len() {
            let speed = (motion.position(t, j) - motion.position(t - 1, j)).norm() * fps;
            if j == 0 && speed > out.root_m_per_sec {
                (out.root_m_per_sec, out.root_frame) = (speed, t);
            }
            if speed > out.joint_m_per_sec {
                (out.joint_m_per_sec, out.joint_frame, fastest) = (speed, t, j);
            }
        }
    }
    out.joint = motion.skeleton().joints().get(fastest).map(|j| j.name.clone()).unwrap_or_default();
    out
}

/// The reasons to reject a clip (none: keep it), from what was measured of it.
pub fn judge(
    limits: &JudgeLimits,
    duration_secs: f64,
    speeds: &HumanSpeeds,
    video: Option<&PlausibilityReport>,
    robot: Option<&QualityReport>,
) -> Vec<String> {
    let mut reasons = Vec::new();
    if duration_secs < limits.min_duration_secs {
        reasons.push(format!("{duration_secs:.2} s long (shortest usable: {} s)", limits.min_duration_secs));
    }
    if speeds.root_m_per_sec > limits.max_root_speed_m_per_sec {
        reasons.push(format!(
            "pelvis moves {:.1} m/s at frame {} (human limit {} m/s): a tracking jump",
            speeds.root_m_per_sec, speeds.root_frame, limits.max_root_speed_m_per_sec
        ));
    }
    if speeds.joint_m_per_sec > limits.max_joint_speed_m_per_sec {
        reasons.push(format!(
            "{} moves {:.1} m/s at frame {} (human limit {} m/s)",
            speeds.joint, speeds.joint_m_per_sec, speeds.joint_frame, limits.max_joint_speed_m_per_sec
        ));
    }
    if let Some(v) = video {
        if v.person_fraction < limits.min_person_fraction {
            reasons.push(format!(
                "the person is found on {:.0} % of frames (at least {:.0} %)",
                100.0 * v.person_fraction,
                100.0 * limits.min_person_fraction
            ));
        }
        if v.longest_gap_secs > limits.max_gap_secs {
            reasons.push(format!("{:.2} s without the person (at most {} s)", v.longest_gap_secs, limits.max_gap_secs));
        }
    }
    if let Some(q) = robot {
        if q.keypoint_error_mean_m > limits.max_keypoint_error_m {
            reasons.push(format!(
                "the robot misses the human's keypoints by {:.3} m on average (at most {} m)",
                q.keypoint_error_mean_m, limits.max_keypoint_error_m
            ));
        }
        if q.penetration_m > limits.max_penetration_m {
            reasons.push(format!(
                "the robot goes {:.3} m into the floor (at most {} m)",
                q.penetration_m, limits.max_penetration_m
            ));
        }
        let colliding = q.self_collisions.iter().map(|c| c.frames).max().unwrap_or(0);
        let fraction = colliding as f64 / q.frames.max(1) as f64;
        if fraction > limits.max_self_collision_fraction {
            let pair =
                q.self_collisions.iter().max_by_key(|c| c.frames).map(|c| c.bodies.join("–")).unwrap_or_default();
            reasons.push(format!(
                "{pair} collide on {:.0} % of frames (at most {:.0} %)",
                100.0 * fraction,
                100.0 * limits.max_self_collision_fraction
            ));
        }
        if q.feet.foot_slide_median_m_per_sec > limits.max_foot_slide_m_per_sec {
            reasons.push(format!(
                "planted feet slide {:.2} m/s (at most {} m/s)",
                q.feet.foot_slide_median_m_per_sec, limits.max_foot_slide_m_per_sec
            ));
        }
    }
    reasons
}

#[cfg(test)]
mod tests {
    use super::*;
    use understudy_motion::{Fps, Quat, Skeleton, SkeletonJoint, Vec3};

    fn two_joints(jump_at: usize) -> HumanMotion {
        let skeleton = Skeleton::new(vec![
            SkeletonJoint { name: "Hips".into(), parent: None, rest_offset: Vec3::zeros(), is_end_site: false },
            SkeletonJoint { name: "Head".into(), parent: Some(0), rest_offset: Vec3::z(), is_end_site: false },
        ])
        .unwrap();
        let mut positions = Vec::new();
        for t in 0..10 {
            let root = if t == jump_at { Vec3::new(0.0, 0.5, 1.0) } else { Vec3::new(0.01 * t as f64, 0.0, 1.0) };
            positions.extend([root, root + Vec3::z()]);
        }
        HumanMotion::new(skeleton, Fps::new(30.0).unwrap(), positions, vec![Quat::identity(); 20], None).unwrap()
    }

    #[test]
    fn a_one_frame_jump_is_measured_whole_and_named() {
        let speeds = human_speeds(&two_joints(5));
        // Back from the jump, frame 5 (y 0.5) to 6 (x 0.06): √(0.06² + 0.5²) · 30.
        let expected = (0.06f64.powi(2) + 0.25).sqrt() * 30.0;
        assert!((speeds.root_m_per_sec - expected).abs() < 1e-9, "{speeds:?}");
        assert_eq!(speeds.root_frame, 6);
        let reasons = judge(&JudgeLimits::default(), 0.3, &speeds, None, None);
        assert_eq!(reasons.len(), 2, "{reasons:?}");
        assert!(reasons[0].contains("0.30 s long"));
        assert!(reasons[1].contains("pelvis moves 15.1 m/s at frame 6 (human limit 10 m/s)"), "{}", reasons[1]);
        let strict = JudgeLimits { max_joint_speed_m_per_sec: 12.0, ..JudgeLimits::default() };
        let reasons = judge(&strict, 2.0, &speeds, None, None);
        assert_eq!(reasons.len(), 2, "{reasons:?}");
        assert!(reasons[1].contains("Hips moves 15.1 m/s at frame 6 (human limit 12 m/s)"), "{}", reasons[1]);
        let calm = human_speeds(&two_joints(99));
        assert!((calm.root_m_per_sec - 0.3).abs() < 1e-9);
        assert!(judge(&JudgeLimits::default(), 2.0, &calm, None, None).is_empty());
    }
}
