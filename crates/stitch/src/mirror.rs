use understudy_motion::{Quat, RobotMotion, Vec3};
use understudy_robot::Robot;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MirrorError {
    #[error("robot `{0}` has no [mirror] table in its config")]
    NoTable(String),
    #[error(transparent)]
    Motion(#[from] understudy_motion::MotionError),
}

/// The motion reflected across the world x–z plane: root `y → −y`, root rotation
/// `(w, x, y, z) → (w, −x, y, −z)` (an axial vector's reflection), left and right joints swapped
/// and roll/yaw joints negated per the robot's mirror table. Mirroring twice is the identity.
pub fn mirror(robot: &Robot, motion: &RobotMotion) -> Result<RobotMotion, MirrorError> {
    let table = robot.config().mirror.as_ref().ok_or_else(|| MirrorError::NoTable(robot.name().to_owned()))?;
    let names = motion.joint_names();
    let index = |name: &str| names.iter().position(|n| n == name);
    let n = names.len();
    let mut source: Vec<usize> = (0..n).collect();
    for [left, right] in &table.pairs {
        if let (Some(l), Some(r)) = (index(left), index(right)) {
            source[l] = r;
            source[r] = l;
        }
    }
    let sign: Vec<f64> = names.iter().map(|name| if table.negate.contains(name) { -1.0 } else { 1.0 }).collect();
    let root_pos = motion.root_pos().iter().map(|p| Vec3::new(p.x, -p.y, p.z)).collect();
    let root_quat = motion
        .root_quat()
        .iter()
        .map(|q| Quat::new_unchecked(nalgebra::Quaternion::new(q.w, -q.i, q.j, -q.k)))
        .collect();
    let mut joint_pos = Vec::with_capacity(motion.joint_pos().len());
    for t in 0..motion.frames() {
        let frame = motion.joint_pos_at(t);
        joint_pos.extend((0..n).map(|j| sign[j] * frame[source[j]]));
    }
    Ok(RobotMotion::new(motion.fps(), names.clone(), root_pos, root_quat, joint_pos)?)
}
