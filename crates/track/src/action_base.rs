//! What an action of zero means: per reference frame, each joint's PD-target offset from the
//! default pose under an [`ActionBase`]. The environment adds it to `default + scale · a`, and the
//! export bakes the same table into the graph, so the two cannot disagree.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SecondOrderConeT, SolverStatus, ZeroConeT};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use rayon::prelude::*;
use understudy_motion::Vec3;
use understudy_robot::{Kinematics, Robot};

use crate::config::ActionBase;
use crate::reference::TrackingReference;

/// A collision geom whose lowest point is this close to the floor (or below it) in the reference
/// may carry weight.
const CONTACT_HEIGHT_M: f64 = 0.05;
/// Per contact, the price of force (per N²) at floor height, growing tenfold every
/// [`CONTACT_PRICE_DECADE_M`] above it: among the ways to carry the body, the lowest geoms carry
/// most, and a geom leaving the floor hands its load over smoothly.
const CONTACT_PRICE: f64 = 1e-4;
const CONTACT_PRICE_DECADE_M: f64 = 0.01;

/// Offsets from the default pose (radians), `frames × joints`, row `f` for the step heading to
/// reference frame `f`; `None` for [`ActionBase::Default`]. Frames are independent, so they are
/// computed in parallel (rayon; the same table whatever the thread count).
pub fn action_base_offsets(robot: &Robot, reference: &TrackingReference, base: ActionBase) -> Option<Vec<f64>> {
    if base == ActionBase::Default {
        return None;
    }
    let joints = robot.joints();
    let feet = joints_carrying_a_foot(robot);
    let torques = || match base {
        ActionBase::Default | ActionBase::Reference => None,
        ActionBase::Feedforward => Some(Torques::Gravity(&feet, robot.model().make_data())),
        ActionBase::InverseDynamics => Some(Torques::Inverse(Box::new(InverseDynamics::new(robot)))),
    };
    let mut table = vec![0.0; reference.frames() * joints.len()];
    table.par_chunks_mut(joints.len()).enumerate().for_each_init(torques, |torques, (f, row)| {
        for ((offset, q), j) in row.iter_mut().zip(reference.joint_pos(f)).zip(joints) {
            *offset = q - j.default_rad;
        }
        if let Some(torques) = torques.as_mut() {
            let (tau, qd) = (torques.at(robot, reference, f), reference.joint_vel(f));
            for (k, (offset, j)) in row.iter_mut().zip(joints).enumerate() {
                *offset += (j.damping * qd[k] + tau[k]) / j.stiffness;
            }
        }
    });
    Some(table)
}

/// The joint torques a base asks the PD controllers for at a reference frame.
enum Torques<'r> {
    /// Gravity's torque at the reference pose on joints that carry no foot (zero on the others).
    Gravity(&'r [bool], MjData<&'r MjModel>),
    Inverse(Box<InverseDynamics<'r>>),
}

impl Torques<'_> {
    /// Per joint (robot order), N·m.
    fn at(&mut self, robot: &Robot, reference: &TrackingReference, f: usize) -> Vec<f64> {
        match self {
            Torques::Gravity(carries_a_foot, data) => {
                // The reference pose at rest: qfrc_bias is then gravity's generalized force alone.
                robot.write_qpos(
                    data.qpos_mut(),
                    &reference.root_pos(f),
                    &reference.root_quat(f),
                    reference.joint_pos(f),
                );
                data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
                data.forward();
                robot
                    .joints()
                    .iter()
                    .zip(carries_a_foot.iter())
                    .map(|(j, &leg)| if leg { 0.0 } else { data.qfrc_bias()[j.dof_index] })
                    .collect()
            }
            Torques::Inverse(dynamics) => dynamics.joint_torques(reference, f),
        }
    }
}

/// Per joint, whether a foot hangs below it (a leg joint), from the robot's foot collision geoms:
/// what such a joint must hold depends on how the weight is shared between the feet.
fn joints_carrying_a_foot(robot: &Robot) -> Vec<bool> {
    let model = robot.model();
    let parents = model.body_parentid();
    let mut leg = vec![false; parents.len()];
    for geom in &robot.config().floor.foot_geoms {
        let Some(g) = model.name_to_id(MjtObjBase::mjOBJ_GEOM, geom) else { continue };
        let mut body = model.geom_bodyid()[g] as usize;
        while body != 0 && !leg[body] {
            leg[body] = true;
            body = parents[body] as usize;
        }
    }
    robot
        .joints()
        .iter()
        .map(|j| {
            let body = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name).map(|id| model.jnt_bodyid()[id]);
            body.is_some_and(|b| leg[b as usize])
        })
        .collect()
}

