//! How physically plausible a robot motion is, whoever made it: joint limits, speed and
//! acceleration, floor penetration, foot float and slide while down, self-collision. The same
//! measures as the retargeter's own report ([`crate::QualityReport`]), but needing only the motion:
//! feet are found down from the robot's own foot points (low and slow, as
//! [`crate::contact::detect`] finds them on human targets), so a motion from GMR or any other tool
//! is measured exactly as understudy's own.

use serde::{Deserialize, Serialize};
use understudy_motion::{RobotMotion, Vec3, true_runs};
use understudy_robot::{Kinematics, Robot};

use crate::RetargetMap;
use crate::contact::{self, ContactPoint};
use crate::preset::KEYPOINTS;

/// Percentile reported as "p99".
const HIGH_PERCENTILE: f64 = 0.99;

/// A foot point within this of its height with the foot flat (metres) is on the floor: a step
/// lifts it higher.
const ON_FLOOR_M: f64 = 0.02;

/// Every body but the feet higher than this (metres) above the floor: the feet carry the robot
/// (not lying or kneeling, where a foot may drag). The shins' lowest points stand 2–5 cm up.
const REST_CLEAR_M: f64 = 0.01;

/// A standing foot moving faster than this (m/s) is sliding; the contact lock's drift stays under it.
const SLIDE_SPEED_M_PER_SEC: f64 = 0.1;

/// Around a slide, the foot still moving faster than this (m/s) is part of it.
const SLIDE_CREEP_M_PER_SEC: f64 = 0.01;

/// Slides this few frames apart are one.
const SLIDE_GAP_FRAMES: usize = 3;

/// Travel over the floor without lifting (metres) from which a slide is reported.
const SLIDE_REPORTED_M: f64 = 0.05;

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

/// The stretches in which `motion`'s feet slide over the floor without lifting (as [`assess`]
/// finds them, without its other measures: no self-collision test).
pub fn foot_slides(robot: &Robot, map: &RetargetMap, motion: &RobotMotion) -> Vec<FootSlide> {
    Posed::of(robot, map, motion, |_, _| {}).slides_over_the_floor(map, motion.fps().frame_time_secs())
}

/// A motion posed frame by frame: the map's keypoints on the robot (frames × keypoints), each
/// contact point's foot's lowest collision point (frames × contact points), and the deepest any
/// collision geometry goes below the floor.
pub(crate) struct Posed {
    pub points: Vec<Vec3>,
    pub foot_low: Vec<f64>,
    /// Per frame, the lowest collision point of every body but the feet.
    pub rest_low: Vec<f64>,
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
        let mut rest_low = Vec::with_capacity(frames);
        // Each contact point's foot body, and per frame each such body's lowest point: one pass
        // over the collision geometry gives the feet's, the rest's and the penetration.
        let feet: Vec<usize> = map.contact_points.iter().map(|c| map.keypoints[c.keypoint].0).collect();
        let mut feet_low = vec![f64::INFINITY; feet.len()];
        let mut penetration: f64 = 0.0;
        for t in 0..frames {
            kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
            kin.forward();
            points.extend(map.keypoints.iter().map(|(b, p, _)| kin.body_pos(*b) + kin.body_quat(*b) * p));
            feet_low.fill(f64::INFINITY);
            let mut rest = f64::INFINITY;
            for (body, point) in kin.collision_low_points() {
                let mut on_a_foot = false;
                for (low, _) in feet_low.iter_mut().zip(&feet).filter(|(_, foot)| **foot == body) {
                    *low = low.min(point.z);
                    on_a_foot = true;
                }
                if !on_a_foot {
                    rest = rest.min(point.z);
                }
            }
            foot_low.extend_from_slice(&feet_low);
            penetration = penetration.max(-feet_low.iter().fold(rest, |a, &b| a.min(b)));
            rest_low.push(rest);
            each(t, &mut kin);
        }
        Self { points, foot_low, rest_low, penetration_m: penetration.max(0.0) }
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
            slides: self.slides_over_the_floor(map, dt),
        }
    }

    /// Every stretch in which a foot that stands on the floor (its heel or toe point within
    /// [`ON_FLOOR_M`] of its flat height, every other body clear of the floor by
    /// [`REST_CLEAR_M`], so the feet carry the robot) moves faster than [`SLIDE_SPEED_M_PER_SEC`]
    /// and ends [`SLIDE_REPORTED_M`] or more from where it stood: the smaller of the heel's and the
    /// toe's speed and travel, so a pivot on either is not a slide. Longest first.
    fn slides_over_the_floor(&self, map: &RetargetMap, dt: f64) -> Vec<FootSlide> {
        let k = map.keypoints.len();
        let frames = self.points.len() / k.max(1);
        let at = |point: &ContactPoint, t: usize| self.points[t * k + point.keypoint];
        let mut slides: Vec<FootSlide> = Vec::new();
        for side in ["left", "right"] {
            let foot: Vec<&ContactPoint> =
                map.contact_points.iter().filter(|p| KEYPOINTS[p.keypoint].starts_with(side)).collect();
            let standing: Vec<bool> = (0..frames)
                .map(|t| {
                    self.rest_low[t] > REST_CLEAR_M && foot.iter().any(|p| at(p, t).z - p.flat_height_m < ON_FLOOR_M)
                })
                .collect();
            let travel = |a: usize, b: usize| {
                foot.iter().map(|p| (at(p, b) - at(p, a)).xy().norm()).fold(f64::INFINITY, f64::min)
            };
            let sliding: Vec<bool> = (0..frames)
                .map(|t| t > 0 && standing[t] && standing[t - 1] && travel(t - 1, t) / dt > SLIDE_SPEED_M_PER_SEC)
                .collect();
            let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
            for run in true_runs(&sliding) {
                match runs.last_mut() {
                    Some(last) if run.start <= last.end + SLIDE_GAP_FRAMES => last.end = run.end,
                    _ => runs.push(run),
                }
            }
            // A slide runs on, slower, where the foot is still moving on the floor.
            let moving = |t: usize| standing[t] && standing[t - 1] && travel(t - 1, t) / dt > SLIDE_CREEP_M_PER_SEC;
            let mut spans: Vec<(usize, usize)> = Vec::new();
            for run in runs {
                let (mut from, mut to) = (run.start - 1, run.end - 1);
                while from > 0 && moving(from) {
                    from -= 1;
                }
                while to + 1 < frames && moving(to + 1) {
                    to += 1;
                }
                match spans.last_mut() {
                    Some(last) if from <= last.1 => last.1 = last.1.max(to),
                    _ => spans.push((from, to)),
                }
            }
            for (from_frame, to_frame) in spans {
                let distance_m = travel(from_frame, to_frame);
                if distance_m >= SLIDE_REPORTED_M {
                    slides.push(FootSlide { foot: side.to_owned(), from_frame, to_frame, distance_m });
                }
            }
        }
        slides.sort_by(|a, b| b.distance_m.total_cmp(&a.distance_m));
        slides
    }
}

