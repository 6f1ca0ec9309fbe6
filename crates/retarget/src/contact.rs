//! Foot contacts, found on the scaled human targets and then enforced: while a contact point (a
//! foot's ankle or toe keypoint) is down, its target stays where it landed (no sliding) at the
//! height it has when the robot's foot is flat on the floor (no floating). Heel and toe are
//! separate points, so a heel strike or a toe-off locks only the part on the ground.
//!
//! Detection (per point, per frame): the point is down when it is within
//! [`ContactConfig::height_m`] of its low level over the clip and moves slower than
//! [`ContactConfig::speed_m_per_sec`] horizontally, for at least
//! [`ContactConfig::min_duration_secs`]. Locking: see [`ContactConfig::max_drift_m`]; the change
//! is blended in and out over [`ContactConfig::blend_secs`].

use serde::Deserialize;
use understudy_motion::{Vec3, true_runs};

/// Settings, as data (`[contact]` in a retarget map).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// Height above the keypoint's low level (metres) under which the foot may be down.
    #[serde(default = "ContactConfig::default_height")]
    pub height_m: f64,
    /// Horizontal speed (m/s) under which the foot may be down.
    #[serde(default = "ContactConfig::default_speed")]
    pub speed_m_per_sec: f64,
    /// Shorter touches are ignored.
    #[serde(default = "ContactConfig::default_min_duration")]
    pub min_duration_secs: f64,
    /// Time over which a lock fades in before a contact and out after it.
    #[serde(default = "ContactConfig::default_blend")]
    pub blend_secs: f64,
    /// Foot target weights are multiplied by this while locked.
    #[serde(default = "ContactConfig::default_weight_gain")]
    pub locked_weight_gain: f64,
    /// During a contact the locked foot stays put while the human foot wanders less than this
    /// (metres, horizontally) from it, and is dragged along at this distance when it wanders
    /// farther: tracking jitter is removed, a real pivot or shuffle is kept.
    #[serde(default = "ContactConfig::default_max_drift")]
    pub max_drift_m: f64,
    /// A collision geometry deeper than this (metres) below the floor after a frame's IK stages
    /// is lifted out by the IK itself: the limb is pushed up and the rest of the body stays where
    /// it tracks (a hand under a body lying down). Shallower penetrations, and all of them with
    /// `inf`, are taken out by lifting the whole robot for that frame. Above the feet's contact
    /// noise, so a locked foot is not pushed around.
    #[serde(default = "ContactConfig::default_floor_tolerance")]
    pub floor_tolerance_m: f64,
}

impl ContactConfig {
    fn default_height() -> f64 {
        0.03
    }
    fn default_speed() -> f64 {
        0.35
    }
    fn default_min_duration() -> f64 {
        0.1
    }
    fn default_blend() -> f64 {
        0.1
    }
    fn default_weight_gain() -> f64 {
        30.0
    }
    fn default_max_drift() -> f64 {
        0.08
    }
    fn default_floor_tolerance() -> f64 {
        0.005
    }
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            height_m: Self::default_height(),
            speed_m_per_sec: Self::default_speed(),
            min_duration_secs: Self::default_min_duration(),
            blend_secs: Self::default_blend(),
            locked_weight_gain: Self::default_weight_gain(),
            max_drift_m: Self::default_max_drift(),
            floor_tolerance_m: Self::default_floor_tolerance(),
        }
    }
}

/// A keypoint that touches the floor, and its height when the robot's foot is flat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    pub keypoint: usize,
    pub flat_height_m: f64,
}

fn low_level(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 20).copied().unwrap_or(0.0)
}

/// Contact flags per frame for `point`, from targets laid out `frames × keypoints`.
pub fn detect(
    targets: &[Vec3],
    keypoints: usize,
    point: ContactPoint,
    dt_secs: f64,
    config: &ContactConfig,
) -> Vec<bool> {
    let frames = targets.len() / keypoints;
    let at = |t: usize| targets[t * keypoints + point.keypoint];
    let mut z: Vec<f64> = (0..frames).map(|t| at(t).z).collect();
    let low = low_level(&mut z);
    let mut down: Vec<bool> = (0..frames)
        .map(|t| {
            let (a, b) = (t.saturating_sub(1), (t + 1).min(frames - 1));
            let span = (b - a).max(1) as f64 * dt_secs;
            let velocity = (at(b) - at(a)) / span;
            at(t).z - low < config.height_m && velocity.xy().norm() < config.speed_m_per_sec
        })
        .collect();
    // Drop touches shorter than the minimum duration.
    let min_frames = (config.min_duration_secs / dt_secs).ceil() as usize;
    let short: Vec<std::ops::Range<usize>> = true_runs(&down).filter(|run| run.len() < min_frames).collect();
    for run in short {
        down[run].iter_mut().for_each(|d| *d = false);
    }
    down
}

