//! The vectorized tracking environment: N robots in MuJoCo, stepped in parallel with rayon.
//!
//! One control step of one instance: set the PD targets from the action, run `decimation` physics
//! steps, read the contacts of the last one, then compute the new state's kinematics and evaluate
//! reward, termination and observations. Physics is `mj_step1` + `mj_step2` per substep — exactly
//! `mj_step` — arranged so the `mj_step1` of the state after the last substep is the one the next
//! control step starts from: the observations cost no extra forward pass.
//!
//! Instances are independent: each owns its MuJoCo data, its random stream (`seed`, stream `i`) and
//! its randomized model where randomization changes the model. Resets and the start sampler run in
//! instance order after the parallel pass, so a rollout is a function of the seed alone, whatever the
//! thread count.

use std::sync::Arc;
use std::time::{Duration, Instant};

use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use understudy_motion::{Quat, Vec3};
use understudy_robot::Robot;

use crate::action_base::action_base_offsets;
use crate::config::{EnvConfig, Push, RewardSet};
use crate::geometry::{from_rpy, projected_gravity_z};
use crate::observation::{ObsContext, ObservationLayout};
use crate::reference::{Bodies, BodyBuffer, TrackingReference};
use crate::reward::{BEYOND_MIMIC_TERMS, RewardTerms, SEED_TERMS, beyond_mimic_reward, seed_reward};
use crate::sampler::StartSampler;
use crate::task::{RootRelative, Snapshot, TaskSpec};
use crate::{TrackError, randomize};

mod snapshot;
pub use snapshot::EnvSnapshot;

/// Why an episode failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Failure {
    AnchorHeight,
    AnchorTilt,
    EndEffectorHeight,
    /// The simulation became invalid (non-finite state or MuJoCo's bad-acceleration warning); the
    /// instance was reset and counted in [`TrackingEnv::divergences`].
    Diverged,
}

/// Why an episode stopped without failing (the value of its last state should be bootstrapped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Truncation {
    TimeLimit,
    EndOfReference,
}

/// An instance's status after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Done {
    Running,
    Terminated(Failure),
    Truncated(Truncation),
}

impl Done {
    pub fn is_done(self) -> bool {
        self != Self::Running
    }
}

/// A finished episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    pub env: usize,
    pub start_frame: usize,
    pub end_frame: usize,
    /// Control steps taken.
    pub length: usize,
    pub total_reward: f64,
    pub end: Done,
}

/// Time spent per phase, summed over instances (CPU time, not wall time).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    pub physics: Duration,
    pub observation: Duration,
    pub reward: Duration,
    pub reset: Duration,
}

impl std::ops::AddAssign for PhaseTimes {
    fn add_assign(&mut self, o: Self) {
        self.physics += o.physics;
        self.observation += o.observation;
        self.reward += o.reward;
        self.reset += o.reset;
    }
}

/// Names of [`TrackingEnv::metrics`]' columns.
pub const METRICS: [&str; 3] = ["body_pos_error_m", "joint_pos_error_rad", "end_effector_error_m"];

/// Read-only facts every instance shares.
struct Shared {
    config: EnvConfig,
    spec: TaskSpec,
    reference: Arc<TrackingReference>,
    actor: ObservationLayout,
    critic: ObservationLayout,
    qpos_index: Vec<usize>,
    dof_index: Vec<usize>,
    /// `forbidden[a · n + b]`: a contact between bodies a and b is penalized (seed).
    forbidden: Vec<bool>,
    /// Bodies whose contacts BeyondMimic's penalty ignores.
    exempt: Vec<bool>,
    max_steps: usize,
    /// `frames × joints`: the PD targets' offset from the default pose under the action base
    /// ([`action_base_offsets`]); `None` for the default base.
    base_offset: Option<Vec<f64>>,
}

impl Shared {
    /// The `base_offset` table's row for reference frame `frame`.
    fn base_offset(&self, frame: usize) -> Option<&[f64]> {
        let n = self.spec.joint_count;
        self.base_offset.as_deref().map(|table| &table[frame * n..(frame + 1) * n])
    }
}

