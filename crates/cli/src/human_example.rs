//! Human clips the project authors (no mocap copied): keyframes in a TOML file
//! (`examples/human/*.toml`) on a person of average proportions, joined by minimum-jerk blends.
//! Joint names follow LAFAN1, so a written clip is read back as any mocap file would be.
//!
//! A key gives, per joint, a rotation vector in degrees (`[x, y, z]`, in the parent's frame: x
//! forward, y left, z up); joints a key leaves out are at rest. `root` adds metres to the pelvis.
//! With `plant_feet`, the pelvis is moved each frame so the feet stay where they started (a squat
//! lowers the body instead of lifting the feet), before `root` is added.

use std::collections::BTreeMap;

use serde::Deserialize;
use understudy_motion::{Fps, HumanMotion, Quat, Skeleton, SkeletonJoint, Vec3};

use crate::failure::Failure;

/// (name, parent, rest offset in metres: Z-up, x forward, y left), proportions after Winter's
/// anthropometric tables for a 1.75 m adult. The elbows rest bent 10° forward, as relaxed arms
/// hang: a perfectly straight arm makes shoulder, elbow and wrist collinear, which leaves the
/// hand frame built from them undefined and twists the retargeted shoulder to its yaw limit.
const JOINTS: &[(&str, Option<usize>, [f64; 3])] = &[
    ("Hips", None, [0.0, 0.0, 0.95]),
    ("LeftUpLeg", Some(0), [0.0, 0.09, -0.06]),
    ("LeftLeg", Some(1), [0.0, 0.0, -0.43]),
    ("LeftFoot", Some(2), [0.0, 0.0, -0.41]),
    ("LeftToe", Some(3), [0.14, 0.0, -0.05]),
    ("RightUpLeg", Some(0), [0.0, -0.09, -0.06]),
    ("RightLeg", Some(5), [0.0, 0.0, -0.43]),
    ("RightFoot", Some(6), [0.0, 0.0, -0.41]),
    ("RightToe", Some(7), [0.14, 0.0, -0.05]),
    ("Spine", Some(0), [0.0, 0.0, 0.10]),
    ("Spine1", Some(9), [0.0, 0.0, 0.12]),
    ("Spine2", Some(10), [0.0, 0.0, 0.12]),
    ("Neck", Some(11), [0.0, 0.0, 0.16]),
    ("Head", Some(12), [0.0, 0.0, 0.10]),
    ("LeftShoulder", Some(11), [0.0, 0.04, 0.12]),
    ("LeftArm", Some(14), [0.0, 0.14, 0.0]),
    ("LeftForeArm", Some(15), [0.0, 0.0, -0.29]),
    ("LeftHand", Some(16), [0.043, 0.0, -0.246]),
    ("RightShoulder", Some(11), [0.0, -0.04, 0.12]),
    ("RightArm", Some(18), [0.0, -0.14, 0.0]),
    ("RightForeArm", Some(19), [0.0, 0.0, -0.29]),
    ("RightHand", Some(20), [0.043, 0.0, -0.246]),
];

const FOOT_JOINTS: [&str; 4] = ["LeftFoot", "LeftToe", "RightFoot", "RightToe"];

