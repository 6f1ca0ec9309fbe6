//! How physically plausible a robot motion is, whoever made it: joint limits, speed and
//! acceleration, floor penetration, foot float and slide while down, self-collision. The same
//! measures as the retargeter's own report ([`crate::QualityReport`]), but needing only the motion:
//! feet are found down from the robot's own foot points (low and slow, as
//! [`crate::contact::detect`] finds them on human targets), so a motion from GMR or any other tool
//! is measured exactly as understudy's own.

use serde::{Deserialize, Serialize};
use understudy_motion::{RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::RetargetMap;
use crate::contact;

/// Percentile reported as "p99".
const HIGH_PERCENTILE: f64 = 0.99;

/// The joint-space measures of a motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointStats {
    /// Smallest distance of any joint to its range limits over the clip (negative: outside), and
    /// which joint.
    pub joint_limit_margin_rad: f64,
    pub tightest_joint: String,
    pub max_joint_speed_rad_per_sec: f64,
    pub p99_joint_speed_rad_per_sec: f64,
    /// Largest speed as a fraction of that joint's velocity limit.
    pub max_speed_to_limit: f64,
    pub max_joint_acc_rad_per_sec2: f64,
    pub p99_joint_acc_rad_per_sec2: f64,
}

impl JointStats {
    /// Finite differences of `motion`'s joint positions against `robot`'s limits.
    pub fn of(robot: &Robot, motion: &RobotMotion) -> Self {
        let frames = motion.frames();
        let dt = motion.fps().frame_time_secs();
        let mut margin = f64::INFINITY;
        let mut tightest = String::new();
        let mut speeds = Vec::new();
        let mut accelerations = Vec::new();
        let mut speed_ratio: f64 = 0.0;
        for t in 0..frames {
            let q = motion.joint_pos_at(t);
            for (j, joint) in robot.joints().iter().enumerate() {
                let m = -joint.limit_excess(q[j]);
                if m < margin {
                    margin = m;
                    tightest = joint.name.clone();
                }
                if t == 0 {
                    continue;
                }
                let v = (q[j] - motion.joint_pos_at(t - 1)[j]) / dt;
                speeds.push(v.abs());
                speed_ratio = speed_ratio.max(v.abs() / joint.velocity_limit_rad_per_sec);
                if t + 1 < frames {
                    let a = (motion.joint_pos_at(t + 1)[j] - 2.0 * q[j] + motion.joint_pos_at(t - 1)[j]) / (dt * dt);
                    accelerations.push(a.abs());
                }
            }
        }
        Self {
            joint_limit_margin_rad: margin,
            tightest_joint: tightest,
            max_joint_speed_rad_per_sec: speeds.iter().copied().fold(0.0, f64::max),
            p99_joint_speed_rad_per_sec: percentile(&mut speeds, HIGH_PERCENTILE),
            max_speed_to_limit: speed_ratio,
            max_joint_acc_rad_per_sec2: accelerations.iter().copied().fold(0.0, f64::max),
            p99_joint_acc_rad_per_sec2: percentile(&mut accelerations, HIGH_PERCENTILE),
        }
    }
}

/// Two of the robot's bodies interpenetrating somewhere in a clip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelfCollision {
    pub bodies: [String; 2],
    /// The first frame the pair touches in.
    pub first_frame: usize,
    pub frames: usize,
    pub max_depth_m: f64,
}

/// Adds frame `t`'s touching pairs (body indices, smaller first, with depths) to `collisions`.
pub fn add_self_collisions(
    collisions: &mut Vec<SelfCollision>,
    robot: &Robot,
    t: usize,
    pairs: &[(usize, usize, f64)],
) {
    for &(a, b, depth) in pairs {
        let (first, second) = (&robot.body_names()[a], &robot.body_names()[b]);
        match collisions.iter_mut().find(|c| &c.bodies[0] == first && &c.bodies[1] == second) {
            Some(c) => {
                c.frames += 1;
                c.max_depth_m = c.max_depth_m.max(depth);
            }
            None => collisions.push(SelfCollision {
                bodies: [first.clone(), second.clone()],
                first_frame: t,
                frames: 1,
                max_depth_m: depth,
            }),
        }
    }
}