struct Instance {
    data: MjData<Arc<MjModel>>,
    rng: ChaCha8Rng,
    frame: usize,
    start_frame: usize,
    steps: usize,
    total_reward: f64,
    action: Vec<f64>,
    last_action: Vec<f64>,
    nominal: Vec<f64>,
    next_push: Option<usize>,
    robot: BodyBuffer,
    joint_pos: Vec<f64>,
    joint_vel: Vec<f64>,
    com: Vec3,
    robot_rel: RootRelative,
    reference_rel: RootRelative,
    forbidden_links: usize,
    undesired_bodies: usize,
    /// Scratch: per body, in a forbidden contact (first n), in an undesired contact (next n).
    contact_flags: Vec<bool>,
    /// The end effector whose height ended the last episode that ended on one (diagnostic only:
    /// not in snapshots).
    failed_end_effector: Option<usize>,
    times: PhaseTimes,
}

/// Output rows of one instance for one step.
struct Rows<'a> {
    actor: &'a mut [f32],
    critic: &'a mut [f32],
    terms: &'a mut [f32],
    metrics: &'a mut [f32],
}

pub struct TrackingEnv {
    shared: Shared,
    instances: Vec<Instance>,
    sampler: StartSampler,
    actor_obs: Vec<f32>,
    critic_obs: Vec<f32>,
    terminal_critic_obs: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<Done>,
    reward_terms: Vec<f32>,
    metrics: Vec<f32>,
    finished: Vec<EpisodeRecord>,
    divergences: u64,
}

impl TrackingEnv {
    /// Builds `num_envs` instances following `reference` (which must be at the control rate:
    /// `1 / (timestep · decimation)`), and resets them all.
    pub fn new(
        robot: &Robot,
        reference: Arc<TrackingReference>,
        config: EnvConfig,
        num_envs: usize,
    ) -> Result<Self, TrackError> {
        let origin = || "(in memory)".to_owned();
        if num_envs == 0 || config.decimation == 0 {
            return Err(TrackError::Config {
                origin: origin(), message: "num_envs and decimation must be ≥ 1".into()
            });
        }
        let spec = TaskSpec::new(robot, &config)?;
        let control_fps = 1.0 / spec.control_dt;
        if (reference.fps().get() - control_fps).abs() > 1e-6 * control_fps {
            return Err(TrackError::Reference {
                message: format!(
                    "the reference is at {} fps, the environment steps at {control_fps} Hz",
                    reference.fps()
                ),
            });
        }
        let actor = ObservationLayout::actor(config.observations, &spec, &config.noise)
            .map_err(|message| TrackError::Config { origin: origin(), message })?;
        let critic = ObservationLayout::critic(config.observations, &spec);
        let n = spec.body_count;
        let forbidden = randomize::forbidden_mask(robot, &config.forbidden_contacts)
            .map_err(|message| TrackError::Config { origin: origin(), message })?;
        let exempt = (0..n).map(|b| config.contact_exempt_bodies.iter().any(|e| e == &robot.body_names()[b])).collect();
        let max_steps = (config.episode_secs / spec.control_dt).round().max(1.0) as usize;

        let base = robot.compile_physics_model()?;
        let models = randomize::instance_models(robot, &base, &config, num_envs)?;
        let joints = robot.joints();
        let base_offset = action_base_offsets(robot, &reference, config.action_base);
        let shared = Shared {
            qpos_index: joints.iter().map(|j| j.qpos_index).collect(),
            dof_index: joints.iter().map(|j| j.dof_index).collect(),
            config,
            spec,
            reference,
            actor,
            critic,
            forbidden,
            exempt,
            max_steps,
            base_offset,
        };
        let j = shared.spec.joint_count;
        let instances: Vec<Instance> = models
            .into_iter()
            .enumerate()
            .map(|(i, model)| {
                let mut rng = ChaCha8Rng::seed_from_u64(shared.config.seed);
                rng.set_stream(i as u64);
                let nominal = match shared.config.randomization.joint_offset_rad {
                    Some(r) if r > 0.0 => {
                        shared.spec.default_joint_pos.iter().map(|d| d + rng.gen_range(-r..=r)).collect()
                    }
                    _ => shared.spec.default_joint_pos.clone(),
                };
                Instance {
                    data: MjData::new(model),
                    rng,
                    frame: 0,
                    start_frame: 0,
                    steps: 0,
                    total_reward: 0.0,
                    action: vec![0.0; j],
                    last_action: vec![0.0; j],
                    nominal,
                    next_push: None,
                    robot: BodyBuffer::with_len(n),
                    joint_pos: vec![0.0; j],
                    joint_vel: vec![0.0; j],
                    com: Vec3::zeros(),
                    robot_rel: RootRelative::with_len(n),
                    reference_rel: RootRelative::with_len(n),
                    forbidden_links: 0,
                    undesired_bodies: 0,
                    contact_flags: vec![false; 2 * n],
                    failed_end_effector: None,
                    times: PhaseTimes::default(),
                }
            })
            .collect();
        let frames = shared.reference.frames();
        let bin_frames = (shared.config.sampling.bin_secs / shared.spec.control_dt).round() as usize;
        let sampler =
            StartSampler::new(shared.config.sampling.clone(), shared.reference.clips(), bin_frames, frames - 2);
        let (da, dc, t) = (shared.actor.dim, shared.critic.dim, Self::term_count(&shared.config));
        let mut env = Self {
            shared,
            instances,
            sampler,
            actor_obs: vec![0.0; num_envs * da],
            critic_obs: vec![0.0; num_envs * dc],
            terminal_critic_obs: vec![0.0; num_envs * dc],
            rewards: vec![0.0; num_envs],
            dones: vec![Done::Running; num_envs],
            reward_terms: vec![0.0; num_envs * t],
            metrics: vec![0.0; num_envs * METRICS.len()],
            finished: Vec::new(),
            divergences: 0,
        };
        env.reset_all();
        Ok(env)
    }