/// Moves the point's targets to their locked positions during contacts (blended at the ends) and
/// returns the lock strength per frame (1 during a contact, fading to 0 over the blend).
pub fn lock(
    targets: &mut [Vec3],
    keypoints: usize,
    point: ContactPoint,
    down: &[bool],
    dt_secs: f64,
    config: &ContactConfig,
) -> Vec<f64> {
    let frames = down.len();
    let blend = ((config.blend_secs / dt_secs).round() as usize).max(1);
    let mut strength = vec![0.0; frames];
    let index = |t: usize| t * keypoints + point.keypoint;
    for std::ops::Range { start, end } in true_runs(down) {
        // The lock starts where the point lands and is dragged only beyond the allowance.
        let mut anchor = targets[index(start)];
        let mut shift = vec![Vec3::zeros(); end - start];
        for (f, s) in (start..end).zip(shift.iter_mut()) {
            let human = targets[index(f)];
            let offset = Vec3::new(anchor.x - human.x, anchor.y - human.y, 0.0);
            let distance = offset.norm();
            if distance > config.max_drift_m {
                anchor = human + offset * (config.max_drift_m / distance);
            }
            *s = Vec3::new(anchor.x - human.x, anchor.y - human.y, 0.0);
        }
        let lo = start.saturating_sub(blend);
        let hi = (end + blend).min(frames);
        for f in lo..hi {
            let s = if f < start {
                1.0 - (start - f) as f64 / (blend + 1) as f64
            } else if f >= end {
                1.0 - (f + 1 - end) as f64 / (blend + 1) as f64
            } else {
                1.0
            };
            if s <= strength[f] {
                continue;
            }
            strength[f] = s;
            // Outside the contact the shift of its nearest frame fades out with the blend.
            let shift = shift[f.clamp(start, end - 1) - start];
            let target = &mut targets[index(f)];
            let goal = Vec3::new(target.x + shift.x, target.y + shift.y, point.flat_height_m);
            *target += (goal - *target) * s;
        }
    }
    strength
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One keypoint: it creeps 1 mm per frame on the ground for 20 frames (tracking jitter), then
    /// lifts and moves fast.
    fn clip() -> Vec<Vec3> {
        (0..40)
            .map(|t| {
                if t < 20 {
                    Vec3::new(0.001 * t as f64, 0.0, 0.08)
                } else {
                    Vec3::new(0.02 + 0.05 * (t - 20) as f64, 0.0, 0.08 + 0.02 * (t - 19) as f64)
                }
            })
            .collect()
    }

    const POINT: ContactPoint = ContactPoint { keypoint: 0, flat_height_m: 0.07 };

    #[test]
    fn finds_the_stance_and_locks_it_on_the_floor() {
        let config = ContactConfig::default();
        let mut targets = clip();
        let down = detect(&targets, 1, POINT, 1.0 / 30.0, &config);
        assert!(down[..20].iter().all(|d| *d), "{down:?}");
        assert!(down[22..].iter().all(|d| !*d), "{down:?}");
        let strength = lock(&mut targets, 1, POINT, &down, 1.0 / 30.0, &config);
        assert!(strength[..20].iter().all(|s| *s == 1.0));
        // Locked: every stance frame at the landing place, at the robot's flat height.
        for target in &targets[..20] {
            assert!(target.x.abs() < 1e-12 && (target.z - 0.07).abs() < 1e-12, "{target}");
        }
        // Blended out: partly moved on the first frame after the contact, untouched later.
        assert!(strength[20] > 0.0 && strength[20] < 1.0);
        assert_eq!(strength[30], 0.0);
    }

    #[test]
    fn a_point_that_slides_away_is_dragged_at_the_allowance() {
        // 1 cm per frame for 20 frames: the lock holds within the allowance, then follows at it.
        let config = ContactConfig::default();
        let mut targets: Vec<Vec3> = (0..20).map(|t| Vec3::new(0.01 * t as f64, 0.0, 0.08)).collect();
        lock(&mut targets, 1, POINT, &[true; 20], 1.0 / 30.0, &config);
        assert!(targets[3].x.abs() < 1e-12, "held while within the allowance");
        assert!((targets[19].x - (0.19 - config.max_drift_m)).abs() < 1e-12, "{}", targets[19].x);
    }
}