/// The reference's inverse dynamics with the floor's support: `τ = M q̈ + c − Σ Jₖᵀ fₖ` on the
/// joints, the contact forces `fₖ` chosen inside their friction cones so that they supply what
/// the floating base needs (`Σ Jₖᵀ fₖ = M q̈ + c` on its six coordinates) as nearly as they can.
pub struct InverseDynamics<'r> {
    robot: &'r Robot,
    data: MjData<&'r MjModel>,
    kinematics: Kinematics<'r>,
}

/// What one reference frame asks of the robot ([`InverseDynamics::demand`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Demand {
    /// Per joint (robot order), N·m, before the effort limits.
    pub joint_torques: Vec<f64>,
    /// Force on the floating base that the floor cannot supply (N, world axes): the motion would
    /// need a hand from outside to move so.
    pub unsupported_force: Vec3,
    /// Torque on the floating base that the floor cannot supply (N·m, the root's axes): the
    /// centre of pressure would have to leave the support.
    pub unsupported_torque: Vec3,
    /// Collision geoms near enough to the floor to carry weight.
    pub contacts: usize,
}

/// One floor contact: a point of a collision geom and its translational Jacobian (`3 × nv`).
struct Contact {
    height: f64,
    jacp: Vec<f64>,
}

/// A frame's generalized force requirement and the floor's forces (3 per contact, world frame).
struct Support {
    required: Vec<f64>,
    contacts: Vec<Contact>,
    forces: Vec<f64>,
}

impl Support {
    /// The floor forces' generalized force on coordinate `dof` (`Σ Jₖᵀ fₖ`).
    fn generalized_floor_force(&self, dof: usize, nv: usize) -> f64 {
        self.contacts
            .iter()
            .zip(self.forces.chunks_exact(3))
            .map(|(c, force)| (0..3).map(|r| c.jacp[r * nv + dof] * force[r]).sum::<f64>())
            .sum()
    }
}

impl<'r> InverseDynamics<'r> {
    pub fn new(robot: &'r Robot) -> Self {
        Self { robot, data: robot.model().make_data(), kinematics: Kinematics::new(robot) }
    }

    /// Joint torques (robot order, N·m, within each joint's effort limit) at reference frame `f`.
    pub fn joint_torques(&mut self, reference: &TrackingReference, f: usize) -> Vec<f64> {
        let demand = self.demand(reference, f);
        demand
            .joint_torques
            .iter()
            .zip(self.robot.joints())
            .map(|(tau, j)| tau.clamp(-j.effort_limit_nm, j.effort_limit_nm))
            .collect()
    }

    /// What frame `f` asks of the robot: the joint torques before any effort limit, and the part
    /// of the floating base's need that no floor forces inside their friction cones supply.
    pub fn demand(&mut self, reference: &TrackingReference, f: usize) -> Demand {
        let nv = self.robot.nv();
        let support = self.support(reference, f);
        let left = |dof: usize| support.required[dof] - support.generalized_floor_force(dof, nv);
        Demand {
            joint_torques: self.robot.joints().iter().map(|j| left(j.dof_index)).collect(),
            unsupported_force: Vec3::new(left(0), left(1), left(2)),
            unsupported_torque: Vec3::new(left(3), left(4), left(5)),
            contacts: support.contacts.len(),
        }
    }

    /// What frame `f` requires of the robot (`M q̈ + c`, all `nv` coordinates) and the floor's
    /// share of it.
    fn support(&mut self, reference: &TrackingReference, f: usize) -> Support {
        let robot = self.robot;
        let nv = robot.nv();
        let (qvel, qacc) = (generalized_velocity(reference, f), generalized_acceleration(reference, f));
        robot.write_qpos(self.data.qpos_mut(), &reference.root_pos(f), &reference.root_quat(f), reference.joint_pos(f));
        self.data.qvel_mut().copy_from_slice(&qvel);
        self.data.qacc_mut().copy_from_slice(&qacc);
        self.data.kinematics();
        self.data.com_pos();
        self.data.com_vel();
        let mut required = vec![0.0; nv];
        self.data.rne_into(true, &mut required);
        let model = robot.model();
        for (dof, tau) in required.iter_mut().enumerate() {
            *tau += model.dof_armature()[dof] * qacc[dof] + model.dof_damping()[dof] * qvel[dof];
        }
        let contacts = self.contacts(reference, f);
        let forces = support_forces(&contacts, &required, nv, robot.config().floor.friction);
        Support { required, contacts, forces }
    }