    fn term_count(config: &EnvConfig) -> usize {
        match config.reward {
            RewardSet::Seed => SEED_TERMS.len(),
            RewardSet::BeyondMimic => BEYOND_MIMIC_TERMS.len(),
        }
    }

    pub fn num_envs(&self) -> usize {
        self.instances.len()
    }

    pub fn actor_dim(&self) -> usize {
        self.shared.actor.dim
    }

    pub fn critic_dim(&self) -> usize {
        self.shared.critic.dim
    }

    pub fn action_dim(&self) -> usize {
        self.shared.spec.joint_count
    }

    pub fn config(&self) -> &EnvConfig {
        &self.shared.config
    }

    /// The PD targets' offset from the default pose at reference frame `frame` under the action
    /// base (radians per joint); `None` for the default base.
    pub fn action_base_offset(&self, frame: usize) -> Option<&[f64]> {
        self.shared.base_offset(frame)
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.shared.spec
    }

    pub fn reference(&self) -> &Arc<TrackingReference> {
        &self.shared.reference
    }

    pub fn actor_layout(&self) -> &ObservationLayout {
        &self.shared.actor
    }

    pub fn critic_layout(&self) -> &ObservationLayout {
        &self.shared.critic
    }

    pub fn reward_term_names(&self) -> &'static [&'static str] {
        match self.shared.config.reward {
            RewardSet::Seed => &SEED_TERMS,
            RewardSet::BeyondMimic => &BEYOND_MIMIC_TERMS,
        }
    }

    /// `num_envs × actor_dim`, row-major.
    pub fn actor_obs(&self) -> &[f32] {
        &self.actor_obs
    }

    pub fn critic_obs(&self) -> &[f32] {
        &self.critic_obs
    }

    /// For instances that finished in the last step, the critic observation of their final state
    /// (before the reset), to bootstrap truncated episodes; other rows are stale.
    pub fn terminal_critic_obs(&self) -> &[f32] {
        &self.terminal_critic_obs
    }

    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    pub fn dones(&self) -> &[Done] {
        &self.dones
    }

    /// `num_envs × terms`: the last step's reward terms (see [`Self::reward_term_names`]).
    pub fn reward_terms(&self) -> &[f32] {
        &self.reward_terms
    }

    /// `num_envs × 3`: the last step's tracking errors (see [`METRICS`]).
    pub fn metrics(&self) -> &[f32] {
        &self.metrics
    }

    /// Episodes finished since the last call.
    pub fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        std::mem::take(&mut self.finished)
    }

    /// Instances reset because their simulation diverged, since the environment was built.
    pub fn divergences(&self) -> u64 {
        self.divergences
    }

    pub fn sampler(&self) -> &StartSampler {
        &self.sampler
    }

    /// Time per phase summed over all instances since the environment was built.
    pub fn phase_times(&self) -> PhaseTimes {
        let mut total = PhaseTimes::default();
        for i in &self.instances {
            total += i.times;
        }
        total
    }

    /// Control steps after which an episode is truncated.
    pub fn episode_steps_limit(&self) -> usize {
        self.shared.max_steps
    }

    /// Instance `i`'s physics model (randomized, with payloads).
    pub fn model(&self, i: usize) -> &MjModel {
        self.instances[i].data.model()
    }

    /// The end effector (body index) whose height error ended instance `i`'s last episode that
    /// ended on an end effector's height ([`Failure::EndEffectorHeight`]); `None` before any did
    /// (and after a restore from a snapshot, which does not hold it).
    pub fn failed_end_effector(&self, i: usize) -> Option<usize> {
        self.instances[i].failed_end_effector
    }

    /// The reference frame instance `i` is at.
    pub fn frame(&self, i: usize) -> usize {
        self.instances[i].frame
    }

    pub fn qpos(&self, i: usize) -> &[f64] {
        self.instances[i].data.qpos()
    }

    pub fn qvel(&self, i: usize) -> &[f64] {
        self.instances[i].data.qvel()
    }

    /// Applied joint torques of instance `i` (actuator order).
    pub fn actuator_force(&self, i: usize) -> &[f64] {
        self.instances[i].data.actuator_force()
    }

    /// World positions of instance `i`'s bodies at its current state.
    pub fn body_positions(&self, i: usize) -> &[Vec3] {
        &self.instances[i].robot.pos
    }

    /// Instance `i`'s bodies (world poses and velocities) at its current state.
    pub fn bodies(&self, i: usize) -> Bodies<'_> {
        self.instances[i].robot.view()
    }

    /// Overwrites instance `i`'s state (MuJoCo layout) and recomputes its observations. For
    /// evaluation and tests; a non-finite state is caught as a divergence at the next step.
    pub fn set_state(&mut self, i: usize, qpos: &[f64], qvel: &[f64]) {
        let inst = &mut self.instances[i];
        inst.data.qpos_mut().copy_from_slice(qpos);
        inst.data.qvel_mut().copy_from_slice(qvel);
        inst.data.step1();
        inst.read_state(&self.shared);
        self.write_rows(i);
    }

    /// The reward terms of instance `i`'s current state against its current reference frame,
    /// without stepping.
    pub fn evaluate(&mut self, i: usize) -> RewardTerms {
        self.instances[i].reward(&self.shared)
    }

    /// Starts every instance's episode anew.
    pub fn reset_all(&mut self) {
        for i in 0..self.instances.len() {
            let start = self.draw_start(i);
            self.reset_to(i, start);
        }
    }

    /// Starts instance `i`'s episode at reference frame `frame` (with the configured start noise).
    pub fn reset_to(&mut self, i: usize, frame: usize) {
        let frame = frame.min(self.shared.reference.frames() - 2);
        self.instances[i].reset(&self.shared, frame);
        self.dones[i] = Done::Running;
        self.write_rows(i);
    }

    fn draw_start(&mut self, i: usize) -> usize {
        if self.shared.config.sampling.from_start {
            return 0;
        }
        self.sampler.sample(&mut self.instances[i].rng)
    }

    fn write_rows(&mut self, i: usize) {
        let (da, dc) = (self.shared.actor.dim, self.shared.critic.dim);
        let inst = &mut self.instances[i];
        let started = Instant::now();
        inst.observe(
            &self.shared,
            &mut self.actor_obs[i * da..(i + 1) * da],
            &mut self.critic_obs[i * dc..(i + 1) * dc],
        );
        inst.times.observation += started.elapsed();
    }

    /// Advances every instance by one control step. `actions` is `num_envs × action_dim`. Finished
    /// instances are reset; their new episode's first observation is in [`Self::actor_obs`].
    pub fn step(&mut self, actions: &[f32]) {
        let j = self.action_dim();
        assert_eq!(actions.len(), self.num_envs() * j, "actions must be num_envs × action_dim");
        let (da, dc) = (self.shared.actor.dim, self.shared.critic.dim);
        let t = Self::term_count(&self.shared.config);
        let m = METRICS.len();
        let shared = &self.shared;
        self.instances
            .par_iter_mut()
            .zip(actions.par_chunks(j))
            .zip(self.actor_obs.par_chunks_mut(da))
            .zip(self.critic_obs.par_chunks_mut(dc))
            .zip(self.reward_terms.par_chunks_mut(t))
            .zip(self.metrics.par_chunks_mut(m))
            .zip(self.rewards.par_iter_mut().zip(self.dones.par_iter_mut()))
            .for_each(|((((((inst, action), actor), critic), terms), metrics), (reward, done))| {
                let rows = Rows { actor, critic, terms, metrics };
                let (r, d) = inst.step(shared, action, rows);
                *reward = r as f32;
                *done = d;
            });

        for i in 0..self.instances.len() {
            let done = self.dones[i];
            if !done.is_done() {
                continue;
            }
            let inst = &self.instances[i];
            self.finished.push(EpisodeRecord {
                env: i,
                start_frame: inst.start_frame,
                end_frame: inst.frame,
                length: inst.steps,
                total_reward: inst.total_reward,
                end: done,
            });
            if let Done::Terminated(failure) = done {
                self.sampler.record_failure(inst.frame);
                if failure == Failure::Diverged {
                    self.divergences += 1;
                }
            }
            self.terminal_critic_obs[i * dc..(i + 1) * dc].copy_from_slice(&self.critic_obs[i * dc..(i + 1) * dc]);
        }
        self.sampler.update();
        for i in 0..self.instances.len() {
            if self.dones[i].is_done() {
                let start = self.draw_start(i);
                let done = self.dones[i];
                self.reset_to(i, start);
                self.dones[i] = done;
            }
        }
    }
}

