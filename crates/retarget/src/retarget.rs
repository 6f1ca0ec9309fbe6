//! Human motion → robot motion: keypoints, chain scaling, two-stage IK, ground alignment, report.

use serde::Serialize;
use understudy_motion::{HumanMotion, MotionError, Quat, RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::map::{KEYPOINT_PARENTS, RetargetMap, STAGES, construct_frame};
use crate::preset::{KEYPOINTS, PresetError, SkeletonPreset};
use crate::{BodyTarget, IkSolver};

/// A foot is in contact when its lowest collision point is this close to the floor (metres) …
pub const CONTACT_HEIGHT_M: f64 = 0.02;
/// … and it moves slower than this horizontally (m/s).
pub const CONTACT_SPEED_M_PER_SEC: f64 = 0.5;
/// Percentile reported as "p99".
const HIGH_PERCENTILE: f64 = 0.99;

#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    #[error(transparent)]
    Preset(#[from] PresetError),
    #[error("{0}")]
    Map(String),
    #[error("the human skeleton's legs have no length ({0:.4} m); the keypoints are misassigned")]
    DegenerateLegs(f64),
    #[error(transparent)]
    Motion(#[from] MotionError),
}

impl RetargetError {
    pub fn hint(&self) -> String {
        match self {
            Self::Preset(e) => e.hint(),
            Self::Map(_) => "compare the map with crates/retarget/maps/g1.toml".into(),
            Self::DegenerateLegs(_) => "check that the preset maps hips, knees and ankles to the right joints".into(),
            Self::Motion(_) => "this is a bug in understudy's retargeter; please report it with the input".into(),
        }
    }
}

/// Quality measures of one retargeted clip (see `shared/reference/retargeting.md`).
#[derive(Debug, Clone, Serialize)]
pub struct QualityReport {
    pub preset: String,
    pub frames: usize,
    pub fps: f64,
    /// Human leg length (hip→knee→ankle) and the factor mapping it onto the robot's.
    pub human_leg_m: f64,
    pub leg_scale: f64,
    pub ik_iterations_per_frame: f64,
    /// Smallest distance of any joint to its range limits over the clip, and which joint.
    pub joint_limit_margin_rad: f64,
    pub tightest_joint: String,
    pub max_joint_speed_rad_per_sec: f64,
    pub p99_joint_speed_rad_per_sec: f64,
    /// Largest speed as a fraction of that joint's velocity limit (≤ 1 by construction).
    pub max_speed_to_limit: f64,
    pub max_joint_acc_rad_per_sec2: f64,
    pub p99_joint_acc_rad_per_sec2: f64,
    /// Distance between each robot keypoint and its scaled human target, all keypoints and frames.
    pub keypoint_error_mean_m: f64,
    pub keypoint_error_max_m: f64,
    pub keypoint_errors: Vec<KeypointError>,
    /// Deepest any collision geometry goes below the floor.
    pub penetration_m: f64,
    /// Share of foot-frames in contact, and in contact: median horizontal foot speed and median
    /// height of the foot's lowest point.
    pub foot_contact_fraction: f64,
    pub foot_slide_median_m_per_sec: f64,
    pub foot_slide_p95_m_per_sec: f64,
    pub foot_float_median_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct KeypointError {
    pub keypoint: String,
    pub mean_m: f64,
    pub max_m: f64,
}

pub struct Retargeted {
    pub motion: RobotMotion,
    pub report: QualityReport,
}

fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}

fn median(values: &mut [f64]) -> f64 {
    percentile(values, 0.5)
}

/// Retargets `human` onto `robot` with `map`, reading the skeleton through `preset`.
pub fn retarget(
    robot: &Robot,
    map: &RetargetMap,
    preset: &SkeletonPreset,
    human: &HumanMotion,
) -> Result<Retargeted, RetargetError> {
    let skeleton = human.skeleton();
    let joints = preset
        .joint_indices(skeleton)
        .ok_or_else(|| PresetError::NoMatch { closest: preset.family.clone(), missing: preset.missing_in(skeleton) })?;
    let frames = human.frames();
    let k = KEYPOINTS.len();
    let human_kp: Vec<Vec3> =
        (0..frames).flat_map(|t| joints.iter().map(move |&j| (t, j))).map(|(t, j)| human.position(t, j)).collect();

    // Chain scaling: the human's bone directions, the robot's bone lengths.
    let bone = |i: usize| -> f64 {
        let parent = KEYPOINT_PARENTS[i].unwrap_or(0);
        let mut lengths: Vec<f64> =
            (0..frames).map(|t| (human_kp[t * k + i] - human_kp[t * k + parent]).norm()).collect();
        median(&mut lengths)
    };
    let (lk, la, rk, ra) = (bone(2), bone(3), bone(6), bone(7));
    let human_leg = 0.5 * (lk + la + rk + ra);
    if human_leg < 1e-3 {
        return Err(RetargetError::DegenerateLegs(human_leg));
    }
    let robot_leg =
        0.5 * (map.bone_lengths_m[2] + map.bone_lengths_m[3] + map.bone_lengths_m[6] + map.bone_lengths_m[7]);
    let scale = robot_leg / human_leg;
    let mut feet: Vec<f64> = (0..frames)
        .map(|t| [3, 4, 7, 8].iter().map(|&i| human_kp[t * k + i].z).fold(f64::INFINITY, f64::min))
        .collect();
    let human_floor = percentile(&mut feet, 0.05);

    let mut targets = vec![Vec3::zeros(); frames * k];
    for t in 0..frames {
        let h = &human_kp[t * k..(t + 1) * k];
        let out = &mut targets[t * k..(t + 1) * k];
        out[0] = Vec3::new(scale * h[0].x, scale * h[0].y, scale * (h[0].z - human_floor));
        for i in 1..k {
            let parent = KEYPOINT_PARENTS[i].unwrap_or(0);
            let direction = (h[i] - h[parent]).try_normalize(1e-9).unwrap_or_else(Vec3::zeros);
            out[i] = out[parent] + direction * map.bone_lengths_m[i];
        }
    }

    // Two-stage IK per frame, warm-started.
    let dt = human.fps().frame_time_secs();
    let mut solver = IkSolver::new(robot, map.ik);
    let mut kin = Kinematics::new(robot);
    let pelvis_frame = map.frames.iter().find(|f| f.body == map.keypoints[0].0);
    let frame_target = |t: usize, f: &crate::map::Frame| -> Option<Quat> {
        let p = &targets[t * k..(t + 1) * k];
        construct_frame(
            p[f.primary[1]] - p[f.primary[0]],
            f.primary_axis,
            p[f.secondary[1]] - p[f.secondary[0]],
            f.secondary_axis,
        )
        .map(|q| q * f.offset.inverse())
    };
    let initial_quat = pelvis_frame.and_then(|f| frame_target(0, f)).unwrap_or_else(Quat::identity);
    kin.set_configuration(&targets[0], &initial_quat, &robot.default_joint_pos());
    let mut qpos = kin.qpos().to_vec();
    let mut previous = qpos.clone();
    let mut all_qpos = Vec::with_capacity(frames);
    let mut iterations = 0usize;
    let mut stage_targets: Vec<BodyTarget> = Vec::with_capacity(k + map.frames.len());
    for t in 0..frames {
        for stage in 0..STAGES {
            stage_targets.clear();
            for (i, (body, point, weights)) in map.keypoints.iter().enumerate() {
                if weights[stage] > 0.0 {
                    stage_targets.push(BodyTarget {
                        body: *body,
                        point_in_body: *point,
                        position: Some((targets[t * k + i], weights[stage])),
                        orientation: None,
                    });
                }
            }
            for f in &map.frames {
                if f.weights[stage] > 0.0
                    && let Some(q) = frame_target(t, f)
                {
                    stage_targets.push(BodyTarget::at_origin(f.body, None, Some((q, f.weights[stage]))));
                }
            }
            let window = (t > 0).then_some((&previous[..], dt));
            iterations += solver.solve(&mut qpos, window, &stage_targets).iterations;
        }
        all_qpos.push(qpos.clone());
        previous.copy_from_slice(&qpos);
    }

    // Ground alignment on the lowest collision geometry over the clip.
    let mut lowest = f64::INFINITY;
    for q in &all_qpos {
        kin.set_qpos(q);
        kin.forward();
        lowest = lowest.min(kin.lowest_collision_point());
    }
    for q in &mut all_qpos {
        q[2] -= lowest;
    }

    let root_pos: Vec<Vec3> = all_qpos.iter().map(|q| Vec3::new(q[0], q[1], q[2])).collect();
    let root_quat: Vec<Quat> =
        all_qpos.iter().map(|q| Quat::new_normalize(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]))).collect();
    let joint_pos: Vec<f64> =
        all_qpos.iter().flat_map(|q| robot.joints().iter().map(move |j| q[j.qpos_index])).collect();
    let motion = RobotMotion::new(human.fps(), robot.joint_names().clone(), root_pos, root_quat, joint_pos)?;
    let report =
        quality(robot, map, &motion, &targets, -lowest, preset, scale, human_leg, iterations as f64 / frames as f64);
    Ok(Retargeted { motion, report })
}

