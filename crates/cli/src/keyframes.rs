//! Robot clips authored as keyframes (the demo's built-in inputs): a TOML list of timed poses,
//! joined by minimum-jerk interpolation.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::Deserialize;
use understudy_motion::{Fps, RobotMotion};
use understudy_robot::Robot;

use crate::failure::Failure;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyframeClip {
    pub robot: String,
    pub fps: f64,
    pub keys: Vec<Key>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    pub time_secs: f64,
    /// Joint name → offset from the default pose, radians.
    #[serde(default)]
    pub joints: BTreeMap<String, f64>,
}

/// Minimum-jerk blend `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`: zero velocity and acceleration at both ends.
fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

impl KeyframeClip {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, Failure> {
        let clip: Self =
            toml::from_str(text).map_err(|e| Failure::new(format!("{origin}: {e}"), "see examples/g1_wave.toml"))?;
        if clip.keys.len() < 2 || clip.keys.windows(2).any(|w| w[1].time_secs <= w[0].time_secs) {
            return Err(Failure::new(
                format!("{origin}: keys must be at least two, in increasing time"),
                "order the [[keys]] by time_secs",
            ));
        }
        Ok(clip)
    }

    /// Samples the clip at its frame rate on `robot`, the root standing still at the default pose.
    pub fn sample(&self, robot: &Robot) -> Result<RobotMotion, Failure> {
        let default = robot.default_joint_pos();
        let poses: Vec<Vec<f64>> = self
            .keys
            .iter()
            .map(|key| {
                let mut pose = default.clone();
                for (name, offset) in &key.joints {
                    let index = robot.joints().iter().position(|j| &j.name == name).ok_or_else(|| {
                        Failure::new(
                            format!("keyframe names unknown joint `{name}`"),
                            format!("joints of {}: see `understudy robot show`", robot.name()),
                        )
                    })?;
                    pose[index] += offset;
                }
                Ok(pose)
            })
            .collect::<Result<_, Failure>>()?;
        let fps = Fps::new(self.fps).map_err(|e| Failure::new(e.to_string(), "fps must be positive"))?;
        let end = self.keys.last().map_or(0.0, |k| k.time_secs);
        let frames = (end * self.fps).round() as usize + 1;
        let mut joint_pos = Vec::with_capacity(frames * default.len());
        for frame in 0..frames {
            let time = frame as f64 / self.fps;
            let segment = self.keys.windows(2).position(|w| time <= w[1].time_secs).unwrap_or(self.keys.len() - 2);
            let (a, b) = (&self.keys[segment], &self.keys[segment + 1]);
            let s = minimum_jerk((time - a.time_secs) / (b.time_secs - a.time_secs));
            joint_pos.extend(poses[segment].iter().zip(&poses[segment + 1]).map(|(x, y)| x + s * (y - x)));
        }
        let names: Arc<[String]> = robot.joint_names().clone();
        RobotMotion::new(
            fps,
            names,
            vec![robot.default_root_pos(); frames],
            vec![robot.default_root_quat(); frames],
            joint_pos,
        )
        .map_err(|e| Failure::new(e.to_string(), "the keyframes produce an invalid motion"))
    }
}

#[cfg(test)]
mod tests {
    use super::minimum_jerk;

    #[test]
    fn minimum_jerk_is_smooth_at_both_ends() {
        assert_eq!(minimum_jerk(0.0), 0.0);
        assert_eq!(minimum_jerk(1.0), 1.0);
        assert!((minimum_jerk(0.5) - 0.5).abs() < 1e-12);
        let h = 1e-5;
        assert!((minimum_jerk(h) - minimum_jerk(0.0)) / h < 1e-6);
        assert!((minimum_jerk(1.0) - minimum_jerk(1.0 - h)) / h < 1e-6);
    }
}