impl Instance {
    fn reset(&mut self, shared: &Shared, frame: usize) {
        let started = Instant::now();
        let reference = &shared.reference;
        let noise = &shared.config.init;
        let rng = &mut self.rng;
        let mut uniform = |half: f64| if half > 0.0 { rng.gen_range(-half..=half) } else { 0.0 };

        self.data.reset();
        let root_pos = reference.root_pos(frame)
            + Vec3::new(uniform(noise.root_pos_m[0]), uniform(noise.root_pos_m[1]), uniform(noise.root_pos_m[2]));
        let delta =
            from_rpy([uniform(noise.root_rot_rad[0]), uniform(noise.root_rot_rad[1]), uniform(noise.root_rot_rad[2])]);
        let root_quat: Quat = delta * reference.root_quat(frame);
        let (lin, ang) = reference.root_velocity(frame);
        let lin = lin
            + Vec3::new(uniform(noise.root_lin_vel[0]), uniform(noise.root_lin_vel[1]), uniform(noise.root_lin_vel[2]));
        let ang = ang
            + Vec3::new(uniform(noise.root_ang_vel[0]), uniform(noise.root_ang_vel[1]), uniform(noise.root_ang_vel[2]));
        let joint_noise: Vec<f64> = (0..shared.spec.joint_count).map(|_| uniform(noise.joint_pos_rad)).collect();

        let qpos = self.data.qpos_mut();
        qpos[..3].copy_from_slice(root_pos.as_slice());
        let q = root_quat.quaternion();
        qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        for (j, (&index, range)) in shared.qpos_index.iter().zip(&shared.spec.joint_range).enumerate() {
            qpos[index] = (reference.joint_pos(frame)[j] + joint_noise[j]).clamp(range[0], range[1]);
        }
        if noise.clear_floor && noise.moves_pose() {
            self.data.step1();
            let geom_body = self.data.model().geom_bodyid();
            let on_world = |g: i32| geom_body[g as usize] == 0;
            let deepest = self
                .data
                .contact()
                .iter()
                .filter(|c| on_world(c.geom[0]) || on_world(c.geom[1]))
                .map(|c| c.dist)
                .fold(0.0, f64::min);
            self.data.qpos_mut()[2] -= deepest;
        }
        let omega_local = root_quat.inverse() * ang;
        let qvel = self.data.qvel_mut();
        qvel[..3].copy_from_slice(lin.as_slice());
        qvel[3..6].copy_from_slice(omega_local.as_slice());
        for (j, &index) in shared.dof_index.iter().enumerate() {
            qvel[index] = reference.joint_vel(frame)[j];
        }
        self.frame = frame;
        self.start_frame = frame;
        self.steps = 0;
        self.total_reward = 0.0;
        self.action.iter_mut().for_each(|a| *a = 0.0);
        self.last_action.iter_mut().for_each(|a| *a = 0.0);
        self.set_targets(shared, frame);
        self.next_push = shared.config.randomization.push.as_ref().map(|p| self.push_delay(p.interval_secs, shared));
        self.forbidden_links = 0;
        self.undesired_bodies = 0;
        self.data.step1();
        self.read_state(shared);
        self.times.reset += started.elapsed();
    }

