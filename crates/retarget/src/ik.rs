//! Damped differential inverse kinematics with hard joint position and velocity limits.
//!
//! One iteration linearises every body target around the current configuration `q`:
//! position error `e_p = p* − p(q)`, orientation error `e_r = log(R* · R(q)ᵀ)` (world frame), and
//! solves for the velocity-space step `Δv` (MuJoCo's `nv` layout)
//!
//! ```text
//! min Σ_b w_p,b ‖J_p,b Δv − e_p,b‖² + w_r,b ‖J_r,b Δv − e_r,b‖² + λ ‖Δv‖²
//!     + w_s Σ_j ((q_j + Δv_j − q̂_j) / Δt)²                                  s.t.  l ≤ Δv ≤ u
//! ```
//!
//! The last term is the temporal smoothing ([`IkConfig::smoothing`]): `q̂ = q_{t−1} + ½ (q_{t−1} −
//! q_{t−2})` continues the last two frames at half their velocity, so the term is mostly the change
//! of each joint's velocity from one frame to the next — what a joint-speed spike and IK chatter
//! are made of — with a little pull toward standing still. It sits inside the QP, so the position
//! and velocity limits still hold exactly.
//!
//! as a box QP (`H = 2(Σ w JᵀJ + λI)`, `g = −2 Σ w Jᵀe`), then integrates `q ← q ⊕ Δv`. The bounds
//! of joint `i` keep both its range and its speed (see the crate docs); the floating base is free.
//! Iterations stop when the weighted squared error falls by less than
//! [`IkConfig::min_relative_improvement`] or after [`IkConfig::max_iterations`].

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;
use understudy_motion::{Quat, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::box_qp::BoxQp;

/// Free variables get these bounds (the floating base has no limits).
const UNBOUNDED: f64 = 1e9;
/// Step halvings tried before an iteration gives up. Halving keeps the step inside the box, which
/// contains the zero step.
const LINE_SEARCH_HALVINGS: usize = 6;
/// Separations met by less than this (metres) still shape the step (see [`IkSolver::solve`]'s
/// assembly).
const SEPARATION_GUARD_M: f64 = 0.005;

/// Shorter anchor-to-point distances (metres) count as this long in a direction target.
const MIN_BONE_M: f64 = 1e-6;
/// How much of the last frame's velocity the smoothing's prediction carries on (1: constant
/// velocity). Less than 1, so joints the targets leave free (a wrist's roll between two nearby
/// keypoints) do not drift on at the speed noise gave them: with 1 such a pose wandered 0.36 rad
/// from noisy targets, twice as far as without smoothing; with ½ it stays as close and the p99
/// acceleration over the shared clips is lower too (349 against 389 rad/s²).
const SMOOTHING_MOMENTUM: f64 = 0.5;

/// IK settings, as data (`[ik]` in a retarget mapping file).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IkConfig {
    /// Levenberg–Marquardt damping λ on ‖Δv‖² (GMR/mink: 0.5 with its task scaling; ours is per
    /// unit weight).
    #[serde(default = "IkConfig::default_damping")]
    pub damping: f64,
    /// Guard on the iterations per solve (GMR: 10 extra beyond the first).
    #[serde(default = "IkConfig::default_max_iterations")]
    pub max_iterations: usize,
    /// Stop when an iteration lowers the weighted squared error by less than this fraction.
    #[serde(default = "IkConfig::default_min_relative_improvement")]
    pub min_relative_improvement: f64,
    /// Fraction of each motor's velocity limit the motion may use (1.0 = the full limit).
    #[serde(default = "IkConfig::default_velocity_limit_fraction")]
    pub velocity_limit_fraction: f64,
    /// Fraction of each joint's range, about its middle, the motion may use; `None`: the robot's
    /// `soft_limit_fraction` (0.9 on the G1), the range the tracking reward does not penalize, so
    /// a policy following the reference is not paid less for it. At the full range the CMU
    /// pick-up's right shoulder yaw sat 0.22 rad past the soft limit on average, and the penalty
    /// (−10 · excess · dt) took the whole tracking reward of every step.
    #[serde(default)]
    pub position_limit_fraction: Option<f64>,
    /// Weight `w_s` of the change of joint velocity between frames, per (rad/s)² (0: none). See
    /// the module docs.
    #[serde(default)]
    pub smoothing: f64,
}

