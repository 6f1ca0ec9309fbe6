//! Human motion → robot motion: keypoints, chain scaling, two-stage IK, ground alignment, report.

use serde::{Deserialize, Serialize};
use understudy_motion::{HumanMotion, MotionError, Quat, RobotMotion, Skeleton, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::assess::{FeetDown, JointStats, Posed, SelfCollision, add_self_collisions, median, percentile};
use crate::contact::ContactPoint;
use crate::map::{KEYPOINT_PARENTS, MIN_SECONDARY_ANGLE_DEG, RetargetMap, STAGES, Scaling, construct_frame, stature};
use crate::preset::{KEYPOINTS, PresetError, SkeletonPreset};
use crate::{BodyTarget, IkSolver, Separation, contact};

/// Rounds of detect-and-separate per frame after the IK stages, at most (a guard: a round runs only
/// while something touches; LAFAN1 walk4's hands brushing its hips need up to 10).
const SELF_COLLISION_ROUNDS: usize = 16;
/// Gap (metres) a separated pair is pushed to beyond mere contact.
const SELF_COLLISION_CLEARANCE_M: f64 = 0.01;
/// Weight of a separation task: above every tracking weight, so avoiding the body wins.
const SELF_COLLISION_WEIGHT: f64 = 5000.0;
/// Share of a bone target's weight a fully locked foot below it takes away: all of it let a
/// kneeling clip's pelvis jump 1.8 m/s as locks began; none of it, feet slid 9 mm/s.
const LOCKED_BONE_RELEASE: f64 = 0.5;
/// Tracking weights are scaled by this in a separation round after one that made no progress.
const STUCK_TRACKING_SCALE: f64 = 0.1;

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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QualityReport {
    pub preset: String,
    pub frames: usize,
    pub fps: f64,
    /// The human's stature measured on its keypoints ([`crate::map::stature`]) and the robot's
    /// over it (the uniform scale).
    pub human_stature_m: f64,
    pub stature_ratio: f64,
    pub ik_iterations_per_frame: f64,
    /// Joint limits, speed and acceleration.
    #[serde(flatten)]
    pub joints: JointStats,
    /// Distance between each robot keypoint and its scaled human target, all keypoints and frames.
    pub keypoint_error_mean_m: f64,
    pub keypoint_error_max_m: f64,
    pub keypoint_errors: Vec<KeypointError>,
    /// Deepest any collision geometry goes below the floor.
    pub penetration_m: f64,
    /// The heels and toes in their detected contacts (see [`crate::contact`]).
    #[serde(flatten)]
    pub feet: FeetDown,
    /// Body pairs whose collision geometry interpenetrates, with the number of frames and the
    /// deepest penetration.
    pub self_collisions: Vec<SelfCollision>,
    /// Frames that hold the previous frame's pose because separating a self-contact failed.
    #[serde(default)]
    pub collision_held_frames: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KeypointError {
    pub keypoint: String,
    pub mean_m: f64,
    pub max_m: f64,
}

pub struct Retargeted {
    pub motion: RobotMotion,
    pub report: QualityReport,
}

/// Whether keypoint `keypoint` is `ancestor` or below it in [`KEYPOINT_PARENTS`].
fn is_at_or_below(keypoint: usize, ancestor: usize) -> bool {
    let mut at = Some(keypoint);
    while let Some(k) = at {
        if k == ancestor {
            return true;
        }
        at = KEYPOINT_PARENTS[k];
    }
    false
}

/// Sum of rest-offset lengths from `joint` up to its ancestor `ancestor`; `None` if it is not one.
fn rest_path_length(skeleton: &Skeleton, joint: usize, ancestor: usize) -> Option<f64> {
    let mut length = 0.0;
    let mut at = joint;
    while at != ancestor {
        let j = &skeleton.joints()[at];
        length += j.rest_offset.norm();
        at = j.parent?;
    }
    Some(length)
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

    // Bone lengths between keypoints: along the skeleton's rest offsets where the parent keypoint is
    // an ancestor (constant, pose-free), else the median posed distance.
    let bones: Vec<f64> = (0..k)
        .map(|i| match KEYPOINT_PARENTS[i] {
            None => 0.0,
            Some(parent) => rest_path_length(skeleton, joints[i], joints[parent]).unwrap_or_else(|| {
                let mut lengths: Vec<f64> =
                    (0..frames).map(|t| (human_kp[t * k + i] - human_kp[t * k + parent]).norm()).collect();
                median(&mut lengths)
            }),
        })
        .collect();
    let human_leg = 0.5 * (bones[2] + bones[3] + bones[6] + bones[7]);
    if human_leg < 1e-3 {
        return Err(RetargetError::DegenerateLegs(human_leg));
    }
    let human_stature = stature(&bones);
    let ratio = map.stature_m / human_stature;
    let mut feet: Vec<f64> = (0..frames)
        .map(|t| [3, 4, 7, 8].iter().map(|&i| human_kp[t * k + i].z).fold(f64::INFINITY, f64::min))
        .collect();
    let human_floor = percentile(&mut feet, 0.05);

    let mut targets = vec![Vec3::zeros(); frames * k];
    for t in 0..frames {
        let h = &human_kp[t * k..(t + 1) * k];
        let out = &mut targets[t * k..(t + 1) * k];
        let f_root = map.scale_factors[0] * ratio;
        out[0] = Vec3::new(f_root * h[0].x, f_root * h[0].y, f_root * (h[0].z - human_floor));
        for i in 1..k {
            out[i] = match map.scaling {
                Scaling::Uniform => out[0] + (h[i] - h[0]) * (map.scale_factors[i] * ratio),
                Scaling::Chain => {
                    let parent = KEYPOINT_PARENTS[i].unwrap_or(0);
                    let direction = (h[i] - h[parent]).try_normalize(1e-9).unwrap_or_else(Vec3::zeros);
                    out[parent] + direction * map.bone_lengths_m[i]
                }
            };
        }
    }

    // On the floor: each foot's low level at the robot's flat-foot heights; then contacts locked.
    let dt = human.fps().frame_time_secs();
    let lift = map
        .contact_points
        .iter()
        .map(|point| {
            let mut z: Vec<f64> = (0..frames).map(|t| targets[t * k + point.keypoint].z).collect();
            point.flat_height_m - percentile(&mut z, 0.05)
        })
        .sum::<f64>()
        / map.contact_points.len() as f64;
    targets.iter_mut().for_each(|p| p.z += lift);
    let lock_strength: Vec<(ContactPoint, Vec<f64>)> = map
        .contact_points
        .iter()
        .map(|point| {
            let down = contact::detect(&targets, k, *point, dt, &map.contact);
            (*point, contact::lock(&mut targets, k, *point, &down, dt, &map.contact))
        })
        .collect();

    // Per keypoint, the contact points at or below it (whose locks release its bone).
    let locks_below: Vec<Vec<usize>> = (0..k)
        .map(|i| (0..lock_strength.len()).filter(|&c| is_at_or_below(lock_strength[c].0.keypoint, i)).collect())
        .collect();

    // Two-stage IK per frame, warm-started.
    let mut solver = IkSolver::new(robot, map.ik);
    let mut kin = Kinematics::new(robot);
    // Each frame with the secondary direction this skeleton gives it (see `Frame::fallback`).
    let frames_used: Vec<crate::map::Frame> = map
        .frames
        .iter()
        .map(|f| {
            if f.fallback.is_none() {
                return f.clone();
            }
            let mut angles: Vec<f64> = (0..frames)
                .filter_map(|t| {
                    let p = &targets[t * k..(t + 1) * k];
                    let (a, b) = (p[f.primary[1]] - p[f.primary[0]], p[f.secondary[1]] - p[f.secondary[0]]);
                    let cos = a.dot(&b) / (a.norm() * b.norm());
                    cos.is_finite().then(|| cos.abs().min(1.0).acos().to_degrees())
                })
                .collect();
            if median(&mut angles) < MIN_SECONDARY_ANGLE_DEG { f.with_fallback() } else { f.clone() }
        })
        .collect();
    let pelvis_frame = frames_used.iter().find(|f| f.body == map.keypoints[0].0);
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
    let mut all_qpos: Vec<Vec<f64>> = Vec::with_capacity(frames);
    let mut iterations = 0usize;
    let mut stage_targets: Vec<BodyTarget> = Vec::with_capacity(k + map.frames.len());
    let mut soft_targets: Vec<BodyTarget> = Vec::with_capacity(k + map.frames.len());
    // Per frame: body pairs still interpenetrating, with their depths (the floor lift below moves
    // the whole robot, so it leaves these as they are).
    let mut touching: Vec<Vec<(usize, usize, f64)>> = Vec::with_capacity(frames);
    let mut held = 0usize;
    // The floor's pushes of the last frame, kept for the next one's IK stages: a limb resting on
    // the floor (a knee while kneeling) is then held above it from the start, instead of being
    // tracked into it and pushed out again by whatever moves cheapest (seen: the pelvis, jumping
    // 5 cm between frames).
    let mut floor_pushes: Vec<Separation> = Vec::new();
    for t in 0..frames {
        solver.set_history((t >= 2).then(|| (&all_qpos[t - 2][..], &all_qpos[t - 1][..], dt)));
        solver.set_separations(floor_pushes.clone());
        for stage in 0..STAGES {
            stage_targets.clear();
            for (i, (body, point, weights)) in map.keypoints.iter().enumerate() {
                // Locked feet weigh more, so the rest of the body gives way to them.
                let mut weight = weights[stage];
                for (point, strength) in &lock_strength {
                    if i == point.keypoint {
                        weight *= 1.0 + (map.contact.locked_weight_gain - 1.0) * strength[t];
                    }
                }
                if weight > 0.0 {
                    let position = Some((targets[t * k + i], weight));
                    stage_targets.push(BodyTarget {
                        body: *body,
                        point_in_body: *point,
                        position,
                        orientation: None,
                        relative_to: None,
                    });
                }
                // The bone from the parent keypoint along the human's. A foot locked below it
                // releases part of it: the lock decides where that leg goes.
                let held = locks_below[i].iter().map(|&c| lock_strength[c].1[t]).fold(0.0, f64::max);
                let bone_weight = map.bone_weights[i][stage] * (1.0 - LOCKED_BONE_RELEASE * held);
                if let (true, Some(parent)) = (bone_weight > 0.0, KEYPOINT_PARENTS[i]) {
                    let human_bone = human_kp[t * k + i] - human_kp[t * k + parent];
                    if let Some(direction) = human_bone.try_normalize(1e-9) {
                        let (parent_body, parent_point, _) = map.keypoints[parent];
                        stage_targets.push(BodyTarget {
                            body: *body,
                            point_in_body: *point,
                            position: Some((direction * map.bone_lengths_m[i], bone_weight)),
                            orientation: None,
                            relative_to: Some((parent_body, parent_point)),
                        });
                    }
                }
            }
            for f in &frames_used {
                if f.weights[stage] > 0.0
                    && let Some(q) = frame_target(t, f)
                {
                    stage_targets.push(BodyTarget::at_origin(f.body, None, Some((q, f.weights[stage]))));
                }
            }
            let window = (t > 0).then_some((&previous[..], dt));
            iterations += solver.solve(&mut qpos, window, &stage_targets).iterations;
        }
        // Self-collisions and limbs in the floor: push the touching bodies apart (and up out of the
        // floor) and solve the last stage again, until nothing touches (each round adds the
        // contacts it finds). What still touches itself after the last round is kept for the
        // report; what is still in the floor is left to the whole-body lift below.
        let mut separations = floor_pushes.clone();
        let mut stuck = false;
        for round in 0..=SELF_COLLISION_ROUNDS {
            kin.set_qpos(&qpos);
            kin.forward();
            let contacts = kin.self_contacts();
            let in_floor: Vec<(usize, Vec3)> =
                kin.collision_low_points().filter(|(_, low)| low.z < -map.contact.floor_tolerance_m).collect();
            if contacts.is_empty() && (in_floor.is_empty() || round == SELF_COLLISION_ROUNDS) {
                touching.push(Vec::new());
                break;
            }
            if round == SELF_COLLISION_ROUNDS {
                // Separation failed (seen where a hand enters a convex hull's concave side): the
                // frame holds the last one's pose, which touched nothing, so the motion never
                // passes through the body. Without such a frame the contact is reported.
                if t > 0 && touching[t - 1].is_empty() {
                    qpos.copy_from_slice(&previous);
                    held += 1;
                    touching.push(Vec::new());
                } else {
                    touching.push(Kinematics::pair_depths(&contacts));
                }
                break;
            }
            let local = |body: usize, point: Vec3| kin.body_quat(body).inverse() * (point - kin.body_pos(body));
            separations.extend(contacts.iter().map(|c| Separation {
                bodies: c.bodies.map(Some),
                points_in_body: [local(c.bodies[0], c.position), local(c.bodies[1], c.position)],
                normal: c.normal,
                required_m: c.depth_m + SELF_COLLISION_CLEARANCE_M,
                weight: SELF_COLLISION_WEIGHT,
            }));
            separations.extend(in_floor.iter().map(|&(body, low)| Separation {
                bodies: [None, Some(body)],
                points_in_body: [Vec3::new(low.x, low.y, 0.0), local(body, low)],
                normal: Vec3::z(),
                required_m: 0.0,
                weight: SELF_COLLISION_WEIGHT,
            }));
            solver.set_separations(separations.clone());
            let window = (t > 0).then_some((&previous[..], dt));
            // A round that could not lower the cost is stuck between a separation and the tracking
            // (seen with several joints at their limits): the next one tracks at a tenth of the
            // weight, so avoiding the body wins.
            if stuck {
                soft_targets.clear();
                soft_targets.extend(stage_targets.iter().map(|t| BodyTarget {
                    position: t.position.map(|(p, w)| (p, w * STUCK_TRACKING_SCALE)),
                    orientation: t.orientation.map(|(q, w)| (q, w * STUCK_TRACKING_SCALE)),
                    ..*t
                }));
            }
            let report = solver.solve(&mut qpos, window, if stuck { &soft_targets } else { &stage_targets });
            stuck = report.final_cost > report.initial_cost * (1.0 - map.ik.min_relative_improvement);
            iterations += report.iterations;
        }
        floor_pushes.clear();
        floor_pushes.extend(separations.iter().filter(|s| s.bodies[0].is_none()));
        solver.set_separations(Vec::new());
        all_qpos.push(qpos.clone());
        previous.copy_from_slice(&qpos);
    }

    // No penetration: a frame whose lowest collision point is below the floor is lifted by that much.
    for q in &mut all_qpos {
        kin.set_qpos(q);
        kin.forward();
        let lowest = kin.lowest_collision_point();
        if lowest < 0.0 {
            q[2] -= lowest;
        }
    }

    let root_pos: Vec<Vec3> = all_qpos.iter().map(|q| Vec3::new(q[0], q[1], q[2])).collect();
    let root_quat: Vec<Quat> =
        all_qpos.iter().map(|q| Quat::new_normalize(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]))).collect();
    let joint_pos: Vec<f64> =
        all_qpos.iter().flat_map(|q| robot.joints().iter().map(move |j| q[j.qpos_index])).collect();
    let motion = RobotMotion::new(human.fps(), robot.joint_names().clone(), root_pos, root_quat, joint_pos)?;
    let contacts: Vec<Vec<bool>> = lock_strength.iter().map(|(_, s)| s.iter().map(|x| *x >= 1.0).collect()).collect();
    let report = quality(
        robot,
        map,
        &motion,
        &targets,
        &contacts,
        &touching,
        preset,
        ratio,
        human_stature,
        iterations as f64 / frames as f64,
    );
    let report = QualityReport { collision_held_frames: held, ..report };
    Ok(Retargeted { motion, report })
}