    fn push_delay(&mut self, interval: [f64; 2], shared: &Shared) -> usize {
        let secs = if interval[1] > interval[0] { self.rng.gen_range(interval[0]..interval[1]) } else { interval[0] };
        self.steps + ((secs / shared.spec.control_dt).round() as usize).max(1)
    }

    fn step(&mut self, shared: &Shared, action: &[f32], rows: Rows<'_>) -> (f64, Done) {
        let started = Instant::now();
        std::mem::swap(&mut self.last_action, &mut self.action);
        for (a, &x) in self.action.iter_mut().zip(action) {
            *a = f64::from(x);
        }
        self.set_targets(shared, shared.reference.next_frame(self.frame));
        if let (Some(at), Some(push)) = (self.next_push, shared.config.randomization.push.as_ref())
            && self.steps >= at
        {
            self.push(push, shared);
        }
        for substep in 0..shared.config.decimation {
            if substep > 0 {
                self.data.step1();
            }
            self.data.step2();
        }
        self.count_contacts(shared);
        self.data.step1();
        let diverged = self.check_divergence();
        self.frame += 1;
        self.steps += 1;
        self.read_state(shared);
        self.times.physics += started.elapsed();

        let started = Instant::now();
        let terms = self.reward(shared);
        let failure = if diverged { Some(Failure::Diverged) } else { self.failure(shared) };
        if failure == Some(Failure::EndEffectorHeight) {
            self.failed_end_effector = self.worst_end_effector(shared);
        }
        let done = match failure {
            Some(f) => Done::Terminated(f),
            None if self.frame + 1 >= shared.reference.frames() => Done::Truncated(Truncation::EndOfReference),
            None if self.steps >= shared.max_steps => Done::Truncated(Truncation::TimeLimit),
            None => Done::Running,
        };
        // A diverged state is garbage: pay nothing for it.
        let reward = if diverged { 0.0 } else { terms.total };
        self.total_reward += reward;
        for (slot, v) in rows.terms.iter_mut().zip(&terms.values) {
            *slot = *v as f32;
        }
        self.write_metrics(shared, rows.metrics);
        self.times.reward += started.elapsed();

        let started = Instant::now();
        self.observe(shared, rows.actor, rows.critic);
        self.times.observation += started.elapsed();
        (reward, done)
    }