impl IkConfig {
    fn default_damping() -> f64 {
        1e-4
    }
    fn default_max_iterations() -> usize {
        12
    }
    fn default_min_relative_improvement() -> f64 {
        1e-3
    }
    fn default_velocity_limit_fraction() -> f64 {
        1.0
    }
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping: Self::default_damping(),
            max_iterations: Self::default_max_iterations(),
            min_relative_improvement: Self::default_min_relative_improvement(),
            velocity_limit_fraction: Self::default_velocity_limit_fraction(),
            position_limit_fraction: None,
            smoothing: 0.0,
        }
    }
}

/// Where one robot body should be; a weight of 0 (or `None`) leaves that part free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyTarget {
    /// Index into [`Robot::body_names`].
    pub body: usize,
    /// The point of the body the position target is for, in the body frame (zero: its origin).
    pub point_in_body: Vec3,
    pub position: Option<(Vec3, f64)>,
    pub orientation: Option<(Quat, f64)>,
    /// With a body and a point in it, the position target is a direction instead: the point should
    /// lie from that one along the target vector (world axes). Only the direction counts; the
    /// vector's length weighs the residual, in metres (a bone's length makes it comparable with a
    /// position's).
    pub relative_to: Option<(usize, Vec3)>,
}

impl BodyTarget {
    /// A target on the body's origin.
    pub fn at_origin(body: usize, position: Option<(Vec3, f64)>, orientation: Option<(Quat, f64)>) -> Self {
        Self { body, point_in_body: Vec3::zeros(), position, orientation, relative_to: None }
    }
}

/// Two points to be pushed apart along `normal` (world, from the first toward the second) until
/// their separation `n · (p₁ − p₀)` reaches `required_m`: a one-sided soft task used to undo
/// self-collisions and to lift a limb out of the floor. A point is fixed to a body (index as in
/// `Robot::body_names`, the point in the body's frame) or, with `None`, to the world (the point in
/// world coordinates: the floor under a limb).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    pub bodies: [Option<usize>; 2],
    pub points_in_body: [Vec3; 2],
    pub normal: Vec3,
    pub required_m: f64,
    pub weight: f64,
}

impl Separation {
    /// Point `i` in world coordinates at the kinematics' configuration.
    fn point(&self, kinematics: &Kinematics<'_>, i: usize) -> Vec3 {
        match self.bodies[i] {
            Some(body) => world_point(kinematics, body, &self.points_in_body[i]),
            None => self.points_in_body[i],
        }
    }
}

/// A body-fixed point (in the body's frame) in world coordinates.
fn world_point(kinematics: &Kinematics<'_>, body: usize, point_in_body: &Vec3) -> Vec3 {
    kinematics.body_pos(body) + kinematics.body_quat(body) * point_in_body
}

/// How a solve went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkReport {
    pub iterations: usize,
    /// Weighted squared error before and after.
    pub initial_cost: f64,
    pub final_cost: f64,
}

/// Reusable IK workspace for one robot.
pub struct IkSolver<'r> {
    robot: &'r Robot,
    kinematics: Kinematics<'r>,
    pub config: IkConfig,
    qp: BoxQp,
    h: DMatrix<f64>,
    g: DVector<f64>,
    step: DVector<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    jacp_other: Vec<f64>,
    candidate: Vec<f64>,
    separations: Vec<Separation>,
    nonzero: Vec<usize>,
    /// The prediction `q̂` (MuJoCo layout; see [`SMOOTHING_MOMENTUM`]) and the frame time, while
    /// smoothing.
    prediction: Vec<f64>,
    prediction_dt: Option<f64>,
}

impl<'r> IkSolver<'r> {
    pub fn new(robot: &'r Robot, config: IkConfig) -> Self {
        let nv = robot.nv();
        Self {
            robot,
            kinematics: Kinematics::new(robot),
            config,
            qp: BoxQp::new(nv),
            h: DMatrix::zeros(nv, nv),
            g: DVector::zeros(nv),
            step: DVector::zeros(nv),
            lower: vec![-UNBOUNDED; nv],
            upper: vec![UNBOUNDED; nv],
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
            jacp_other: vec![0.0; 3 * nv],
            candidate: vec![0.0; robot.nq()],
            separations: Vec::new(),
            nonzero: Vec::with_capacity(nv),
            prediction: vec![0.0; robot.nq()],
            prediction_dt: None,
        }
    }

