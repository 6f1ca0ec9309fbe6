//! Rewards: the seed paper's (default) and BeyondMimic's, each a weighted sum of small terms.
//!
//! Every term is a function of plain numbers, documented with its formula; [`seed_reward`] and
//! [`beyond_mimic_reward`] assemble them from a [`Snapshot`].

use understudy_motion::{Quat, Vec3};

use crate::config::{BeyondMimicReward, SeedReward};
use crate::geometry::angle_between;
use crate::task::{RootRelative, Snapshot, TaskSpec, reanchor};

/// `exp(−α · squared_error)`.
pub fn exp_kernel(alpha: f64, squared_error: f64) -> f64 {
    (-alpha * squared_error).exp()
}

/// Σᵢ angle(qᵢ, q_refᵢ)²: the seed's pose error (angles of the quaternion differences, radians).
pub fn pose_error(quat: &[Quat], reference: &[Quat]) -> f64 {
    quat.iter().zip(reference).map(|(q, r)| angle_between(q, r).powi(2)).sum()
}

/// Σᵢ ‖aᵢ − bᵢ‖² over paired vectors.
pub fn squared_distance_sum(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm_squared()).sum()
}

/// Σⱼ max(0, qⱼ − q_maxⱼ)² + max(0, q_minⱼ − qⱼ)²: the seed's joint-limit penalty (before weight).
pub fn limit_violation_squared(joint_pos: &[f64], range: &[[f64; 2]]) -> f64 {
    joint_pos.iter().zip(range).map(|(q, r)| (q - r[1]).max(0.0).powi(2) + (r[0] - q).max(0.0).powi(2)).sum()
}

/// Σⱼ max(0, qⱼ − q_maxⱼ) + max(0, q_minⱼ − qⱼ): mjlab's joint-limit penalty (before weight).
pub fn limit_violation(joint_pos: &[f64], range: &[[f64; 2]]) -> f64 {
    joint_pos.iter().zip(range).map(|(q, r)| (q - r[1]).max(0.0) + (r[0] - q).max(0.0)).sum()
}

/// ‖a_t − a_{t−1}‖².
pub fn action_rate(action: &[f64], last_action: &[f64]) -> f64 {
    action.iter().zip(last_action).map(|(a, b)| (a - b).powi(2)).sum()
}

/// A reward's terms, in the order of its `TERMS` names, and their weighted total.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardTerms {
    pub values: Vec<f64>,
    pub total: f64,
}

/// Names of [`seed_reward`]'s terms.
pub const SEED_TERMS: [&str; 7] = ["pose", "velocity", "end_effector", "com", "joint_limit", "smoothness", "contact"];

/// The seed's reward, `r_I − r_limit − r_smooth − r_contact` with
/// `r_I = w_p r_p + w_v r_v + w_e r_e + w_c r_c`; all poses and velocities root-relative.
/// `robot` and `reference` are the snapshot's bodies already expressed in the root frame.
pub fn seed_reward(
    w: &SeedReward,
    spec: &TaskSpec,
    snapshot: &Snapshot<'_>,
    robot: &RootRelative,
    reference: &RootRelative,
) -> RewardTerms {
    let (rb, fb) = (&robot.bodies, &reference.bodies);
    let r_pose = exp_kernel(w.alpha_pose, pose_error(&rb.quat, &fb.quat));
    let r_vel = exp_kernel(w.alpha_velocity, squared_distance_sum(&rb.ang_vel, &fb.ang_vel));
    let ee_error: f64 = spec.end_effectors.iter().map(|&e| (rb.pos[e] - fb.pos[e]).norm_squared()).sum();
    let r_ee = exp_kernel(w.alpha_end_effector, ee_error);
    let r_com = exp_kernel(w.alpha_com, (robot.com - reference.com).norm_squared());
    let limit = w.w_limit * limit_violation_squared(snapshot.joint_pos, &spec.joint_range);
    let smooth = w.w_smooth * action_rate(snapshot.action, snapshot.last_action);
    let contact = w.w_contact * snapshot.forbidden_contact_links as f64;
    let imitation = w.w_pose * r_pose + w.w_velocity * r_vel + w.w_end_effector * r_ee + w.w_com * r_com;
    RewardTerms {
        values: vec![r_pose, r_vel, r_ee, r_com, limit, smooth, contact],
        total: imitation - limit - smooth - contact,
    }
}