    /// The PD targets `base + scale · a` from the current action, the base being this instance's
    /// nominal pose, moved by the action base's offset from the default pose at `frame`.
    fn set_targets(&mut self, shared: &Shared, frame: usize) {
        let spec = &shared.spec;
        let ctrl = self.data.ctrl_mut();
        for (j, c) in ctrl.iter_mut().enumerate() {
            *c = self.nominal[j] + spec.action_scale[j] * self.action[j];
        }
        if let Some(offsets) = shared.base_offset(frame) {
            for (c, offset) in ctrl.iter_mut().zip(offsets) {
                *c += offset;
            }
        }
    }

    /// Adds a random velocity to the root, then recomputes the velocity-dependent quantities.
    fn push(&mut self, push: &Push, shared: &Shared) {
        let rng = &mut self.rng;
        let mut u = |h: f64| if h > 0.0 { rng.gen_range(-h..=h) } else { 0.0 };
        let dv = [u(push.lin_vel[0]), u(push.lin_vel[1]), u(push.lin_vel[2])];
        let dw = Vec3::new(u(push.ang_vel[0]), u(push.ang_vel[1]), u(push.ang_vel[2]));
        let q = &self.data.qpos()[3..7];
        let root = Quat::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        // The free joint's angular velocity is in the body frame.
        let local = root.inverse() * dw;
        let qvel = self.data.qvel_mut();
        for k in 0..3 {
            qvel[k] += dv[k];
            qvel[3 + k] += local[k];
        }
        self.data.step1();
        self.next_push = Some(self.push_delay(push.interval_secs, shared));
    }