    /// Smooths the following solves toward the continuation of the last two frames (`before` at
    /// t−2, `last` at t−1, `dt` seconds apart); `None` stops smoothing (a clip's first two frames).
    /// Has no effect while [`IkConfig::smoothing`] is 0.
    pub fn set_history(&mut self, history: Option<(&[f64], &[f64], f64)>) {
        self.prediction_dt = None;
        let Some((before, last, dt)) = history else { return };
        if self.config.smoothing <= 0.0 || dt <= 0.0 {
            return;
        }
        for joint in self.robot.joints() {
            let i = joint.qpos_index;
            self.prediction[i] = last[i] + SMOOTHING_MOMENTUM * (last[i] - before[i]);
        }
        self.prediction_dt = Some(dt);
    }

    /// The smoothing term at `qpos`.
    fn smoothing_cost(&self, qpos: &[f64]) -> f64 {
        let Some(dt) = self.prediction_dt else { return 0.0 };
        let sum: f64 =
            self.robot.joints().iter().map(|j| (qpos[j.qpos_index] - self.prediction[j.qpos_index]).powi(2)).sum();
        self.config.smoothing * sum / (dt * dt)
    }

    /// Separations every following solve also pursues (empty: none).
    pub fn set_separations(&mut self, separations: Vec<Separation>) {
        self.separations = separations;
    }

    /// A separation's gap `n · (p₁ − p₀)` at the current configuration.
    fn separation_gap(&self, s: &Separation) -> f64 {
        s.normal.dot(&(s.point(&self.kinematics, 1) - s.point(&self.kinematics, 0)))
    }

    /// How far a separation still is from its requirement at the current configuration (≥ 0).
    fn separation_shortfall(&self, s: &Separation) -> f64 {
        (s.required_m - self.separation_gap(s)).max(0.0)
    }

    /// Moves `qpos` (MuJoCo layout) toward the targets. `previous` is the last frame's solution and
    /// `dt_secs` the time since it, for the velocity limits; pass `None` for a first frame (position
    /// limits only).
    pub fn solve(&mut self, qpos: &mut [f64], previous: Option<(&[f64], f64)>, targets: &[BodyTarget]) -> IkReport {
        // Start inside the feasible set, so the zero step is feasible.
        self.window(qpos, previous);
        for joint in self.robot.joints() {
            qpos[joint.qpos_index] += 0.0_f64.clamp(self.lower[joint.dof_index], self.upper[joint.dof_index]);
        }
        self.kinematics.set_qpos(qpos);
        self.kinematics.forward();
        let initial_cost = self.cost(targets);
        let mut cost = initial_cost;
        let mut iterations = 0;
        let model = self.robot.model();
        while iterations < self.config.max_iterations {
            iterations += 1;
            self.assemble(targets);
            self.window(qpos, previous);
            self.step.fill(0.0);
            if self.qp.solve(&self.h, &self.g, &self.lower, &self.upper, &mut self.step).is_none() {
                break;
            }
            // Backtracking: the linearisation can overshoot on large rotations.
            let mut scale = 1.0;
            let mut accepted = None;
            for _ in 0..LINE_SEARCH_HALVINGS {
                self.candidate.copy_from_slice(qpos);
                model.integrate_pos(&mut self.candidate, self.step.as_slice(), scale);
                self.kinematics.set_qpos(&self.candidate);
                self.kinematics.forward();
                let new_cost = self.cost(targets);
                if new_cost < cost {
                    accepted = Some(new_cost);
                    break;
                }
                scale *= 0.5;
            }
            let Some(new_cost) = accepted else {
                self.kinematics.set_qpos(qpos);
                self.kinematics.forward();
                break;
            };
            qpos.copy_from_slice(&self.candidate);
            let improvement = (cost - new_cost) / cost.max(f64::MIN_POSITIVE);
            cost = new_cost;
            if improvement < self.config.min_relative_improvement {
                break;
            }
        }
        IkReport { iterations, initial_cost, final_cost: cost }
    }

