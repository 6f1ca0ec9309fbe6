use serde::Serialize;
use understudy_motion::{Fps, Quat, RobotMotion, Vec3};
use understudy_robot::Robot;

use crate::clearance::{Clearance, Pose, clear_transition};
use crate::limits::{beyond_soft_limits, pull_within_soft_limits};
use crate::quintic::{Quintic, SeamCurve};
use crate::sequence::{MotionSequence, Segment, SegmentKind};

/// How far a transition's first and last steps may outpace the clips' own speed at the seams
/// (their end velocities are three-frame slopes), as a share of it.
const SEAM_SPEED_TOLERANCE: f64 = 0.05;

/// A named clip to stitch.
#[derive(Debug, Clone)]
pub struct Clip {
    pub name: String,
    pub motion: RobotMotion,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransitionLength {
    /// The shortest transition within the speed and acceleration limits (see [`StitchOptions`]).
    Auto,
    Secs(f64),
}

/// Stitching settings. Defaults are documented on [`StitchOptions::default`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StitchOptions {
    pub transition: TransitionLength,
    /// Fraction of each joint's velocity limit a transition may use.
    pub velocity_limit_fraction: f64,
    /// Joint acceleration a transition may use, rad/s². The G1's configs give no acceleration
    /// limit; this bounds the torque a transition asks of the lightest motor group.
    pub max_joint_acceleration_rad_per_sec2: f64,
    pub min_transition_secs: f64,
    pub max_transition_secs: f64,
    /// Frame rate of the result (default: the first clip's).
    pub fps: Option<Fps>,
    /// Move the transitions' joints where they would take the robot's bodies into each other
    /// (see `clearance`); the clips' own frames are never changed. Off, the seam reports still
    /// measure the interpenetration.
    pub clear_self_collisions: bool,
}

