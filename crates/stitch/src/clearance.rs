//! Keeping a transition's limbs out of the body.
//!
//! A transition interpolates every joint on its own, so a hand that goes from a guard in front of
//! the chest to a hip on the floor can pass through the pelvis on the way; the simulator's
//! collisions then stop the robot where the reference goes on. [`clear_transition`] finds the
//! transition frame where the robot's bodies go deepest into each other (beyond what the clips'
//! own end frames already have), moves the joints there until they part, and spreads that change
//! over the transition with a bump that is flat at both ends, so the seams keep their positions,
//! speeds and accelerations. It repeats until no frame interpenetrates or it gives up.
//!
//! Only joints that do not move a foot are moved (the feet carry the robot), each in inverse
//! proportion to the mass it carries, so a wrist gives way before a shoulder and a shoulder
//! before the waist, and none beyond the tracking reward's soft limits.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};
use understudy_motion::{Quat, Vec3};
use understudy_robot::{Kinematics, Robot, SelfContact};

use crate::quintic::bump;

/// Interpenetration a transition may add to the clips' own at their ends before it counts, metres.
const TOLERANCE_M: f64 = 0.002;
/// Clearance a push aims for beyond touching, metres.
const MARGIN_M: f64 = 0.01;
/// Bumps per transition before giving up.
const MAX_ROUNDS: usize = 8;
/// Linearized steps of one push.
const PUSH_STEPS: usize = 12;
/// Damping of the push's least-squares step.
const DAMPING: f64 = 1e-6;

/// What clearing did to one transition.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Clearance {
    /// Transition frames where bodies interpenetrated beyond the clips' ends, before and after.
    pub frames_before: usize,
    pub frames_after: usize,
    /// The deepest such interpenetration before and after, metres.
    pub depth_before_m: f64,
    pub depth_after_m: f64,
}

/// A robot configuration: root pose and joint positions in robot order.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pose<'a> {
    pub root_pos: Vec3,
    pub root_quat: Quat,
    pub joints: &'a [f64],
}

struct Clearer<'r> {
    robot: &'r Robot,
    kinematics: Kinematics<'r>,
    /// Deepest interpenetration of each body pair at the clips' ends.
    allowance: HashMap<(usize, usize), f64>,
    /// Per joint: how freely a push moves it (0: never).
    mobility: Vec<f64>,
    /// Per joint: the range a push keeps it in (the tracking reward's soft limits).
    soft: Vec<[f64; 2]>,
    jac_a: Vec<f64>,
    jac_b: Vec<f64>,
}

impl<'r> Clearer<'r> {
    fn new(robot: &'r Robot, ends: [Pose<'_>; 2]) -> Self {
        let feet: Vec<usize> = ["left_foot", "right_foot"].iter().filter_map(|role| robot.end_effector(role)).collect();
        let mobility = (0..robot.joints().len())
            .map(|j| {
                let body = robot.joint_body(j);
                if feet.iter().any(|&foot| robot.is_in_subtree(foot, body)) {
                    0.0
                } else {
                    1.0 / robot.subtree_mass_kg(body).max(1e-3)
                }
            })
            .collect();
        let soft = robot.soft_ranges();
        let nv = robot.nv();
        let mut clearer = Self {
            robot,
            kinematics: Kinematics::new(robot),
            allowance: HashMap::new(),
            mobility,
            soft,
            jac_a: vec![0.0; 3 * nv],
            jac_b: vec![0.0; 3 * nv],
        };
        for end in ends {
            let contacts = clearer.contacts(&end);
            for (a, b, depth) in Kinematics::pair_depths(&contacts) {
                let allowed = clearer.allowance.entry((a, b)).or_insert(0.0);
                *allowed = allowed.max(depth);
            }
        }
        clearer
    }

    /// Joint `j` moved from `from` to `to`, kept within its soft range (or no further out of it
    /// than it was).
    fn limited(&self, j: usize, from: f64, to: f64) -> f64 {
        let [low, high] = self.soft[j];
        to.clamp(low.min(from), high.max(from))
    }

    fn contacts(&mut self, pose: &Pose<'_>) -> Vec<SelfContact> {
        self.kinematics.set_configuration(&pose.root_pos, &pose.root_quat, pose.joints);
        self.kinematics.forward();
        self.kinematics.self_contacts()
    }

    /// The contacts at `pose` that go deeper than the clips' ends allow, with how much deeper.
    fn excess(&mut self, pose: &Pose<'_>) -> Vec<(SelfContact, f64)> {
        let contacts = self.contacts(pose);
        contacts
            .into_iter()
            .filter_map(|c| {
                let excess = c.depth_m - self.allowance.get(&pair(&c)).copied().unwrap_or(0.0);
                (excess > TOLERANCE_M).then_some((c, excess))
            })
            .collect()
    }

    /// Joint changes that part the bodies at `pose`: damped, mobility-weighted least squares on
    /// the contacts' separations, relinearized until no excess contact is left.
    fn push(&mut self, pose: &Pose<'_>) -> Vec<f64> {
        let joints = self.robot.joints();
        let mut q = pose.joints.to_vec();
        for _ in 0..PUSH_STEPS {
            let current = Pose { joints: &q, ..*pose };
            let excess = self.excess(&current);
            if excess.is_empty() {
                break;
            }
            // The kinematics now hold `current` (set by `excess`). Rows: each contact's separation
            // rate per joint, on the joints a push may move.
            let nv = self.robot.nv();
            let mut rates = DMatrix::<f64>::zeros(excess.len(), joints.len());
            let mut wanted = DVector::zeros(excess.len());
            for (r, (contact, amount)) in excess.iter().enumerate() {
                let [a, b] = contact.bodies;
                self.kinematics.point_jacobian_into(a, &contact.position, &mut self.jac_a);
                self.kinematics.point_jacobian_into(b, &contact.position, &mut self.jac_b);
                for (j, joint) in joints.iter().enumerate() {
                    let d = joint.dof_index;
                    if self.mobility[j] > 0.0 {
                        rates[(r, j)] =
                            (0..3).map(|k| contact.normal[k] * (self.jac_b[k * nv + d] - self.jac_a[k * nv + d])).sum();
                    }
                }
                wanted[r] = amount + MARGIN_M;
            }
            // The smallest change in Σ Δq²/m that reaches the separations: Δq = M Aᵀ (A M Aᵀ + λI)⁻¹ r.
            let weighted = &rates * DMatrix::from_diagonal(&DVector::from_column_slice(&self.mobility));
            let gram: DMatrix<f64> =
                &weighted * rates.transpose() + DMatrix::identity(excess.len(), excess.len()) * DAMPING;
            let Some(y) = gram.lu().solve(&wanted) else { break };
            let step = weighted.transpose() * y;
            for j in 0..q.len() {
                q[j] = self.limited(j, q[j], q[j] + step[j]);
            }
        }
        q.iter().zip(pose.joints).map(|(a, b)| a - b).collect()
    }
}

