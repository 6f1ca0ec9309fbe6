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
    /// The feet while down, found from the robot's own foot points.
    #[serde(flatten)]
    pub feet: FeetDown,
    pub self_collisions: Vec<SelfCollision>,
}

/// Measures `motion` on `robot`; `map` names the foot points and how a foot is found down.
pub fn assess(robot: &Robot, map: &RetargetMap, motion: &RobotMotion) -> Plausibility {
    let mut self_collisions = Vec::new();
    let posed = Posed::of(robot, map, motion, |t, kin| {
        add_self_collisions(&mut self_collisions, robot, t, &kin.self_collisions());
    });
    let dt = motion.fps().frame_time_secs();
    let k = map.keypoints.len();
    let down: Vec<Vec<bool>> =
        map.contact_points.iter().map(|point| contact::detect(&posed.points, k, *point, dt, &map.contact)).collect();
    Plausibility {
        frames: motion.frames(),
        fps: motion.fps().get(),
        joints: JointStats::of(robot, motion),
        penetration_m: posed.penetration_m,
        feet: posed.feet_down(map, &down, dt),
        self_collisions,
    }
}

/// A motion posed frame by frame: the map's keypoints on the robot (frames × keypoints), each
/// contact point's foot's lowest collision point (frames × contact points), and the deepest any
/// collision geometry goes below the floor.
pub(crate) struct Posed {
    pub points: Vec<Vec3>,
    pub foot_low: Vec<f64>,
    pub penetration_m: f64,
}

impl Posed {
    /// Poses every frame of `motion`, calling `each` with the frame and the posed kinematics.
    pub(crate) fn of(
        robot: &Robot,
        map: &RetargetMap,
        motion: &RobotMotion,
        mut each: impl FnMut(usize, &mut Kinematics<'_>),
    ) -> Self {
        let frames = motion.frames();
        let mut kin = Kinematics::new(robot);
        let mut points = Vec::with_capacity(frames * map.keypoints.len());
        let mut foot_low = Vec::with_capacity(frames * map.contact_points.len());
        let mut penetration: f64 = 0.0;
        for t in 0..frames {
            kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
            kin.forward();
            penetration = penetration.max(-kin.lowest_collision_point());
            points.extend(map.keypoints.iter().map(|(b, p, _)| kin.body_pos(*b) + kin.body_quat(*b) * p));
            foot_low.extend(
                map.contact_points.iter().map(|c| kin.lowest_collision_point_of(Some(map.keypoints[c.keypoint].0))),
            );
            each(t, &mut kin);
        }
        Self { points, foot_low, penetration_m: penetration.max(0.0) }
    }

    /// The feet while down, `down` per contact point and frame.
    pub(crate) fn feet_down(&self, map: &RetargetMap, down: &[Vec<bool>], dt: f64) -> FeetDown {
        let k = map.keypoints.len();
        let feet = map.contact_points.len();
        let frames = self.points.len() / k.max(1);
        let (mut down_frames, mut point_frames) = (0usize, 0usize);
        let (mut slides, mut floats) = (Vec::new(), Vec::new());
        for (c, point) in map.contact_points.iter().enumerate() {
            for t in 1..frames {
                point_frames += 1;
                if down[c][t] && down[c][t - 1] {
                    down_frames += 1;
                    let step: Vec3 = self.points[t * k + point.keypoint] - self.points[(t - 1) * k + point.keypoint];
                    slides.push(step.xy().norm() / dt);
                    floats.push(self.foot_low[t * feet + c]);
                }
            }
        }
        FeetDown {
            foot_contact_fraction: down_frames as f64 / point_frames.max(1) as f64,
            foot_slide_median_m_per_sec: median(&mut slides),
            foot_slide_p95_m_per_sec: percentile(&mut slides, 0.95),
            foot_float_median_m: median(&mut floats),
        }
    }
}

/// The feet while down: the share of foot-point frames (heels and toes) down with the frame
/// before, and over those frames the median and p95 horizontal speed of the point and the median
/// height of its foot's lowest collision point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeetDown {
    pub foot_contact_fraction: f64,
    pub foot_slide_median_m_per_sec: f64,
    pub foot_slide_p95_m_per_sec: f64,
    pub foot_float_median_m: f64,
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