    /// Fills the step bounds for the current `qpos`.
    fn window(&mut self, qpos: &[f64], previous: Option<(&[f64], f64)>) {
        let fraction = self.config.position_limit_fraction.unwrap_or(self.robot.config().actuation.soft_limit_fraction);
        for joint in self.robot.joints() {
            let q = qpos[joint.qpos_index];
            let [low, high] = joint.soft_range(fraction);
            let (mut lo, mut hi) = (low - q, high - q);
            if let Some((prev, dt)) = previous {
                let reach = joint.velocity_limit_rad_per_sec * self.config.velocity_limit_fraction * dt;
                let p = prev[joint.qpos_index];
                lo = lo.max(p - reach - q);
                hi = hi.min(p + reach - q);
            }
            // If q sits outside the window (it is clamped first), keep the bounds ordered.
            if lo > hi {
                let mid = 0.5 * (lo + hi);
                lo = mid;
                hi = mid;
            }
            self.lower[joint.dof_index] = lo;
            self.upper[joint.dof_index] = hi;
        }
    }

    fn cost(&self, targets: &[BodyTarget]) -> f64 {
        let separations: f64 = self.separations.iter().map(|s| s.weight * self.separation_shortfall(s).powi(2)).sum();
        separations
            + self.smoothing_cost(self.kinematics.qpos())
            + targets
                .iter()
                .map(|t| {
                    let mut c = 0.0;
                    if let Some((p, w)) = t.position {
                        c += w * (p - self.tracked(t, &p)).norm_squared();
                    }
                    if let Some((q, w)) = t.orientation {
                        c += w * (q * self.kinematics.body_quat(t.body).inverse()).scaled_axis().norm_squared();
                    }
                    c
                })
                .sum::<f64>()
    }