/// What [`assess`] measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plausibility {
    pub frames: usize,
    pub fps: f64,
    #[serde(flatten)]
    pub joints: JointStats,
    /// Deepest any collision geometry goes below the floor (z = 0).
    pub penetration_m: f64,
    /// Share of foot-point frames (heels and toes) found down, and while down: median and p95
    /// horizontal speed of the point, median height of its foot's lowest collision point.
    pub foot_contact_fraction: f64,
    pub foot_slide_median_m_per_sec: f64,
    pub foot_slide_p95_m_per_sec: f64,
    pub foot_float_median_m: f64,
    pub self_collisions: Vec<SelfCollision>,
}

/// Measures `motion` on `robot`; `map` names the foot points and how a foot is found down.
pub fn assess(robot: &Robot, map: &RetargetMap, motion: &RobotMotion) -> Plausibility {
    let frames = motion.frames();
    let dt = motion.fps().frame_time_secs();
    let mut kin = Kinematics::new(robot);
    let k = map.keypoints.len();
    let mut points = Vec::with_capacity(frames * k);
    let mut foot_low = Vec::with_capacity(frames * map.contact_points.len());
    let mut penetration: f64 = 0.0;
    let mut self_collisions = Vec::new();
    for t in 0..frames {
        kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
        kin.forward();
        penetration = penetration.max(-kin.lowest_collision_point());
        points.extend(map.keypoints.iter().map(|(b, p, _)| kin.body_pos(*b) + kin.body_quat(*b) * p));
        foot_low.extend(
            map.contact_points.iter().map(|c| kin.lowest_collision_point_of(Some(map.keypoints[c.keypoint].0))),
        );
        add_self_collisions(&mut self_collisions, robot, t, &kin.self_collisions());
    }
    let down: Vec<Vec<bool>> =
        map.contact_points.iter().map(|point| contact::detect(&points, k, *point, dt, &map.contact)).collect();
    let feet = FeetDown::measure(map, &points, &foot_low, &down, dt);
    Plausibility {
        frames,
        fps: motion.fps().get(),
        joints: JointStats::of(robot, motion),
        penetration_m: penetration.max(0.0),
        foot_contact_fraction: feet.fraction,
        foot_slide_median_m_per_sec: feet.slide_median_m_per_sec,
        foot_slide_p95_m_per_sec: feet.slide_p95_m_per_sec,
        foot_float_median_m: feet.float_median_m,
        self_collisions,
    }
}

/// The feet while down: share of foot-point frames down (with the frame before), and over those
/// the points' horizontal speed and their feet's lowest collision point.
pub(crate) struct FeetDown {
    pub fraction: f64,
    pub slide_median_m_per_sec: f64,
    pub slide_p95_m_per_sec: f64,
    pub float_median_m: f64,
}

impl FeetDown {
    /// `points`: the map's keypoints on the robot, frames × keypoints; `foot_low`: per frame and
    /// contact point, its foot's lowest collision point; `down`: per contact point and frame.
    pub(crate) fn measure(map: &RetargetMap, points: &[Vec3], foot_low: &[f64], down: &[Vec<bool>], dt: f64) -> Self {
        let k = map.keypoints.len();
        let feet = map.contact_points.len();
        let frames = points.len() / k.max(1);
        let (mut down_frames, mut point_frames) = (0usize, 0usize);
        let (mut slides, mut floats) = (Vec::new(), Vec::new());
        for (c, point) in map.contact_points.iter().enumerate() {
            for t in 1..frames {
                point_frames += 1;
                if down[c][t] && down[c][t - 1] {
                    down_frames += 1;
                    let step: Vec3 = points[t * k + point.keypoint] - points[(t - 1) * k + point.keypoint];
                    slides.push(step.xy().norm() / dt);
                    floats.push(foot_low[t * feet + c]);
                }
            }
        }
        Self {
            fraction: down_frames as f64 / point_frames.max(1) as f64,
            slide_median_m_per_sec: median(&mut slides),
            slide_p95_m_per_sec: percentile(&mut slides, 0.95),
            float_median_m: median(&mut floats),
        }
    }
}

pub(crate) fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let index = ((values.len() - 1) as f64 * q).round() as usize;
    values[index]
}

pub(crate) fn median(values: &mut [f64]) -> f64 {
    percentile(values, 0.5)
}