    /// The collision geoms' lowest points within [`CONTACT_HEIGHT_M`] of the floor at frame `f`.
    fn contacts(&mut self, reference: &TrackingReference, f: usize) -> Vec<Contact> {
        let nv = self.robot.nv();
        self.kinematics.set_configuration(&reference.root_pos(f), &reference.root_quat(f), reference.joint_pos(f));
        self.kinematics.forward();
        let low: Vec<(usize, Vec3)> =
            self.kinematics.collision_low_points().filter(|(_, p)| p.z < CONTACT_HEIGHT_M).collect();
        low.into_iter()
            .map(|(body, point)| {
                let mut jacp = vec![0.0; 3 * nv];
                self.kinematics.point_jacobian_into(body, &point, &mut jacp);
                Contact { height: point.z.max(0.0), jacp }
            })
            .collect()
    }
}

/// The free joint's velocity (world linear, body-frame angular) and the joints', MuJoCo layout.
fn generalized_velocity(reference: &TrackingReference, f: usize) -> Vec<f64> {
    let (linear, angular) = reference.root_velocity(f);
    let local = reference.root_quat(f).inverse() * angular;
    [linear.x, linear.y, linear.z, local.x, local.y, local.z]
        .into_iter()
        .chain(reference.joint_vel(f).iter().copied())
        .collect()
}

/// Central differences of [`generalized_velocity`] (one-sided at the ends). The angular part is
/// the world angular acceleration in body axes, which is the derivative of the body-frame
/// angular velocity (their difference, `ω × ω`, vanishes).
fn generalized_acceleration(reference: &TrackingReference, f: usize) -> Vec<f64> {
    let last = reference.frames() - 1;
    let (a, b) = (f.saturating_sub(1), (f + 1).min(last));
    if a == b {
        return vec![0.0; 6 + reference.joint_vel(f).len()];
    }
    let dt = (b - a) as f64 / reference.fps().get();
    let ((la, wa), (lb, wb)) = (reference.root_velocity(a), reference.root_velocity(b));
    let (linear, angular) = ((lb - la) / dt, reference.root_quat(f).inverse() * ((wb - wa) / dt));
    let joints = reference.joint_vel(a).iter().zip(reference.joint_vel(b)).map(|(qa, qb)| (qb - qa) / dt);
    [linear.x, linear.y, linear.z, angular.x, angular.y, angular.z].into_iter().chain(joints).collect()
}

/// Contact forces (3 per contact, world frame) that best supply the floating base's six
/// generalized forces of `required`: `min ‖G f − b‖² + Σ priceₖ ‖fₖ‖²` with each `fₖ` in its
/// friction cone `‖(fx, fy)‖ ≤ μ fz` (Clarabel, a conic interior-point solver). Zeros when there
/// are no contacts or the solver fails.
///
/// The residual is a variable of its own (`r = G f − b`, six equality rows), which keeps the
/// objective diagonal and the constraint matrix sparse: `GᵀG` written out would be dense in all
/// `3k` forces, and its factorization the solve's whole cost.
fn support_forces(contacts: &[Contact], required: &[f64], nv: usize, friction: f64) -> Vec<f64> {
    let n = 3 * contacts.len();
    if n == 0 {
        return Vec::new();
    }
    // Variables: the forces (n), then the residual (6).
    let price = |col: usize| CONTACT_PRICE * 10f64.powf(contacts[col / 3].height / CONTACT_PRICE_DECADE_M);
    let diagonal: Vec<f64> = (0..n).map(|col| 2.0 * price(col)).chain([2.0; 6]).collect();
    let p = CscMatrix::new(n + 6, n + 6, (0..=n + 6).collect(), (0..n + 6).collect(), diagonal);
    // Rows: r − G f = −b (zero cone, 6), then s = (μ fz, fx, fy) = −A f in each contact's
    // second-order cone.
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for col in 0..n {
        let (k, axis) = (col / 3, col % 3);
        for (row, g) in (0..6).map(|r| (r, contacts[k].jacp[axis * nv + r])) {
            if g != 0.0 {
                rowval.push(row);
                nzval.push(-g);
            }
        }
        let (row, value) = match axis {
            0 => (3 * k + 1, -1.0),
            1 => (3 * k + 2, -1.0),
            _ => (3 * k, -friction),
        };
        rowval.push(6 + row);
        nzval.push(value);
        colptr.push(rowval.len());
    }
    for row in 0..6 {
        rowval.push(row);
        nzval.push(1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(6 + n, n + 6, colptr, rowval, nzval);
    let b: Vec<f64> = required[..6].iter().map(|v| -v).chain(std::iter::repeat_n(0.0, n)).collect();
    let mut cones = vec![ZeroConeT(6)];
    cones.extend((0..contacts.len()).map(|_| SecondOrderConeT(3)));
    // Forces to a thousandth of a newton are plenty (defaults: 1e-8).
    let Ok(settings) =
        DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-6).tol_gap_rel(1e-6).tol_feas(1e-7).build()
    else {
        return vec![0.0; n];
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &vec![0.0; n + 6], &a, &b, &cones, settings) else {
        return vec![0.0; n];
    };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => solver.solution.x[..n].to_vec(),
        _ => vec![0.0; n],
    }
}