fn pair(contact: &SelfContact) -> (usize, usize) {
    let [a, b] = contact.bodies;
    (a.min(b), a.max(b))
}

/// Clears the transition frames (`joint_pos`, `n` joints a frame; roots beside them) of
/// interpenetration the clips' ends (`ends`: the frames before and after) do not already have;
/// with `bend` false it only measures it. Frame `i` of the transition plays at `(i + 1) · dt`;
/// the transition lasts `(frames + 1) · dt`.
pub(crate) fn clear_transition(
    robot: &Robot,
    root_pos: &[Vec3],
    root_quat: &[Quat],
    joint_pos: &mut [f64],
    ends: [Pose<'_>; 2],
    dt: f64,
    bend: bool,
) -> Clearance {
    let n = robot.joints().len();
    let frames = root_pos.len();
    let mut clearer = Clearer::new(robot, ends);
    let duration = (frames + 1) as f64 * dt;
    let scan = |clearer: &mut Clearer<'_>, joint_pos: &[f64]| -> (usize, Option<(usize, f64)>) {
        let mut colliding = 0;
        let mut deepest: Option<(usize, f64)> = None;
        for i in 0..frames {
            let pose = Pose { root_pos: root_pos[i], root_quat: root_quat[i], joints: &joint_pos[i * n..(i + 1) * n] };
            let depth = clearer.excess(&pose).iter().map(|(_, e)| *e).fold(0.0, f64::max);
            if depth > 0.0 {
                colliding += 1;
                if deepest.is_none_or(|(_, d)| depth > d) {
                    deepest = Some((i, depth));
                }
            }
        }
        (colliding, deepest)
    };
    let (frames_before, mut deepest) = scan(&mut clearer, joint_pos);
    let mut report = Clearance {
        frames_before,
        frames_after: frames_before,
        depth_before_m: deepest.map_or(0.0, |(_, d)| d),
        depth_after_m: deepest.map_or(0.0, |(_, d)| d),
    };
    // Each round may touch something else; the best transition seen is the one kept (the
    // interpolated one unless a round improved on it).
    let mut best = (report.depth_after_m, report.frames_after, joint_pos.to_vec());
    for _ in 0..if bend { MAX_ROUNDS } else { 0 } {
        let Some((peak, _)) = deepest else { break };
        let pose =
            Pose { root_pos: root_pos[peak], root_quat: root_quat[peak], joints: &joint_pos[peak * n..(peak + 1) * n] };
        let change = clearer.push(&pose);
        let peak_t = (peak + 1) as f64 * dt;
        for i in 0..frames {
            let w = bump((i + 1) as f64 * dt, peak_t, duration);
            for (j, change) in change.iter().enumerate() {
                let q = joint_pos[i * n + j];
                joint_pos[i * n + j] = clearer.limited(j, q, q + w * change);
            }
        }
        let (colliding, next) = scan(&mut clearer, joint_pos);
        let depth = next.map_or(0.0, |(_, d)| d);
        if (depth, colliding) < (best.0, best.1) {
            best = (depth, colliding, joint_pos.to_vec());
        }
        deepest = next;
    }
    let (depth, colliding, kept) = best;
    joint_pos.copy_from_slice(&kept);
    report.frames_after = colliding;
    report.depth_after_m = depth;
    report
}