    /// `H = 2(Σ w JᵀJ + λI)`, `g = −2 Σ w Jᵀe` at the current configuration.
    fn assemble(&mut self, targets: &[BodyTarget]) {
        let nv = self.robot.nv();
        self.h.as_mut_slice().fill(0.0);
        self.g.as_mut_slice().fill(0.0);
        for t in targets {
            let wp = t.position.map_or(0.0, |(_, w)| w);
            let wr = t.orientation.map_or(0.0, |(_, w)| w);
            if wp == 0.0 && wr == 0.0 {
                continue;
            }
            let point = self.point(t);
            if wr != 0.0 {
                self.kinematics.body_jacobian_into(t.body, &mut self.jacp, &mut self.jacr);
            }
            if wp != 0.0 && (wr == 0.0 || t.point_in_body != Vec3::zeros()) {
                self.kinematics.point_jacobian_into(t.body, &point, &mut self.jacp);
            }
            if let Some((p, _)) = t.position {
                let mut e = p - point;
                if let Some((parent, point_in_parent)) = t.relative_to {
                    // A direction: e = p* − |p*| û with u = p_point − p_anchor, whose derivative
                    // is |p*|/|u| (I − û ûᵀ)(J_point − J_anchor).
                    let anchor = world_point(&self.kinematics, parent, &point_in_parent);
                    let u = point - anchor;
                    let length = u.norm().max(MIN_BONE_M);
                    let along = u / length;
                    e = p - along * p.norm();
                    let scale = p.norm() / length;
                    self.kinematics.point_jacobian_into(parent, &anchor, &mut self.jacp_other);
                    for i in 0..nv {
                        let d = Vec3::new(
                            self.jacp[i] - self.jacp_other[i],
                            self.jacp[nv + i] - self.jacp_other[nv + i],
                            self.jacp[2 * nv + i] - self.jacp_other[2 * nv + i],
                        );
                        let projected = (d - along * along.dot(&d)) * scale;
                        for k in 0..3 {
                            self.jacp[k * nv + i] = projected[k];
                        }
                    }
                }
                for k in 0..3 {
                    accumulate(&mut self.h, &mut self.g, &mut self.nonzero, wp, &self.jacp[k * nv..(k + 1) * nv], e[k]);
                }
            }
            if let Some((q, _)) = t.orientation {
                let e = (q * self.kinematics.body_quat(t.body).inverse()).scaled_axis();
                for k in 0..3 {
                    accumulate(&mut self.h, &mut self.g, &mut self.nonzero, wr, &self.jacr[k * nv..(k + 1) * nv], e[k]);
                }
            }
        }
        for index in 0..self.separations.len() {
            let separation = self.separations[index];
            // A separation just met (within SEPARATION_GUARD_M) stays in the model with a zero
            // residual, holding its gap: left out, the step could close it again and the line
            // search would find the true cost higher at every step length.
            let excess = self.separation_gap(&separation) - separation.required_m;
            if excess > SEPARATION_GUARD_M {
                continue;
            }
            let shortfall = (-excess).max(0.0);
            // d/dv of n · (p₁ − p₀) = nᵀ (J₁ − J₀), each Jacobian at its body's point (a world
            // point's is zero).
            for (i, jac) in [(0, &mut self.jacp), (1, &mut self.jacp_other)] {
                match separation.bodies[i] {
                    Some(body) => {
                        let point = separation.point(&self.kinematics, i);
                        self.kinematics.point_jacobian_into(body, &point, jac);
                    }
                    None => jac.fill(0.0),
                }
            }
            let n = separation.normal;
            let row: Vec<f64> = (0..nv)
                .map(|i| (0..3).map(|k| n[k] * (self.jacp_other[k * nv + i] - self.jacp[k * nv + i])).sum())
                .collect();
            accumulate(&mut self.h, &mut self.g, &mut self.nonzero, separation.weight, &row, shortfall);
        }
        // Only the upper triangle was accumulated.
        for i in 0..nv {
            for j in 0..i {
                self.h[(i, j)] = self.h[(j, i)];
            }
        }
        for i in 0..nv {
            self.h[(i, i)] += 2.0 * self.config.damping;
        }
        if let Some(dt) = self.prediction_dt {
            // w_s ((q + Δv − q̂)/Δt)² per joint: H += 2 w_s/Δt², g += 2 w_s (q − q̂)/Δt².
            let w = 2.0 * self.config.smoothing / (dt * dt);
            let qpos = self.kinematics.qpos();
            for joint in self.robot.joints() {
                let (i, k) = (joint.dof_index, joint.qpos_index);
                self.h[(i, i)] += w;
                self.g[i] += w * (qpos[k] - self.prediction[k]);
            }
        }
    }

    /// World position of a target's point at the current configuration.
    pub fn point(&self, t: &BodyTarget) -> Vec3 {
        world_point(&self.kinematics, t.body, &t.point_in_body)
    }

    /// What a target's position is compared with: its point, or with an anchor the direction
    /// from the anchor to it, as long as the target.
    fn tracked(&self, t: &BodyTarget, target: &Vec3) -> Vec3 {
        let point = self.point(t);
        match t.relative_to {
            Some((parent, p)) => {
                let u = point - world_point(&self.kinematics, parent, &p);
                u / u.norm().max(MIN_BONE_M) * target.norm()
            }
            None => point,
        }
    }

    pub fn kinematics(&self) -> &Kinematics<'r> {
        &self.kinematics
    }
}

/// Adds one weighted residual row `w (row · Δv − e)²` to the normal equations: the upper triangle
/// of `H += 2w rowᵀrow` and `g −= 2w e rowᵀ`, over the row's non-zero entries only (a Jacobian row
/// touches just the joints between the root and its body).
fn accumulate(h: &mut DMatrix<f64>, g: &mut DVector<f64>, nonzero: &mut Vec<usize>, w: f64, row: &[f64], e: f64) {
    let n = row.len();
    nonzero.clear();
    nonzero.extend((0..n).filter(|&i| row[i] != 0.0));
    let (h, g) = (h.as_mut_slice(), g.as_mut_slice());
    for (a, &i) in nonzero.iter().enumerate() {
        let wi = 2.0 * w * row[i];
        g[i] -= wi * e;
        // Column-major: (i, j) at i + j·n; the upper triangle is i ≤ j.
        for &j in &nonzero[a..] {
            h[i + j * n] += wi * row[j];
        }
    }
}
