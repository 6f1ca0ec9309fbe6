//! Everything that changes in a [`TrackingEnv`] as it steps, so a checkpoint can put the
//! environment back exactly where it was: a resumed training then steps, samples and learns
//! bit for bit as one that was never stopped.
//!
//! What is saved: each instance's MuJoCo integration state (`mj_getState` with
//! `mjSTATE_INTEGRATION`: time, qpos, qvel, act, warm start, controls, applied forces, mocap), its
//! random stream's position, its episode counters and last actions; the observation, reward and
//! done buffers as the learner last read them; the start sampler's failure statistics. What is not:
//! the randomized models and nominal poses (drawn from the seed when the environment is built, so
//! the same seed and config rebuild them) and the quantities derived from the state (recomputed
//! with `mj_step1`, which the environment runs ahead of every control step anyway).

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Done, EpisodeRecord, TrackingEnv};
use crate::TrackError;
use crate::sampler::SamplerState;

const STATE: u32 = MjtState::mjSTATE_INTEGRATION as u32;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct InstanceState {
    physics: Vec<f64>,
    /// The ChaCha stream's word position (a u128, as text: JSON numbers stop at 2⁵³ exactly).
    rng_word_pos: String,
    frame: usize,
    start_frame: usize,
    steps: usize,
    total_reward: f64,
    action: Vec<f64>,
    last_action: Vec<f64>,
    next_push: Option<usize>,
    forbidden_links: usize,
    undesired_bodies: usize,
}

/// A [`TrackingEnv`]'s evolving state; see the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    seed: u64,
    instances: Vec<InstanceState>,
    sampler: SamplerState,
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
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            seed: self.shared.config.seed,
            instances: self
                .instances
                .iter()
                .map(|i| InstanceState {
                    physics: i.data.state(STATE).into_vec(),
                    rng_word_pos: i.rng.get_word_pos().to_string(),
                    frame: i.frame,
                    start_frame: i.start_frame,
                    steps: i.steps,
                    total_reward: i.total_reward,
                    action: i.action.clone(),
                    last_action: i.last_action.clone(),
                    next_push: i.next_push,
                    forbidden_links: i.forbidden_links,
                    undesired_bodies: i.undesired_bodies,
                })
                .collect(),
            sampler: self.sampler.learned(),
            actor_obs: self.actor_obs.clone(),
            critic_obs: self.critic_obs.clone(),
            terminal_critic_obs: self.terminal_critic_obs.clone(),
            rewards: self.rewards.clone(),
            dones: self.dones.clone(),
            reward_terms: self.reward_terms.clone(),
            metrics: self.metrics.clone(),
            finished: self.finished.clone(),
            divergences: self.divergences,
        }
    }

    /// Puts back a [`Self::snapshot`] of an environment built with the same robot, reference,
    /// config and instance count.
    pub fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), TrackError> {
        let mismatch = |message: String| TrackError::Config { origin: "(checkpoint)".into(), message };
        if snapshot.seed != self.shared.config.seed || snapshot.instances.len() != self.instances.len() {
            return Err(mismatch(format!(
                "the saved environment has seed {} and {} instances, this one seed {} and {}",
                snapshot.seed,
                snapshot.instances.len(),
                self.shared.config.seed,
                self.instances.len()
            )));
        }
        let sizes = [
            (snapshot.actor_obs.len(), self.actor_obs.len()),
            (snapshot.critic_obs.len(), self.critic_obs.len()),
            (snapshot.terminal_critic_obs.len(), self.terminal_critic_obs.len()),
            (snapshot.metrics.len(), self.metrics.len()),
        ];
        if sizes.iter().any(|(a, b)| a != b) {
            return Err(mismatch("the saved observations have other sizes (another observation set?)".into()));
        }
        self.sampler.restore(snapshot.sampler.clone()).map_err(mismatch)?;
        for (inst, saved) in self.instances.iter_mut().zip(&snapshot.instances) {
            if saved.action.len() != inst.action.len() {
                return Err(mismatch("the saved actions have another size (another robot?)".into()));
            }
            let word_pos: u128 = saved
                .rng_word_pos
                .parse()
                .map_err(|_| mismatch(format!("`{}` is no stream position", saved.rng_word_pos)))?;
            inst.data.set_state(&saved.physics, STATE).map_err(|e| mismatch(format!("physics state: {e}")))?;
            inst.rng.set_word_pos(word_pos);
            inst.frame = saved.frame;
            inst.start_frame = saved.start_frame;
            inst.steps = saved.steps;
            inst.total_reward = saved.total_reward;
            inst.action.clone_from(&saved.action);
            inst.last_action.clone_from(&saved.last_action);
            inst.next_push = saved.next_push;
            inst.forbidden_links = saved.forbidden_links;
            inst.undesired_bodies = saved.undesired_bodies;
        }
        let shared = &self.shared;
        for inst in &mut self.instances {
            inst.data.step1();
            inst.read_state(shared);
        }
        self.actor_obs.clone_from(&snapshot.actor_obs);
        self.critic_obs.clone_from(&snapshot.critic_obs);
        self.terminal_critic_obs.clone_from(&snapshot.terminal_critic_obs);
        self.rewards.clone_from(&snapshot.rewards);
        self.dones.clone_from(&snapshot.dones);
        // The last step's terms, for the logs only (each step rewrites them): a checkpoint from a
        // build with fewer reward terms resumes with zeros instead.
        if snapshot.reward_terms.len() == self.reward_terms.len() {
            self.reward_terms.clone_from(&snapshot.reward_terms);
        }
        self.metrics.clone_from(&snapshot.metrics);
        self.finished.clone_from(&snapshot.finished);
        self.divergences = snapshot.divergences;
        Ok(())
    }
}