#[cfg(test)]
mod tests {
    use understudy_motion::Fps;

    use super::*;

    fn total_weight(robot: &Robot) -> f64 {
        let model = robot.model();
        model.body_subtreemass()[0] * -model.opt().gravity[2]
    }

    #[test]
    fn the_floor_carries_the_standing_robot_inside_the_friction_cones() {
        let robot = Robot::from_name("g1").unwrap();
        let reference = TrackingReference::standing(&robot, 1.0, Fps::new(50.0).unwrap()).unwrap();
        let mut dynamics = InverseDynamics::new(&robot);
        let support = dynamics.support(&reference, 10);
        let nv = robot.nv();
        assert!(support.contacts.len() >= 4, "{} contacts", support.contacts.len());
        let (mut lateral, mut vertical) = (Vec3::zeros(), 0.0);
        for force in support.forces.chunks_exact(3) {
            let sideways = force[0].hypot(force[1]);
            assert!(sideways <= robot.config().floor.friction * force[2] + 1e-6, "{force:?} outside the cone");
            lateral += Vec3::new(force[0], force[1], 0.0);
            vertical += force[2];
        }
        // At rest the floor pushes up with the whole weight and nothing sideways, and leaves the
        // floating base nothing to want.
        let weight = total_weight(&robot);
        assert!((vertical - weight).abs() < 1e-3 * weight, "floor {vertical} N against a weight of {weight} N");
        assert!(lateral.norm() < 1e-3 * weight, "sideways {lateral:?}");
        for dof in 0..6 {
            let residual = support.required[dof] - support.generalized_floor_force(dof, nv);
            assert!(residual.abs() < 1e-3 * weight, "base coordinate {dof}: {residual} left over");
        }
    }

    #[test]
    fn off_the_floor_nothing_carries_the_robot() {
        let robot = Robot::from_name("g1").unwrap();
        let standing = TrackingReference::standing(&robot, 1.0, Fps::new(50.0).unwrap()).unwrap();
        let motion = standing.motion();
        let lifted: Vec<Vec3> = motion.root_pos().iter().map(|p| p + Vec3::new(0.0, 0.0, 0.5)).collect();
        let motion = understudy_motion::RobotMotion::new(
            motion.fps(),
            motion.joint_names().clone(),
            lifted,
            motion.root_quat().to_vec(),
            (0..motion.frames()).flat_map(|t| motion.joint_pos_at(t).to_vec()).collect(),
        )
        .unwrap();
        let reference = TrackingReference::new(&robot, &motion, &[], motion.fps()).unwrap();
        let mut dynamics = InverseDynamics::new(&robot);
        let support = dynamics.support(&reference, 10);
        assert!(support.contacts.is_empty() && support.forces.is_empty());
        // The joints then hold only what hangs below them: gravity's torque, as `qfrc_bias` at rest.
        let torques = dynamics.joint_torques(&reference, 10);
        for (j, joint) in robot.joints().iter().enumerate() {
            let expected = support.required[joint.dof_index].clamp(-joint.effort_limit_nm, joint.effort_limit_nm);
            assert!((torques[j] - expected).abs() < 1e-12, "{}", joint.name);
        }
        assert!((support.required[2] - total_weight(&robot)).abs() < 1e-6 * total_weight(&robot));
    }
}
