use std::path::Path;
use std::time::Duration;

use crate::{AdaptiveLr, LearnError, PpoConfig};

/// What the policy did for a batch of observations.
#[derive(Debug, Clone, PartialEq)]
pub struct Acted {
    /// `rows × action_dim`: `mean + std · noise`.
    pub actions: Vec<f32>,
    /// Log-density of each row's action under the policy (summed over action dimensions).
    pub log_prob: Vec<f32>,
    pub mean: Vec<f32>,
    /// Per action dimension (the policy's standard deviation does not depend on the state).
    pub std: Vec<f32>,
}

/// One PPO minibatch, rows gathered from a rollout. Observations are already normalized.
#[derive(Debug, Clone, Copy)]
pub struct Minibatch<'a> {
    pub rows: usize,
    pub actor_obs: &'a [f32],
    pub critic_obs: &'a [f32],
    pub actions: &'a [f32],
    pub old_log_prob: &'a [f32],
    pub old_mean: &'a [f32],
    /// `rows × action_dim`.
    pub old_std: &'a [f32],
    pub old_values: &'a [f32],
    pub advantages: &'a [f32],
    pub returns: &'a [f32],
}

/// Wall time of one update, by phase.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateTimes {
    /// Networks and losses.
    pub forward: Duration,
    pub backward: Duration,
    /// Gradient clipping and the Adam step.
    pub optimizer: Duration,
}

impl std::ops::AddAssign for UpdateTimes {
    fn add_assign(&mut self, o: Self) {
        self.forward += o.forward;
        self.backward += o.backward;
        self.optimizer += o.optimizer;
    }
}

impl UpdateTimes {
    pub fn total(&self) -> Duration {
        self.forward + self.backward + self.optimizer
    }
}

/// Losses and diagnostics of one minibatch step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    pub surrogate: f64,
    pub value_loss: f64,
    pub entropy: f64,
    /// KL divergence from the policy that collected the data (before this step).
    pub kl: f64,
    pub grad_norm: f64,
    pub times: UpdateTimes,
}

/// One fully connected layer: `y = W x + b`, `W` row-major `outputs × inputs`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// An MLP's weights: ELU between layers, none after the last.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpWeights {
    pub layers: Vec<Dense>,
}

impl MlpWeights {
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// The network on one row in plain f64 arithmetic: an independent check of any backend.
    pub fn forward(&self, x: &[f32]) -> Vec<f64> {
        let mut h: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        for (k, layer) in self.layers.iter().enumerate() {
            let mut y: Vec<f64> = layer.bias.iter().map(|&b| f64::from(b)).collect();
            for (o, out) in y.iter_mut().enumerate() {
                let row = &layer.weight[o * layer.inputs..(o + 1) * layer.inputs];
                *out += row.iter().zip(&h).map(|(&w, x)| f64::from(w) * x).sum::<f64>();
            }
            if k + 1 < self.layers.len() {
                y.iter_mut().for_each(|v| *v = if *v > 0.0 { *v } else { v.exp_m1() });
            }
            h = y;
        }
        h
    }
}

/// The networks of an asymmetric actor-critic, behind which the framework can change (CPU, GPU,
/// another library) without the learner noticing. Observations come normalized, row-major.
pub trait ActorCritic {
    fn actor_dim(&self) -> usize;
    fn critic_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    /// Samples actions `mean + std · noise` (`noise` standard normal, `rows × action_dim`).
    fn act(&self, actor_obs: &[f32], noise: &[f32]) -> Acted;
    /// The deterministic policy (the Gaussian's mean).
    fn mean_action(&self, actor_obs: &[f32]) -> Vec<f32>;
    fn values(&self, critic_obs: &[f32]) -> Vec<f32>;
    fn action_std(&self) -> Vec<f32>;
    /// One PPO minibatch step: clipped surrogate, (clipped) value loss, entropy bonus; the learning
    /// rate adapted by this minibatch's KL before the step; gradient-norm clipping; Adam.
    fn ppo_step(&mut self, batch: &Minibatch<'_>, config: &PpoConfig, lr: &mut AdaptiveLr) -> StepStats;
    /// Weights and optimizer state.
    fn save(&self, path: &Path) -> Result<(), LearnError>;
    fn load(&mut self, path: &Path) -> Result<(), LearnError>;
    fn actor_weights(&self) -> MlpWeights;
}