/// Names of [`beyond_mimic_reward`]'s terms (BeyondMimic's nine, then understudy's optional
/// narrower body-position term, last so the nine keep their places).
pub const BEYOND_MIMIC_TERMS: [&str; 10] = [
    "anchor_pos",
    "anchor_ori",
    "body_pos",
    "body_ori",
    "body_lin_vel",
    "body_ang_vel",
    "action_rate",
    "joint_limit",
    "undesired_contacts",
    "body_pos_fine",
];

/// BeyondMimic's reward: anchor position/orientation in the world, tracked-body poses relative to
/// the anchor (means over bodies), tracked-body velocities in the world, each `exp(−e/σ²)`, plus
/// action-rate, soft joint-limit and undesired-contact penalties, and the body positions again under
/// a narrower kernel (weight 0 unless configured; it pays from `fine_from_s` into the episode, the
/// term itself reported throughout); the weighted sum times the control step when `scale_by_dt`.
pub fn beyond_mimic_reward(w: &BeyondMimicReward, spec: &TaskSpec, s: &Snapshot<'_>) -> RewardTerms {
    let a = spec.anchor;
    let kernel = |sigma: f64, e: f64| exp_kernel(1.0 / (sigma * sigma), e);
    let anchor_pos = kernel(w.sigma_anchor_pos_m, (s.reference.pos[a] - s.robot.pos[a]).norm_squared());
    let anchor_ori = kernel(w.sigma_anchor_ori_rad, angle_between(&s.reference.quat[a], &s.robot.quat[a]).powi(2));
    let n = spec.tracked.len().max(1) as f64;
    let (mut pos_e, mut ori_e, mut lin_e, mut ang_e) = (0.0, 0.0, 0.0, 0.0);
    for &b in &spec.tracked {
        let (ref_pos, ref_quat) = reanchor(s.reference, s.robot, a, b);
        pos_e += (ref_pos - s.robot.pos[b]).norm_squared();
        ori_e += angle_between(&ref_quat, &s.robot.quat[b]).powi(2);
        lin_e += (s.reference.lin_vel[b] - s.robot.lin_vel[b]).norm_squared();
        ang_e += (s.reference.ang_vel[b] - s.robot.ang_vel[b]).norm_squared();
    }
    let values = vec![
        anchor_pos,
        anchor_ori,
        kernel(w.sigma_body_pos_m, pos_e / n),
        kernel(w.sigma_body_ori_rad, ori_e / n),
        kernel(w.sigma_body_lin_vel, lin_e / n),
        kernel(w.sigma_body_ang_vel, ang_e / n),
        action_rate(s.action, s.last_action),
        limit_violation(s.joint_pos, &spec.soft_joint_range),
        s.undesired_contact_bodies as f64,
        kernel(w.sigma_body_pos_fine_m, pos_e / n),
    ];
    let weights = [
        w.w_anchor_pos,
        w.w_anchor_ori,
        w.w_body_pos,
        w.w_body_ori,
        w.w_body_lin_vel,
        w.w_body_ang_vel,
        w.w_action_rate,
        w.w_joint_limit,
        w.w_undesired_contacts,
        if s.episode_steps as f64 * spec.control_dt >= w.fine_from_s { w.w_body_pos_fine } else { 0.0 },
    ];
    let sum: f64 = values.iter().zip(weights).map(|(v, w)| v * w).sum();
    let total = if w.scale_by_dt { sum * spec.control_dt } else { sum };
    RewardTerms { values, total }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_error_is_the_sum_of_squared_angles() {
        let q = [Quat::from_euler_angles(0.3, 0.0, 0.0), Quat::identity()];
        let r = [Quat::identity(), Quat::from_euler_angles(0.0, 0.0, -0.4)];
        assert!((pose_error(&q, &r) - (0.09 + 0.16)).abs() < 1e-12);
    }

    #[test]
    fn limit_penalties_count_only_what_lies_outside() {
        let range = [[-1.0, 1.0], [0.0, 2.0]];
        assert_eq!(limit_violation_squared(&[0.5, 1.0], &range), 0.0);
        assert!((limit_violation_squared(&[1.5, -0.25], &range) - (0.25 + 0.0625)).abs() < 1e-12);
        assert!((limit_violation(&[1.5, -0.25], &range) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn action_rate_and_kernel() {
        assert!((action_rate(&[1.0, 2.0], &[0.5, 2.5]) - 0.5).abs() < 1e-12);
        assert_eq!(exp_kernel(2.0, 0.0), 1.0);
        assert!((exp_kernel(2.0, 0.5) - (-1.0f64).exp()).abs() < 1e-12);
    }
}
