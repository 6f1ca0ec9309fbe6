//! The network side of learning, timed on synthetic data: one PPO minibatch step (actor and
//! critic forward, losses, backward, clipping, Adam) and one batched actor inference, at the sizes
//! `../shared/reference/nn.md` measured PyTorch on, so the two compare directly.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{ActorCritic, AdaptiveLr, Minibatch, PpoConfig, TchActorCritic, UpdateTimes};

/// Sizes of the timed workload.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct UpdateWorkload {
    pub actor_obs: usize,
    pub critic_obs: usize,
    pub actions: usize,
    /// Rows of one PPO minibatch.
    pub batch: usize,
    /// Rows of one inference (one rollout step of that many environments).
    pub infer_rows: usize,
    pub reps: usize,
}

impl Default for UpdateWorkload {
    /// nn.md's: actor 300, critic 450, 29 actions, minibatch 24,576, inference on 4,096, 12 reps.
    fn default() -> Self {
        Self { actor_obs: 300, critic_obs: 450, actions: 29, batch: 24_576, infer_rows: 4096, reps: 12 }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct UpdateReport {
    pub workload: UpdateWorkload,
    pub threads: usize,
    /// Medians over the repetitions, milliseconds.
    pub train_step_ms: f64,
    pub forward_ms: f64,
    pub backward_ms: f64,
    pub optimizer_ms: f64,
    pub infer_ms: f64,
    /// 5 epochs × 4 minibatches (BeyondMimic's update), seconds.
    pub ppo_update_secs: f64,
}

fn median(mut values: Vec<Duration>) -> f64 {
    values.sort();
    values.get(values.len() / 2).map_or(0.0, |d| d.as_secs_f64() * 1e3)
}

pub fn update(workload: UpdateWorkload, config: &PpoConfig, threads: usize) -> UpdateReport {
    crate::set_backend_threads(threads);
    let w = workload;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut fill = |n: usize, scale: f32| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-scale..scale)).collect() };
    let actor_obs = fill(w.batch * w.actor_obs, 1.0);
    let critic_obs = fill(w.batch * w.critic_obs, 1.0);
    let noise = fill(w.batch * w.actions, 1.5);
    let advantages = fill(w.batch, 1.0);
    let returns = fill(w.batch, 2.0);
    let infer_obs = actor_obs[..w.infer_rows.min(w.batch) * w.actor_obs].to_vec();
    let mut net = TchActorCritic::new(w.actor_obs, w.critic_obs, w.actions, config);
    let acted = net.act(&actor_obs, &noise);
    let old_values = net.values(&critic_obs);
    let old_std: Vec<f32> = acted.std.iter().cycle().take(w.batch * w.actions).copied().collect();
    let batch = Minibatch {
        rows: w.batch,
        actor_obs: &actor_obs,
        critic_obs: &critic_obs,
        actions: &acted.actions,
        old_log_prob: &acted.log_prob,
        old_mean: &acted.mean,
        old_std: &old_std,
        old_values: &old_values,
        advantages: &advantages,
        returns: &returns,
    };
    let mut lr = AdaptiveLr { lr: config.learning_rate, desired_kl: None };
    let mut steps: Vec<UpdateTimes> = Vec::new();
    let mut infer = Vec::new();
    for rep in 0..w.reps + 2 {
        let stats = net.ppo_step(&batch, config, &mut lr);
        let tick = Instant::now();
        std::hint::black_box(net.mean_action(&infer_obs));
        let infer_time = tick.elapsed();
        if rep >= 2 {
            steps.push(stats.times);
            infer.push(infer_time);
        }
    }
    let train_step_ms = median(steps.iter().map(UpdateTimes::total).collect());
    UpdateReport {
        workload: w,
        threads,
        train_step_ms,
        forward_ms: median(steps.iter().map(|t| t.forward).collect()),
        backward_ms: median(steps.iter().map(|t| t.backward).collect()),
        optimizer_ms: median(steps.iter().map(|t| t.optimizer).collect()),
        infer_ms: median(infer),
        ppo_update_secs: train_step_ms * (config.epochs * config.minibatches) as f64 / 1e3,
    }
}