#[allow(clippy::too_many_arguments)]
fn quality(
    robot: &Robot,
    map: &RetargetMap,
    motion: &RobotMotion,
    targets: &[Vec3],
    contacts: &[Vec<bool>],
    touching: &[Vec<(usize, usize, f64)>],
    preset: &SkeletonPreset,
    stature_ratio: f64,
    human_stature_m: f64,
    ik_iterations_per_frame: f64,
) -> QualityReport {
    let frames = motion.frames();
    let dt = motion.fps().frame_time_secs();
    let joints = JointStats::of(robot, motion);
    let k = KEYPOINTS.len();
    let mut self_collisions: Vec<SelfCollision> = Vec::new();
    let posed = Posed::of(robot, map, motion, |t, _| add_self_collisions(&mut self_collisions, robot, t, &touching[t]));
    let errors: Vec<Vec<f64>> =
        (0..k).map(|i| (0..frames).map(|t| (posed.points[t * k + i] - targets[t * k + i]).norm()).collect()).collect();
    let all: Vec<f64> = errors.iter().flatten().copied().collect();
    QualityReport {
        preset: preset.family.clone(),
        frames,
        fps: motion.fps().get(),
        human_stature_m,
        stature_ratio,
        ik_iterations_per_frame,
        joints,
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
        penetration_m: posed.penetration_m,
        feet: posed.feet_down(map, contacts, dt),
        self_collisions,
        collision_held_frames: 0,
    }
}