/// A foot that travels over the floor without lifting from it, which a foot standing on
/// the floor cannot do (a policy tracking it keeps the foot where it is, and carries the error
/// for as long as the reference stands elsewhere).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FootSlide {
    /// `left` or `right`.
    pub foot: String,
    /// The last frame before it moves and the last frame it moves in.
    pub from_frame: usize,
    pub to_frame: usize,
    /// How far it ends from where it stood (metres, horizontally).
    pub distance_m: f64,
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
    /// Stretches in which a foot slides over the floor without lifting (see [`FootSlide`]).
    #[serde(default)]
    pub slides: Vec<FootSlide>,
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

#[cfg(test)]
mod tests {
    use super::*;
    use understudy_motion::Fps;

    /// The default standing pose for one second at 50 fps, its root moved by `offset(frame)`.
    fn standing(robot: &Robot, offset: impl Fn(usize) -> Vec3) -> RobotMotion {
        let frames = 50;
        let root = robot.default_root_pos();
        RobotMotion::new(
            Fps::new(50.0).unwrap(),
            robot.joint_names().clone(),
            (0..frames).map(|t| root + offset(t)).collect(),
            vec![robot.default_root_quat(); frames],
            robot.default_joint_pos().repeat(frames),
        )
        .unwrap()
    }

    /// `metres` sideways, evenly between frames `from` and `to`.
    fn sideways(metres: f64, from: usize, to: usize) -> impl Fn(usize) -> Vec3 {
        move |t| Vec3::new(0.0, metres * (t.clamp(from, to) - from) as f64 / (to - from) as f64, 0.0)
    }

    #[test]
    fn feet_dragged_over_the_floor_slide_and_feet_in_the_air_or_creeping_do_not() {
        let robot = Robot::from_name("g1").unwrap();
        let map = RetargetMap::resolve("g1", &robot).unwrap();
        let slides = |offset: &dyn Fn(usize) -> Vec3| assess(&robot, &map, &standing(&robot, offset)).feet.slides;
        assert_eq!(slides(&|_| Vec3::zeros()), vec![]);
        // 0.3 m in 0.6 s with the feet on the floor: both feet, the whole way, from the frame
        // before the move to its last.
        let dragged = slides(&sideways(0.3, 10, 40));
        assert_eq!(dragged.len(), 2, "{dragged:?}");
        let mut feet: Vec<&str> = dragged.iter().map(|s| s.foot.as_str()).collect();
        feet.sort();
        assert_eq!(feet, ["left", "right"]);
        for slide in &dragged {
            assert_eq!((slide.from_frame, slide.to_frame), (10, 40));
            assert!((slide.distance_m - 0.3).abs() < 1e-9, "{slide:?}");
        }
        // The same move 10 cm up is a jump; 6 cm in 0.8 s (0.075 m/s) is the contact lock's drift.
        let jump = sideways(0.3, 10, 40);
        assert_eq!(slides(&|t| jump(t) + Vec3::new(0.0, 0.0, 0.1)), vec![]);
        assert_eq!(slides(&sideways(0.06, 5, 45)), vec![]);
    }
}