    /// Counts the seed's forbidden-contact links and BeyondMimic's undesired-contact bodies from the
    /// contacts (and their solved forces) of the last physics step.
    fn count_contacts(&mut self, shared: &Shared) {
        let n = shared.spec.body_count;
        let threshold = shared.config.contact_force_threshold_n;
        let (forbidden, undesired) = self.contact_flags.split_at_mut(n);
        forbidden.iter_mut().chain(undesired.iter_mut()).for_each(|f| *f = false);
        let geom_body = self.data.model().geom_bodyid();
        for (c, contact) in self.data.contact().iter().enumerate() {
            if self.data.contact_force(c)[0] <= threshold {
                continue;
            }
            // Body indices as in the robot (MuJoCo id − 1); `None` for the world (the floor).
            let body = |g: i32| (geom_body[g as usize] as usize).checked_sub(1).filter(|&b| b < n);
            let (a, b) = (body(contact.geom[0]), body(contact.geom[1]));
            for x in [a, b].into_iter().flatten() {
                undesired[x] |= !shared.exempt[x];
            }
            if let (Some(a), Some(b)) = (a, b)
                && shared.forbidden[a * n + b]
            {
                forbidden[a] = true;
                forbidden[b] = true;
            }
        }
        self.forbidden_links = forbidden.iter().filter(|&&x| x).count();
        self.undesired_bodies = undesired.iter().filter(|&&x| x).count();
    }

    fn check_divergence(&mut self) -> bool {
        let warned = [MjtWarning::mjWARN_BADQACC, MjtWarning::mjWARN_BADQPOS, MjtWarning::mjWARN_BADQVEL]
            .iter()
            .any(|&w| self.data.warning()[w as usize].number > 0);
        warned || !self.data.qpos().iter().chain(self.data.qvel()).all(|x| x.is_finite())
    }

    /// Reads body poses and velocities, joints and the centre of mass from the data (after `mj_step1`).
    fn read_state(&mut self, shared: &Shared) {
        let data = &self.data;
        let xpos = data.xpos();
        let xquat = data.xquat();
        for b in 0..shared.spec.body_count {
            self.robot.pos[b] = Vec3::from(xpos[b + 1]);
            let [w, x, y, z] = xquat[b + 1];
            self.robot.quat[b] = Quat::new_normalize(nalgebra::Quaternion::new(w, x, y, z));
            let v = data.object_velocity(MjtObjBase::mjOBJ_XBODY, b + 1, false);
            self.robot.ang_vel[b] = Vec3::new(v[0], v[1], v[2]);
            self.robot.lin_vel[b] = Vec3::new(v[3], v[4], v[5]);
        }
        for (j, (&qi, &di)) in shared.qpos_index.iter().zip(&shared.dof_index).enumerate() {
            self.joint_pos[j] = data.qpos()[qi];
            self.joint_vel[j] = data.qvel()[di];
        }
        self.com = Vec3::from(data.subtree_com()[0]);
        let reference = &shared.reference;
        let spec = &shared.spec;
        self.robot_rel.compute(self.robot.view(), self.com, spec.root, spec.root_frame);
        self.reference_rel.compute(reference.bodies(self.frame), reference.com(self.frame), spec.root, spec.root_frame);
    }