/// The built-in clips: (file name, text).
pub const BUILT_IN: &[(&str, &str)] = &[
    ("wave_a.toml", include_str!("../../../examples/human/wave_a.toml")),
    ("wave_b.toml", include_str!("../../../examples/human/wave_b.toml")),
    ("wave_glitch.toml", include_str!("../../../examples/human/wave_glitch.toml")),
    ("squat_a.toml", include_str!("../../../examples/human/squat_a.toml")),
    ("squat_b.toml", include_str!("../../../examples/human/squat_b.toml")),
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanKeyframes {
    pub fps: f64,
    #[serde(default)]
    pub plant_feet: bool,
    pub key: Vec<HumanKey>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanKey {
    pub time_secs: f64,
    /// Joint name → rotation vector, degrees.
    #[serde(default)]
    pub joints: BTreeMap<String, [f64; 3]>,
    /// Pelvis offset, metres.
    #[serde(default)]
    pub root: [f64; 3],
}

/// `x + s (y − x)` per component.
fn lerp(x: [f64; 3], y: [f64; 3], s: f64) -> [f64; 3] {
    [0, 1, 2].map(|k| x[k] + s * (y[k] - x[k]))
}

impl HumanKey {
    /// The key's rotation vector for `joint` (degrees); joints it leaves out are at rest.
    fn rotation(&self, joint: &str) -> [f64; 3] {
        self.joints.get(joint).copied().unwrap_or([0.0; 3])
    }
}

/// Minimum-jerk blend `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`: zero velocity and acceleration at both ends.
fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

impl HumanKeyframes {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, Failure> {
        let hint = "see examples/human/wave_a.toml: fps, optional plant_feet, and [[key]] entries with time_secs, joints = { Name = [x, y, z] degrees }, root = [x, y, z] metres";
        let clip: Self = toml::from_str(text).map_err(|e| Failure::new(format!("{origin}: {e}"), hint))?;
        if !(clip.fps.is_finite() && clip.fps > 0.0) {
            return Err(Failure::new(format!("{origin}: fps must be positive"), hint));
        }
        if clip.key.len() < 2 || clip.key.windows(2).any(|w| w[1].time_secs <= w[0].time_secs) {
            return Err(Failure::new(format!("{origin}: needs two or more keys with increasing time_secs"), hint));
        }
        for (i, key) in clip.key.iter().enumerate() {
            if let Some(name) = key.joints.keys().find(|n| !JOINTS.iter().any(|j| j.0 == n.as_str())) {
                let names: Vec<&str> = JOINTS.iter().map(|j| j.0).collect();
                return Err(Failure::new(
                    format!("{origin}: key {} names `{name}`, not a joint of the authored skeleton", i + 1),
                    format!("joints are {}", names.join(", ")),
                ));
            }
        }
        Ok(clip)
    }

    /// The keys around `t` and the minimum-jerk blend between them.
    fn blend(&self, t: f64) -> (&HumanKey, &HumanKey, f64) {
        let i = self.key.partition_point(|k| k.time_secs <= t).clamp(1, self.key.len() - 1);
        let (a, b) = (&self.key[i - 1], &self.key[i]);
        (a, b, minimum_jerk((t - a.time_secs) / (b.time_secs - a.time_secs)))
    }

    /// The joint's rotation vector (degrees) and the pelvis offset at `t`, blended between keys.
    #[cfg(test)]
    fn at(&self, t: f64, joint: &str) -> ([f64; 3], [f64; 3]) {
        let (a, b, s) = self.blend(t);
        (lerp(a.rotation(joint), b.rotation(joint), s), lerp(a.root, b.root, s))
    }

    pub fn sample(&self) -> Result<HumanMotion, Failure> {
        let bug = |e: understudy_motion::MotionError| Failure::new(e.to_string(), "this is a bug in understudy");
        let skeleton = Skeleton::new(
            JOINTS
                .iter()
                .map(|(name, parent, offset)| SkeletonJoint {
                    name: (*name).to_owned(),
                    parent: *parent,
                    rest_offset: Vec3::from(*offset),
                    is_end_site: false,
                })
                .collect(),
        )
        .map_err(bug)?;
        let (start, end) = (self.key[0].time_secs, self.key[self.key.len() - 1].time_secs);
        let frames = ((end - start) * self.fps).round() as usize + 1;
        let feet: Vec<usize> = FOOT_JOINTS.iter().filter_map(|f| JOINTS.iter().position(|j| j.0 == *f)).collect();
        let mut positions = Vec::with_capacity(frames * JOINTS.len());
        let mut orientations = Vec::with_capacity(frames * JOINTS.len());
        let mut planted: Option<Vec3> = None;
        for frame in 0..frames {
            let (a, b, s) = self.blend(start + frame as f64 / self.fps);
            // Forward kinematics straight into the output: this frame's joints start at `base`.
            let base = positions.len();
            for (name, parent, offset) in JOINTS {
                let degrees = lerp(a.rotation(name), b.rotation(name), s);
                let local = Quat::from_scaled_axis(Vec3::from(degrees.map(f64::to_radians)));
                let (pos, rot) = match parent {
                    Some(p) => {
                        let (parent_pos, parent_rot) = (positions[base + p], orientations[base + p]);
                        (parent_pos + parent_rot * Vec3::from(*offset), parent_rot * local)
                    }
                    None => (Vec3::from(*offset), local),
                };
                positions.push(pos);
                orientations.push(rot);
            }
            let mut shift = Vec3::from(lerp(a.root, b.root, s));
            if self.plant_feet {
                let feet_now = feet.iter().map(|&j| positions[base + j]).sum::<Vec3>() / feet.len() as f64;
                let first = *planted.get_or_insert(feet_now);
                shift += first - feet_now;
            }
            positions[base..].iter_mut().for_each(|p| *p += shift);
        }
        HumanMotion::new(skeleton, Fps::new(self.fps).map_err(bug)?, positions, orientations, None).map_err(bug)
    }
}

/// The demo's first clip: a wave with the right hand.
pub fn wave() -> Result<HumanMotion, Failure> {
    HumanKeyframes::from_toml(BUILT_IN[0].1, "examples/human/wave_a.toml")?.sample()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_blend_with_minimum_jerk_and_feet_stay_planted() {
        let text = "fps = 10\nplant_feet = true\n[[key]]\ntime_secs = 0\n[[key]]\ntime_secs = 1\njoints = { LeftUpLeg = [0, -60, 0], LeftLeg = [0, 60, 0], RightUpLeg = [0, -60, 0], RightLeg = [0, 60, 0] }\n";
        let clip = HumanKeyframes::from_toml(text, "squat.toml").unwrap();
        let motion = clip.sample().unwrap();
        assert_eq!(motion.frames(), 11);
        let foot = 3;
        let hips = 0;
        // Halfway the blend is exactly half (minimum jerk is symmetric).
        let (mid, _) = clip.at(0.5, "LeftLeg");
        assert!((mid[1] - 30.0).abs() < 1e-12);
        // Thigh 60° forward, shank back to vertical: the pelvis drops 0.43 (1 − cos 60°) and
        // moves back 0.43 sin 60°, while the feet stay put.
        let drop = motion.position(0, hips).z - motion.position(10, hips).z;
        assert!((drop - 0.43 * 0.5).abs() < 1e-9, "{drop}");
        assert!((motion.position(10, foot) - motion.position(0, foot)).norm() < 1e-9);
        assert!(
            (motion.position(0, hips).x - motion.position(10, hips).x - 0.43 * 60f64.to_radians().sin()).abs() < 1e-9
        );
    }

    #[test]
    fn bad_clips_name_the_problem() {
        let err = HumanKeyframes::from_toml("fps = 30\n[[key]]\ntime_secs = 0\n", "one.toml").unwrap_err();
        assert!(err.message.contains("two or more keys"), "{}", err.message);
        let err = HumanKeyframes::from_toml(
            "fps = 30\n[[key]]\ntime_secs = 0\njoints = { Elbow = [1, 0, 0] }\n[[key]]\ntime_secs = 1\n",
            "bad.toml",
        )
        .unwrap_err();
        assert!(err.message.contains("key 1 names `Elbow`"), "{}", err.message);
        assert!(err.hint.contains("RightForeArm"));
    }

    #[test]
    fn every_built_in_clip_samples() {
        for (name, text) in BUILT_IN {
            let motion = HumanKeyframes::from_toml(text, name).unwrap().sample().unwrap();
            assert!(motion.duration_secs() > 2.0, "{name}");
        }
    }
}