#[allow(clippy::too_many_arguments)]
fn quality(
    robot: &Robot,
    map: &RetargetMap,
    motion: &RobotMotion,
    targets: &[Vec3],
    ground_shift_m: f64,
    preset: &SkeletonPreset,
    leg_scale: f64,
    human_leg_m: f64,
    ik_iterations_per_frame: f64,
) -> QualityReport {
    let frames = motion.frames();
    let dt = motion.fps().frame_time_secs();
    let mut margin = f64::INFINITY;
    let mut tightest = String::new();
    for t in 0..frames {
        for (j, joint) in robot.joints().iter().enumerate() {
            let q = motion.joint_pos_at(t)[j];
            let m = (q - joint.range_rad[0]).min(joint.range_rad[1] - q);
            if m < margin {
                margin = m;
                tightest = joint.name.clone();
            }
        }
    }
    let mut speeds = Vec::new();
    let mut accelerations = Vec::new();
    let mut speed_ratio: f64 = 0.0;
    for t in 1..frames {
        for (j, joint) in robot.joints().iter().enumerate() {
            let v = (motion.joint_pos_at(t)[j] - motion.joint_pos_at(t - 1)[j]) / dt;
            speeds.push(v.abs());
            speed_ratio = speed_ratio.max(v.abs() / joint.velocity_limit_rad_per_sec);
            if t + 1 < frames {
                let a = (motion.joint_pos_at(t + 1)[j] - 2.0 * motion.joint_pos_at(t)[j]
                    + motion.joint_pos_at(t - 1)[j])
                    / (dt * dt);
                accelerations.push(a.abs());
            }
        }
    }
    let k = KEYPOINTS.len();
    let mut kin = Kinematics::new(robot);
    let mut errors = vec![Vec::with_capacity(frames); k];
    let mut penetration: f64 = 0.0;
    let feet = [robot.end_effector("left_foot"), robot.end_effector("right_foot")];
    let mut foot_prev: [Option<Vec3>; 2] = [None, None];
    let (mut contact, mut foot_frames) = (0usize, 0usize);
    let (mut slides, mut floats) = (Vec::new(), Vec::new());
    for t in 0..frames {
        kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
        kin.forward();
        penetration = penetration.max(-kin.lowest_collision_point());
        for (i, (body, point, _)) in map.keypoints.iter().enumerate() {
            let at = kin.body_pos(*body) + kin.body_quat(*body) * point;
            let mut target = targets[t * k + i];
            target.z += ground_shift_m;
            errors[i].push((at - target).norm());
        }
        for (side, foot) in feet.iter().enumerate() {
            let Some(foot) = *foot else { continue };
            let position = kin.body_pos(foot);
            let height = kin.lowest_collision_point_of(Some(foot));
            if let Some(prev) = foot_prev[side] {
                let speed = Vec3::new(position.x - prev.x, position.y - prev.y, 0.0).norm() / dt;
                foot_frames += 1;
                if height < CONTACT_HEIGHT_M && speed < CONTACT_SPEED_M_PER_SEC {
                    contact += 1;
                    slides.push(speed);
                    floats.push(height);
                }
            }
            foot_prev[side] = Some(position);
        }
    }
    let all: Vec<f64> = errors.iter().flatten().copied().collect();
    QualityReport {
        preset: preset.family.clone(),
        frames,
        fps: motion.fps().get(),
        human_leg_m,
        leg_scale,
        ik_iterations_per_frame,
        joint_limit_margin_rad: margin,
        tightest_joint: tightest,
        max_joint_speed_rad_per_sec: speeds.iter().copied().fold(0.0, f64::max),
        p99_joint_speed_rad_per_sec: percentile(&mut speeds, HIGH_PERCENTILE),
        max_speed_to_limit: speed_ratio,
        max_joint_acc_rad_per_sec2: accelerations.iter().copied().fold(0.0, f64::max),
        p99_joint_acc_rad_per_sec2: percentile(&mut accelerations, HIGH_PERCENTILE),
        keypoint_error_mean_m: all.iter().sum::<f64>() / all.len().max(1) as f64,
        keypoint_error_max_m: all.iter().copied().fold(0.0, f64::max),
        keypoint_errors: errors
            .iter()
            .enumerate()
            .map(|(i, e)| KeypointError {
                keypoint: KEYPOINTS[i].to_owned(),
                mean_m: e.iter().sum::<f64>() / e.len().max(1) as f64,
                max_m: e.iter().copied().fold(0.0, f64::max),
            })
            .collect(),
        penetration_m: penetration.max(0.0),
        foot_contact_fraction: contact as f64 / foot_frames.max(1) as f64,
        foot_slide_median_m_per_sec: median(&mut slides),
        foot_slide_p95_m_per_sec: percentile(&mut slides, 0.95),
        foot_float_median_m: median(&mut floats),
    }
}
