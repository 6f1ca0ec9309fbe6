//! A human clip the project authors (no mocap copied): a person of average proportions standing,
//! raising the right arm to the side and waving. Joint names follow LAFAN1, so it is read as any
//! mocap file would be.

use understudy_motion::{Fps, HumanMotion, MotionError, Quat, Skeleton, SkeletonJoint, Vec3};

/// (name, parent, rest offset in metres: Z-up, x forward, y left), proportions after Winter's
/// anthropometric tables for a 1.75 m adult.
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
    ("LeftHand", Some(16), [0.0, 0.0, -0.25]),
    ("RightShoulder", Some(11), [0.0, -0.04, 0.12]),
    ("RightArm", Some(18), [0.0, -0.14, 0.0]),
    ("RightForeArm", Some(19), [0.0, 0.0, -0.29]),
    ("RightHand", Some(20), [0.0, 0.0, -0.25]),
];

const FPS: f64 = 30.0;
const DURATION_SECS: f64 = 4.4;

/// Minimum-jerk ease from 0 to 1 over `[start, end]`.
fn ease(t: f64, start: f64, end: f64) -> f64 {
    let tau = ((t - start) / (end - start)).clamp(0.0, 1.0);
    tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
}

/// Local rotation of each joint at time `t` (seconds).
fn pose(t: f64, joint: &str) -> Quat {
    let raise = ease(t, 0.2, 1.4) - ease(t, 3.2, 4.3);
    let wave = (2.0 * std::f64::consts::PI * (t - 1.4) / 1.0).sin() * (ease(t, 1.4, 1.7) - ease(t, 2.9, 3.2));
    match joint {
        // Abduct the right arm about the forward axis (y → −y side), elbow bent, hand waving.
        "RightArm" => Quat::from_axis_angle(&Vec3::x_axis(), -2.0 * raise),
        "RightForeArm" => Quat::from_axis_angle(&Vec3::x_axis(), -0.6 * raise + 0.45 * wave),
        "LeftArm" => Quat::from_axis_angle(&Vec3::x_axis(), 0.12 * raise),
        // A slight weight shift to the left while waving.
        "Hips" => Quat::from_axis_angle(&Vec3::x_axis(), 0.03 * raise),
        "LeftUpLeg" | "RightUpLeg" => Quat::from_axis_angle(&Vec3::x_axis(), -0.03 * raise),
        _ => Quat::identity(),
    }
}

pub fn wave() -> Result<HumanMotion, MotionError> {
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
    )?;
    let frames = (DURATION_SECS * FPS).round() as usize + 1;
    let mut positions = Vec::with_capacity(frames * JOINTS.len());
    let mut orientations = Vec::with_capacity(frames * JOINTS.len());
    for frame in 0..frames {
        let t = frame as f64 / FPS;
        let mut global_pos: Vec<Vec3> = Vec::with_capacity(JOINTS.len());
        let mut global_rot: Vec<Quat> = Vec::with_capacity(JOINTS.len());
        for (name, parent, offset) in JOINTS {
            let local = pose(t, name);
            let (pos, rot) = match parent {
                Some(p) => (global_pos[*p] + global_rot[*p] * Vec3::from(*offset), global_rot[*p] * local),
                None => (Vec3::from(*offset), local),
            };
            global_pos.push(pos);
            global_rot.push(rot);
        }
        positions.extend(global_pos);
        orientations.extend(global_rot);
    }
    HumanMotion::new(skeleton, Fps::new(FPS)?, positions, orientations, None)
}