    fn snapshot<'a>(&'a self, shared: &'a Shared) -> Snapshot<'a> {
        let reference = &shared.reference;
        Snapshot {
            robot: self.robot.view(),
            reference: reference.bodies(self.frame),
            robot_com: self.com,
            reference_com: reference.com(self.frame),
            joint_pos: &self.joint_pos,
            joint_vel: &self.joint_vel,
            reference_joint_pos: reference.joint_pos(self.frame),
            reference_joint_vel: reference.joint_vel(self.frame),
            nominal_joint_pos: &self.nominal,
            action: &self.action,
            last_action: &self.last_action,
            forbidden_contact_links: self.forbidden_links,
            undesired_contact_bodies: self.undesired_bodies,
            episode_steps: self.steps,
        }
    }

    fn reward(&self, shared: &Shared) -> RewardTerms {
        let snapshot = self.snapshot(shared);
        match shared.config.reward {
            RewardSet::Seed => {
                seed_reward(&shared.config.seed_reward, &shared.spec, &snapshot, &self.robot_rel, &self.reference_rel)
            }
            RewardSet::BeyondMimic => beyond_mimic_reward(&shared.config.beyond_mimic_reward, &shared.spec, &snapshot),
        }
    }

    fn failure(&self, shared: &Shared) -> Option<Failure> {
        let t = &shared.config.termination;
        let reference = shared.reference.bodies(self.frame);
        let a = shared.spec.anchor;
        if t.anchor_height_m.is_some_and(|th| (reference.pos[a].z - self.robot.pos[a].z).abs() > th) {
            return Some(Failure::AnchorHeight);
        }
        if t.anchor_tilt.is_some_and(|th| {
            (projected_gravity_z(&reference.quat[a]) - projected_gravity_z(&self.robot.quat[a])).abs() > th
        }) {
            return Some(Failure::AnchorTilt);
        }
        if t.end_effector_height_m.is_some_and(|th| {
            shared.spec.end_effectors.iter().any(|&e| (reference.pos[e].z - self.robot.pos[e].z).abs() > th)
        }) {
            return Some(Failure::EndEffectorHeight);
        }
        None
    }

    /// The end effector (body index) furthest from its reference height.
    fn worst_end_effector(&self, shared: &Shared) -> Option<usize> {
        let reference = shared.reference.bodies(self.frame);
        let off = |e: usize| (reference.pos[e].z - self.robot.pos[e].z).abs();
        shared.spec.end_effectors.iter().copied().max_by(|&a, &b| off(a).total_cmp(&off(b)))
    }

    fn write_metrics(&self, shared: &Shared, out: &mut [f32]) {
        let reference = shared.reference.bodies(self.frame);
        let n = shared.spec.body_count as f64;
        let body: f64 = reference.pos.iter().zip(&self.robot.pos).map(|(r, p)| (r - p).norm()).sum::<f64>() / n;
        let joints: f64 =
            shared.reference.joint_pos(self.frame).iter().zip(&self.joint_pos).map(|(r, q)| (r - q).abs()).sum::<f64>()
                / shared.spec.joint_count as f64;
        let ee = &shared.spec.end_effectors;
        let ee_error = ee.iter().map(|&e| (reference.pos[e] - self.robot.pos[e]).norm()).sum::<f64>() / ee.len() as f64;
        out[0] = body as f32;
        out[1] = joints as f32;
        out[2] = ee_error as f32;
    }

    fn observe(&mut self, shared: &Shared, actor: &mut [f32], critic: &mut [f32]) {
        {
            let snapshot = self.snapshot(shared);
            let ctx = ObsContext {
                spec: &shared.spec,
                snapshot: &snapshot,
                robot: &self.robot_rel,
                reference: &self.reference_rel,
            };
            shared.critic.write(&ctx, critic);
            shared.actor.write(&ctx, actor);
        }
        if shared.actor.has_noise() {
            let rng = &mut self.rng;
            shared.actor.add_noise(&shared.spec, actor, |h| rng.gen_range(-h..=h));
        }
    }
}
