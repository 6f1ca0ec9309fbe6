//! A small control task the learner is tested on: a point in the plane steered to a goal.
//!
//! Each instance holds a point and a goal drawn in [−1, 1]². The action is a velocity (0.1 per
//! step per unit, each component clipped to [−10, 10]); the reward is `exp(−2d) / 50` for the distance `d` to
//! the goal, so a full episode's return lies in [0, 1] (values stay small, as BeyondMimic's
//! rewards scaled by the control period do). Leaving the disc of radius 2 fails the episode; 50 steps truncate it. The actor sees
//! only the offset to the goal; the critic also sees the absolute position, the goal and the time
//! (a privileged view, as in the tracking task). An untrained policy returns ≈ 0.13 per episode, one that
//! heads straight for the goal ≈ 1.0.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Episode, StepEnd, VecEnv};

pub const HORIZON: usize = 50;
const SPEED: f32 = 0.1;
/// Large enough that the Gaussian's samples are almost never clipped (a clipped action carries no
/// gradient signal).
const ACTION_LIMIT: f32 = 10.0;
const BOUND: f32 = 2.0;

pub struct PointReach {
    pos: Vec<[f32; 2]>,
    goal: Vec<[f32; 2]>,
    t: Vec<usize>,
    episode_return: Vec<f64>,
    actor: Vec<f32>,
    critic: Vec<f32>,
    terminal_critic: Vec<f32>,
    rewards: Vec<f32>,
    ends: Vec<StepEnd>,
    distance: Vec<f32>,
    finished: Vec<Episode>,
    rng: ChaCha8Rng,
}

impl PointReach {
    pub fn new(num_envs: usize, seed: u64) -> Self {
        let mut env = Self {
            pos: vec![[0.0; 2]; num_envs],
            goal: vec![[0.0; 2]; num_envs],
            t: vec![0; num_envs],
            episode_return: vec![0.0; num_envs],
            actor: vec![0.0; num_envs * 2],
            critic: vec![0.0; num_envs * 7],
            terminal_critic: vec![0.0; num_envs * 7],
            rewards: vec![0.0; num_envs],
            ends: vec![StepEnd::Running; num_envs],
            distance: vec![0.0; num_envs],
            finished: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        for i in 0..num_envs {
            env.reset(i);
        }
        env
    }

    fn reset(&mut self, i: usize) {
        self.pos[i] = [self.rng.gen_range(-1.0..1.0), self.rng.gen_range(-1.0..1.0)];
        self.goal[i] = [self.rng.gen_range(-1.0..1.0), self.rng.gen_range(-1.0..1.0)];
        self.t[i] = 0;
        self.episode_return[i] = 0.0;
        self.observe(i);
    }

    fn observe(&mut self, i: usize) {
        let (p, g) = (self.pos[i], self.goal[i]);
        self.actor[i * 2..i * 2 + 2].copy_from_slice(&[g[0] - p[0], g[1] - p[1]]);
        let time = self.t[i] as f32 / HORIZON as f32;
        self.critic[i * 7..i * 7 + 7].copy_from_slice(&[g[0] - p[0], g[1] - p[1], p[0], p[1], g[0], g[1], time]);
    }
}

impl VecEnv for PointReach {
    fn num_envs(&self) -> usize {
        self.pos.len()
    }

    fn actor_dim(&self) -> usize {
        2
    }

    fn critic_dim(&self) -> usize {
        7
    }

    fn action_dim(&self) -> usize {
        2
    }

    fn actor_obs(&self) -> &[f32] {
        &self.actor
    }

    fn critic_obs(&self) -> &[f32] {
        &self.critic
    }

    fn terminal_critic_obs(&self) -> &[f32] {
        &self.terminal_critic
    }

    fn step(&mut self, actions: &[f32]) {
        for i in 0..self.num_envs() {
            for k in 0..2 {
                let a = actions[i * 2 + k];
                self.pos[i][k] += SPEED * if a.is_finite() { a.clamp(-ACTION_LIMIT, ACTION_LIMIT) } else { 0.0 };
            }
            self.t[i] += 1;
            let (p, g) = (self.pos[i], self.goal[i]);
            let d2 = (p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2);
            self.distance[i] = d2.sqrt();
            self.rewards[i] = (-2.0 * d2.sqrt()).exp() / HORIZON as f32;
            self.episode_return[i] += f64::from(self.rewards[i]);
            self.ends[i] = if p[0].hypot(p[1]) > BOUND {
                StepEnd::Terminated
            } else if self.t[i] >= HORIZON {
                StepEnd::Truncated
            } else {
                StepEnd::Running
            };
            self.observe(i);
            if self.ends[i] != StepEnd::Running {
                self.terminal_critic[i * 7..i * 7 + 7].copy_from_slice(&self.critic[i * 7..i * 7 + 7]);
                self.finished.push(Episode {
                    length: self.t[i],
                    total_reward: self.episode_return[i],
                    terminated: self.ends[i] == StepEnd::Terminated,
                });
                self.reset(i);
            }
        }
    }

    fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    fn end(&self, env: usize) -> StepEnd {
        self.ends[env]
    }

    fn metric_names(&self) -> Vec<String> {
        vec!["distance".into()]
    }

    fn metrics(&self) -> &[f32] {
        &self.distance
    }

    fn take_finished_episodes(&mut self) -> Vec<Episode> {
        std::mem::take(&mut self.finished)
    }
}