impl Default for StitchOptions {
    /// Auto length, half the velocity limits, 40 rad/s², between 0.2 and 3 s; transitions kept
    /// clear of self-collisions.
    fn default() -> Self {
        Self {
            transition: TransitionLength::Auto,
            velocity_limit_fraction: 0.5,
            max_joint_acceleration_rad_per_sec2: 40.0,
            min_transition_secs: 0.2,
            max_transition_secs: 3.0,
            fps: None,
            clear_self_collisions: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StitchError {
    #[error("nothing to stitch")]
    NoClips,
    #[error("clip `{0}` was made for another robot (its joints differ)")]
    WrongRobot(String),
    #[error("clip `{name}`: trim {from_secs} … {to_secs} s is outside its 0 … {duration_secs:.3} s")]
    BadTrim { name: String, from_secs: f64, to_secs: f64, duration_secs: f64 },
    #[error(transparent)]
    Motion(#[from] understudy_motion::MotionError),
}

/// What happened at one seam.
#[derive(Debug, Clone, Serialize)]
pub struct SeamReport {
    pub from: String,
    pub to: String,
    pub transition_frames: usize,
    pub transition_secs: f64,
    /// Distance between where the transition's root path ends and where the next clip starts
    /// (and where it begins and the previous clip ends), metres.
    pub root_position_gap_m: f64,
    /// Heading difference between the previous clip's last frame and the next clip's first,
    /// degrees (only yaw is aligned; roll and pitch are the clips' own).
    pub heading_gap_deg: f64,
    /// Largest root acceleration where the transition meets the clips, from second differences,
    /// m/s² (a raw concatenation shows the jump divided by dt² here).
    pub root_acceleration_at_seam_m_per_sec2: f64,
    /// Largest joint speed in the transition (from the previous clip's last frame to the next
    /// clip's first, by first differences), rad/s.
    pub max_joint_speed_rad_per_sec: f64,
    /// Largest joint speed over its velocity limit, in the transition.
    pub max_speed_to_limit: f64,
    /// Largest joint acceleration on the transition's frames (second differences centred on
    /// them, so one reaching into the clips' end frames), rad/s²: what the stitcher keeps within
    /// `StitchOptions::max_joint_acceleration_rad_per_sec2`, measured as its length search does.
    pub max_joint_acc_rad_per_sec2: f64,
    /// Largest joint acceleration centred on the clips' own end frames at the seam (the previous
    /// clip's last, the next clip's first), rad/s². The clips are left as they are, so a clip that
    /// opens or ends with a fast swing shows it here rather than in the transition's figure.
    pub clip_ends_joint_acc_rad_per_sec2: f64,
    /// No joint leaves its range or exceeds its velocity limit in the transition.
    pub limits_respected: bool,
    /// The furthest a transition joint went past its soft limit (the tracking reward's), radians,
    /// as interpolated and as left: a joint that leaves a clip fast can swing past it, and is pulled
    /// back in (so 0 unless a clip's own end frame lies beyond the soft limit).
    pub beyond_soft_limits_interpolated_rad: f64,
    pub beyond_soft_limits_rad: f64,
    /// Transition frames where the robot's bodies went into each other deeper than at the clips'
    /// ends, as interpolated, and the deepest such interpenetration, metres.
    pub self_collision_frames_interpolated: usize,
    pub self_collision_depth_interpolated_m: f64,
    /// The same once cleared (equal to the above with clearing off).
    pub self_collision_frames: usize,
    pub self_collision_depth_m: f64,
}

impl SeamReport {
    /// The transition's limits in words: `kept`; `pulled in 0.19 rad` (a joint would have run that
    /// far past its soft limit); `0.05 rad past soft` (a clip's own end frame lies beyond it); or
    /// `violated` (a hard range or velocity limit).
    pub fn limits_summary(&self) -> String {
        if !self.limits_respected {
            "violated".to_owned()
        } else if self.beyond_soft_limits_rad > 1e-6 {
            format!("{:.2} rad past soft", self.beyond_soft_limits_rad)
        } else if self.beyond_soft_limits_interpolated_rad > 1e-6 {
            format!("pulled in {:.2} rad", self.beyond_soft_limits_interpolated_rad)
        } else {
            "kept".to_owned()
        }
    }

    /// The transition's self-collisions in words: `none`, `cleared (30 frames, up to 83 mm)`, or
    /// `left in 2 frames, up to 6 mm`.
    pub fn self_collision_summary(&self) -> String {
        let mm = |m: f64| format!("{:.0} mm", 1000.0 * m);
        match (self.self_collision_frames_interpolated, self.self_collision_frames) {
            (0, 0) => "none".to_owned(),
            (before, 0) => format!("cleared ({before} frames, up to {})", mm(self.self_collision_depth_interpolated_m)),
            (_, after) => format!("left in {after} frames, up to {}", mm(self.self_collision_depth_m)),
        }
    }
}

/// Heading: the yaw of the root's forward (x) axis.
fn heading(q: &Quat) -> f64 {
    let forward = q * Vec3::x();
    forward.y.atan2(forward.x)
}

fn wrap(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// The part of `motion` between `from_secs` and `to_secs` (inclusive frames, [`RobotMotion::window`]).
pub fn trim(name: &str, motion: &RobotMotion, from_secs: f64, to_secs: f64) -> Result<RobotMotion, StitchError> {
    motion.window(from_secs, to_secs).map_err(|e| match e {
        understudy_motion::MotionError::BadWindow { duration_secs, .. } => {
            StitchError::BadTrim { name: name.to_owned(), from_secs, to_secs, duration_secs }
        }
        other => other.into(),
    })
}

/// Velocity at the end of a sampled series: the slope over its last three frames (a retargeted
/// clip's last single step is noisy).
fn end_velocity(values: &[f64], dt: f64) -> f64 {
    match values.len() {
        0 | 1 => 0.0,
        2 => (values[1] - values[0]) / dt,
        n => (values[n - 1] - values[n - 3]) / (2.0 * dt),
    }
}

/// Chains the clips into one sequence (see the crate docs).
pub fn stitch(
    robot: &Robot,
    clips: &[Clip],
    options: &StitchOptions,
) -> Result<(MotionSequence, Vec<SeamReport>), StitchError> {
    let first = clips.first().ok_or(StitchError::NoClips)?;
    let fps = options.fps.unwrap_or_else(|| first.motion.fps());
    let dt = fps.frame_time_secs();
    let joints = robot.joints();
    let n = joints.len();
    let mut root_pos: Vec<Vec3> = Vec::new();
    let mut root_quat: Vec<Quat> = Vec::new();
    let mut joint_pos: Vec<f64> = Vec::new();
    let mut segments = Vec::new();
    let mut seams = Vec::new();
    for (index, clip) in clips.iter().enumerate() {
        if robot.check_joint_names(clip.motion.joint_names()).is_err() {
            return Err(StitchError::WrongRobot(clip.name.clone()));
        }
        let motion = if clip.motion.fps() == fps { clip.motion.clone() } else { clip.motion.resample(fps) };
        if index == 0 {
            root_pos.extend_from_slice(motion.root_pos());
            root_quat.extend_from_slice(motion.root_quat());
            joint_pos.extend_from_slice(motion.joint_pos());
            segments.push(Segment {
                name: clip.name.clone(),
                kind: SegmentKind::Clip,
                start_frame: 0,
                end_frame: motion.frames(),
            });
            continue;
        }
        let frames_so_far = root_pos.len();
        let last = frames_so_far - 1;
        // End state of what came before, start state of the next clip.
        let column = |values: &[f64], j: usize, range: std::ops::Range<usize>| -> Vec<f64> {
            range.map(|t| values[t * n + j]).collect()
        };
        let tail = last.saturating_sub(2)..last + 1;
        let head = 0..motion.frames().min(3);
        let q_end: Vec<(f64, f64)> =
            (0..n).map(|j| (joint_pos[last * n + j], end_velocity(&column(&joint_pos, j, tail.clone()), dt))).collect();
        let q_start: Vec<(f64, f64)> = (0..n)
            .map(|j| {
                let mut values = column(motion.joint_pos(), j, head.clone());
                let start = values[0];
                values.reverse();
                (start, -end_velocity(&values, dt))
            })
            .collect();
        // Heading alignment: rotate the next clip about z so it starts facing where the last ended.
        let yaw = wrap(heading(&root_quat[last]) - heading(&motion.root_quat()[0]));
        let turn = Quat::from_axis_angle(&Vec3::z_axis(), yaw);
        let end_velocity_root = if last > 0 { (root_pos[last] - root_pos[last - 1]) / dt } else { Vec3::zeros() };
        let start_velocity_root =
            if motion.frames() > 1 { turn * (motion.root_pos()[1] - motion.root_pos()[0]) / dt } else { Vec3::zeros() };

        let ends = SeamEnds {
            last_root_pos: root_pos[last],
            last_root_quat: root_quat[last],
            last_joints: &joint_pos[last * n..],
            end_velocity_root,
            q_end: &q_end,
            next: &motion,
            turn,
            start_velocity_root,
            q_start: &q_start,
        };
        let mut length_frames = match options.transition {
            TransitionLength::Secs(secs) => (secs * fps.get()).round().max(0.0) as usize,
            TransitionLength::Auto => ends.auto_length(robot, fps, options),
        };
        let mut transition = ends.transition(robot, length_frames, dt, options);
        // Bending a transition clear of the body speeds its joints up; an automatic length grows
        // until a bent one is clear and within the allowances again (or as fast as the plain one
        // was). If none is, the clear one that accelerates least (a shorter one unless a longer is
        // 5 % gentler), and if none is clear, the first length's.
        if options.clear_self_collisions
            && options.transition == TransitionLength::Auto
            && transition.clearance.frames_before > 0
        {
            let plain = transition.plain_peaks;
            let max_frames = (options.max_transition_secs * fps.get()).ceil() as usize;
            let speed_allowed = plain.0.max(options.velocity_limit_fraction) + 1e-9;
            let acc_allowed = plain.1.max(options.max_joint_acceleration_rad_per_sec2) + 1e-9;
            // The acceleration of a candidate that is clear and within the speed allowance.
            let clear_acc = |candidate: &Transition| {
                let (speed, acc) = candidate.peaks(robot, &ends, dt);
                (candidate.clearance.frames_after == 0 && speed <= speed_allowed).then_some(acc)
            };
            let first_acc = clear_acc(&transition);
            if first_acc.is_none_or(|acc| acc > acc_allowed) {
                let mut kept = (transition, length_frames, first_acc.unwrap_or(f64::INFINITY));
                let mut longer = length_frames;
                while longer < max_frames {
                    longer = (longer + longer.div_ceil(5)).min(max_frames);
                    let built = ends.transition(robot, longer, dt, options);
                    match clear_acc(&built) {
                        Some(acc) if acc <= acc_allowed => {
                            kept = (built, longer, acc);
                            break;
                        }
                        Some(acc) if acc < 0.95 * kept.2 => kept = (built, longer, acc),
                        _ => {}
                    }
                }
                (transition, length_frames, _) = kept;
            }
        }
        let Transition { root_pos: t_root_pos, root_quat: t_root_quat, joint_pos: t_joint_pos, .. } = &transition;
        root_pos.extend_from_slice(t_root_pos);
        root_quat.extend_from_slice(t_root_quat);
        joint_pos.extend_from_slice(t_joint_pos);
        let (duration, clearance, place) = (transition.duration, transition.clearance, transition.place);
        let place = |p: &Vec3| place.apply(p);
        segments.push(Segment {
            name: format!("{} → {}", clips[index - 1].name, clip.name),
            kind: SegmentKind::Transition,
            start_frame: frames_so_far,
            end_frame: frames_so_far + length_frames,
        });
        let clip_start = root_pos.len();
        root_pos.extend(motion.root_pos().iter().map(place));
        root_quat.extend(motion.root_quat().iter().map(|q| turn * q));
        joint_pos.extend_from_slice(motion.joint_pos());
        segments.push(Segment {
            name: clip.name.clone(),
            kind: SegmentKind::Clip,
            start_frame: clip_start,
            end_frame: root_pos.len(),
        });
        let curve_at = |t: f64| transition.root_at(t);
        let gaps = SeamGaps {
            root_position_m: (curve_at(duration) - root_pos[clip_start])
                .norm()
                .max((curve_at(0.0) - root_pos[last]).norm()),
            heading_deg: wrap(heading(&root_quat[clip_start]) - heading(&root_quat[last])).abs().to_degrees(),
        };
        let names = (clips[index - 1].name.as_str(), clip.name.as_str());
        let mut seam = seam_report(robot, names, gaps, &root_pos, &joint_pos, last, clip_start, dt);
        seam.beyond_soft_limits_interpolated_rad = transition.beyond_soft_limits_interpolated_rad;
        seam.beyond_soft_limits_rad = beyond_soft_limits(robot, t_joint_pos);
        seam.self_collision_frames_interpolated = clearance.frames_before;
        seam.self_collision_depth_interpolated_m = clearance.depth_before_m;
        seam.self_collision_frames = clearance.frames_after;
        seam.self_collision_depth_m = clearance.depth_after_m;
        seams.push(seam);
    }
    let motion = RobotMotion::new(fps, robot.joint_names().clone(), root_pos, root_quat, joint_pos)?;
    Ok((MotionSequence { motion, segments }, seams))
}

/// Where a transition starts and where it must end up: the last frame before it (with its
/// root and joint velocities) and the next clip (its heading turned to the previous one's, with
/// its starting velocities).
struct SeamEnds<'a> {
    last_root_pos: Vec3,
    last_root_quat: Quat,
    last_joints: &'a [f64],
    end_velocity_root: Vec3,
    q_end: &'a [(f64, f64)],
    next: &'a RobotMotion,
    turn: Quat,
    start_velocity_root: Vec3,
    q_start: &'a [(f64, f64)],
}

/// Where the next clip's root positions go: turned about its first frame, moved onto `offset` in
/// x and y; heights stay the clip's own.
#[derive(Debug, Clone, Copy)]
struct Placement {
    origin: Vec3,
    turn: Quat,
    offset: Vec3,
}

impl Placement {
    fn apply(&self, p: &Vec3) -> Vec3 {
        let relative = self.turn * (p - self.origin);
        Vec3::new(self.offset.x + relative.x, self.offset.y + relative.y, p.z)
    }
}

/// One built transition: its frames (the ends excluded), the root's curves, where the next clip
/// goes, and what clearing it of self-collisions did.
struct Transition {
    root_pos: Vec<Vec3>,
    root_quat: Vec<Quat>,
    joint_pos: Vec<f64>,
    root_curves: [Quintic; 3],
    duration: f64,
    place: Placement,
    clearance: Clearance,
    /// [`Transition::peaks`] within the soft limits, before clearing.
    plain_peaks: (f64, f64),
    /// How far the joint curves went past the soft limits before they were pulled in, radians.
    beyond_soft_limits_interpolated_rad: f64,
}

impl Transition {
    fn root_at(&self, t: f64) -> Vec3 {
        Vec3::new(self.root_curves[0].position(t), self.root_curves[1].position(t), self.root_curves[2].position(t))
    }

    /// [`SeamEnds::peaks`] of this transition's joints.
    fn peaks(&self, robot: &Robot, ends: &SeamEnds<'_>, dt: f64) -> (f64, f64) {
        ends.peaks(robot, &self.joint_pos, dt)
    }
}

impl SeamEnds<'_> {
    /// The fewest transition frames (between the options' shortest and longest) whose joints keep
    /// within the speed and acceleration allowances, as built and measured frame by frame. The
    /// speed allowance is no lower than the clips' own at the seams.
    fn auto_length(&self, robot: &Robot, fps: Fps, options: &StitchOptions) -> usize {
        let dt = fps.frame_time_secs();
        let min_frames = (options.min_transition_secs * fps.get()).ceil() as usize;
        let max_frames = (options.max_transition_secs * fps.get()).ceil() as usize;
        let seam_speed = robot
            .joints()
            .iter()
            .zip(self.q_end.iter().zip(self.q_start))
            .map(|(joint, (end, start))| end.1.abs().max(start.1.abs()) / joint.velocity_limit_rad_per_sec)
            .fold(0.0, f64::max);
        let speed_allowed = options.velocity_limit_fraction.max(seam_speed * (1.0 + SEAM_SPEED_TOLERANCE));
        (min_frames..=max_frames)
            .find(|&frames| {
                let mut joint_pos = self.curve_frames(robot, frames, dt, options);
                self.keep_within_limits(robot, &mut joint_pos, dt);
                let (speed, acc) = self.peaks(robot, &joint_pos, dt);
                speed <= speed_allowed && acc <= options.max_joint_acceleration_rad_per_sec2
            })
            .unwrap_or(max_frames)
    }

    /// The fastest joint (share of its velocity limit) and the largest joint acceleration (rad/s²)
    /// from the frame before the transition frames `joint_pos` to the next clip's first, by finite
    /// differences.
    fn peaks(&self, robot: &Robot, joint_pos: &[f64], dt: f64) -> (f64, f64) {
        let n = robot.joints().len();
        let frames: Vec<&[f64]> = std::iter::once(self.last_joints)
            .chain(joint_pos.chunks(n))
            .chain(std::iter::once(&self.next.joint_pos()[..n]))
            .collect();
        let peaks = JointPeaks::of(robot, &frames, dt);
        (peaks.speed_to_limit, peaks.acceleration)
    }

    /// The joints of a transition of `length_frames` frames as the curves give them: a
    /// [`SeamCurve`] per joint.
    fn curve_frames(&self, robot: &Robot, length_frames: usize, dt: f64, options: &StitchOptions) -> Vec<f64> {
        let duration = (length_frames + 1) as f64 * dt;
        let curves: Vec<SeamCurve> = (0..robot.joints().len())
            .map(|j| {
                SeamCurve::new(self.q_end[j], self.q_start[j], duration, options.max_joint_acceleration_rad_per_sec2)
            })
            .collect();
        (1..=length_frames).flat_map(|k| curves.iter().map(move |c| c.position(k as f64 * dt))).collect()
    }

    /// A joint that leaves a clip fast can swing past its range: pulled back within the soft
    /// limits, and the hard ranges hold whatever the clips' ends are.
    fn keep_within_limits(&self, robot: &Robot, joint_pos: &mut [f64], dt: f64) {
        let joints = robot.joints();
        pull_within_soft_limits(robot, joint_pos, [self.last_joints, &self.next.joint_pos()[..joints.len()]], dt);
        for frame in joint_pos.chunks_mut(joints.len()) {
            for (q, joint) in frame.iter_mut().zip(joints) {
                *q = q.clamp(joint.range_rad[0], joint.range_rad[1]);
            }
        }
    }

    /// The transition of `length_frames` frames: a [`SeamCurve`] in every joint kept within the
    /// limits, quintics in the root position, the root orientation slerped along the same profile,
    /// its self-collisions measured and (with `options.clear_self_collisions`) bent clear of.
    fn transition(&self, robot: &Robot, length_frames: usize, dt: f64, options: &StitchOptions) -> Transition {
        let joints = robot.joints();
        let duration = (length_frames + 1) as f64 * dt;
        // The root travels on during the transition at the mean of the two clip speeds.
        let travel = (self.end_velocity_root + self.start_velocity_root) * (0.5 * duration);
        let place = Placement {
            origin: self.next.root_pos()[0],
            turn: self.turn,
            offset: self.last_root_pos + Vec3::new(travel.x, travel.y, 0.0),
        };
        let next_first_pos = place.apply(&self.next.root_pos()[0]);
        let next_first_quat = self.turn * self.next.root_quat()[0];
        let root_curves = [0, 1, 2].map(|k| {
            Quintic::new(
                (self.last_root_pos[k], self.end_velocity_root[k], 0.0),
                (next_first_pos[k], self.start_velocity_root[k], 0.0),
                duration,
            )
        });
        let blend = Quintic::new((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), duration);
        let mut built = Transition {
            root_pos: Vec::with_capacity(length_frames),
            root_quat: Vec::with_capacity(length_frames),
            joint_pos: Vec::new(),
            root_curves,
            duration,
            place,
            clearance: Clearance::default(),
            plain_peaks: (0.0, 0.0),
            beyond_soft_limits_interpolated_rad: 0.0,
        };
        for k in 1..=length_frames {
            let t = k as f64 * dt;
            built.root_pos.push(built.root_at(t));
            let s = blend.position(t);
            built.root_quat.push(self.last_root_quat.try_slerp(&next_first_quat, s, 1e-12).unwrap_or(next_first_quat));
        }
        built.joint_pos = self.curve_frames(robot, length_frames, dt, options);
        built.beyond_soft_limits_interpolated_rad = beyond_soft_limits(robot, &built.joint_pos);
        self.keep_within_limits(robot, &mut built.joint_pos, dt);
        let next_joints = &self.next.joint_pos()[..joints.len()];
        built.plain_peaks = built.peaks(robot, self, dt);
        if length_frames > 0 {
            let ends = [
                Pose { root_pos: self.last_root_pos, root_quat: self.last_root_quat, joints: self.last_joints },
                Pose { root_pos: next_first_pos, root_quat: next_first_quat, joints: next_joints },
            ];
            built.clearance = clear_transition(
                robot,
                &built.root_pos,
                &built.root_quat,
                &mut built.joint_pos,
                ends,
                dt,
                options.clear_self_collisions,
            );
        }
        built
    }
}

/// How far apart the transition's ends and the clips it joins are.
struct SeamGaps {
    root_position_m: f64,
    heading_deg: f64,
}

/// Joint speed and acceleration peaks of consecutive frames by finite differences: speeds between
/// every two neighbours, accelerations centred on every frame but the first and last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct JointPeaks {
    speed: f64,
    speed_to_limit: f64,
    acceleration: f64,
}

impl JointPeaks {
    fn of(robot: &Robot, frames: &[&[f64]], dt: f64) -> Self {
        let mut peaks = Self::default();
        for (j, joint) in robot.joints().iter().enumerate() {
            for w in frames.windows(2) {
                let v = (w[1][j] - w[0][j]).abs() / dt;
                peaks.speed = peaks.speed.max(v);
                peaks.speed_to_limit = peaks.speed_to_limit.max(v / joint.velocity_limit_rad_per_sec);
            }
            for w in frames.windows(3) {
                peaks.acceleration = peaks.acceleration.max((w[2][j] - 2.0 * w[1][j] + w[0][j]).abs() / (dt * dt));
            }
        }
        peaks
    }
}

#[allow(clippy::too_many_arguments)]
fn seam_report(
    robot: &Robot,
    (from, to): (&str, &str),
    gaps: SeamGaps,
    root_pos: &[Vec3],
    joint_pos: &[f64],
    last_of_previous: usize,
    first_of_next: usize,
    dt: f64,
) -> SeamReport {
    let n = robot.joints().len();
    let second_difference = |k: usize| -> f64 {
        if k == 0 || k + 1 >= root_pos.len() {
            return 0.0;
        }
        (root_pos[k + 1] - 2.0 * root_pos[k] + root_pos[k - 1]).norm()
    };
    let mut acceleration = 0.0_f64;
    for k in [last_of_previous, last_of_previous + 1, first_of_next.saturating_sub(1), first_of_next] {
        acceleration = acceleration.max(second_difference(k) / (dt * dt));
    }
    let frame = |t: usize| &joint_pos[t * n..(t + 1) * n];
    let transition: Vec<&[f64]> = (last_of_previous..=first_of_next).map(frame).collect();
    let peaks = JointPeaks::of(robot, &transition, dt);
    // The clips' own end frames with their neighbours on both sides, where they exist.
    let frames = joint_pos.len() / n;
    let clip_ends = [last_of_previous, first_of_next]
        .into_iter()
        .filter(|&t| t > 0 && t + 1 < frames)
        .map(|t| JointPeaks::of(robot, &[frame(t - 1), frame(t), frame(t + 1)], dt).acceleration)
        .fold(0.0, f64::max);
    let respected = peaks.speed_to_limit <= 1.0
        && transition[1..].iter().all(|q| robot.joints().iter().zip(*q).all(|(joint, &q)| joint.within_range(q)));
    SeamReport {
        from: from.to_owned(),
        to: to.to_owned(),
        transition_frames: first_of_next - last_of_previous - 1,
        transition_secs: (first_of_next - last_of_previous - 1) as f64 * dt,
        root_position_gap_m: gaps.root_position_m,
        heading_gap_deg: gaps.heading_deg,
        root_acceleration_at_seam_m_per_sec2: acceleration,
        max_joint_speed_rad_per_sec: peaks.speed,
        max_speed_to_limit: peaks.speed_to_limit,
        max_joint_acc_rad_per_sec2: peaks.acceleration,
        clip_ends_joint_acc_rad_per_sec2: clip_ends,
        limits_respected: respected,
        beyond_soft_limits_interpolated_rad: 0.0,
        beyond_soft_limits_rad: 0.0,
        self_collision_frames_interpolated: 0,
        self_collision_depth_interpolated_m: 0.0,
        self_collision_frames: 0,
        self_collision_depth_m: 0.0,
    }
}
