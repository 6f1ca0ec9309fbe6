use std::fs;
use std::path::Path;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::{
    ActorCritic, AdaptiveLr, LearnError, LrSchedule, Minibatch, Normalizer, PpoConfig, StepEnd, UpdateTimes, VecEnv,
    gae,
};

const POLICY_FILE: &str = "policy.safetensors";
const STATE_FILE: &str = "trainer.json";

/// Everything besides the networks that a resumed run needs to continue where it stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    pub config: PpoConfig,
    pub iteration: u64,
    /// Environment steps collected so far (instances × steps).
    pub samples: u64,
    pub lr: AdaptiveLr,
    pub actor_normalizer: Normalizer,
    pub critic_normalizer: Normalizer,
}

impl TrainerState {
    /// The learner state saved in a checkpoint folder that [`Trainer::save`] wrote (its
    /// `trainer.json`; the networks stay on disk).
    pub fn read(dir: &Path) -> Result<Self, LearnError> {
        let path = dir.join(STATE_FILE);
        let bad = |message: String| LearnError::Checkpoint { path: path.clone(), message };
        let text = fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
    }

    /// An error naming the checkpoint in `dir` unless its networks are the sizes `ours` asks for.
    pub fn check_networks(&self, ours: &PpoConfig, dir: &Path) -> Result<(), LearnError> {
        let theirs = &self.config;
        if ours.actor_hidden == theirs.actor_hidden && ours.critic_hidden == theirs.critic_hidden {
            return Ok(());
        }
        Err(LearnError::Checkpoint {
            path: dir.join(STATE_FILE),
            message: format!(
                "networks {:?}/{:?} differ from this run's {:?}/{:?}",
                theirs.actor_hidden, theirs.critic_hidden, ours.actor_hidden, ours.critic_hidden
            ),
        })
    }
}

/// What one iteration did, for progress lines and training curves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IterationStats {
    pub iteration: u64,
    pub samples: u64,
    pub mean_step_reward: f64,
    /// Episodes that ended during this iteration's rollout.
    pub episodes: usize,
    pub mean_episode_return: Option<f64>,
    pub mean_episode_length: Option<f64>,
    /// Share of the ended episodes that failed (terminated) rather than being cut off.
    pub terminated_fraction: Option<f64>,
    /// The environment's diagnostics, averaged over the rollout.
    pub metrics: Vec<(String, f64)>,
    pub surrogate: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub grad_norm: f64,
    /// The rate at the end of the iteration (the adaptive schedule's state).
    pub learning_rate: f64,
    /// The mean and the largest rate over the iteration's minibatch steps: the adaptive schedule
    /// moves the rate after every minibatch, so the end value alone can hide what the steps used.
    pub learning_rate_mean: f64,
    pub learning_rate_max: f64,
    pub mean_action_std: f64,
    /// Wall time stepping the environment.
    pub env_time: Duration,
    /// Wall time of the batched actor and critic forward passes during the rollout.
    pub policy_time: Duration,
    /// Wall time of GAE, shuffling and the minibatch steps.
    pub update_time: Duration,
    pub update_split: UpdateTimes,
}

impl IterationStats {
    /// The environment diagnostic `name`, averaged over the rollout.
    pub fn metric(&self, name: &str) -> Option<f64> {
        self.metrics.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// Environment steps per second of wall time, updates included.
    pub fn steps_per_sec(&self, steps: usize) -> f64 {
        steps as f64 / (self.env_time + self.policy_time + self.update_time).as_secs_f64().max(1e-9)
    }
}

/// PPO over a [`VecEnv`] with any [`ActorCritic`].
pub struct Trainer<B> {
    pub backend: B,
    pub state: TrainerState,
    /// The rollout buffers, kept between iterations so their capacity is allocated once.
    rollout: Rollout,
}

/// One rollout, `T × n` rows.
#[derive(Default)]
struct Rollout {
    actor_obs: Vec<f32>,
    critic_obs: Vec<f32>,
    actions: Vec<f32>,
    log_prob: Vec<f32>,
    mean: Vec<f32>,
    std: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    ends: Vec<StepEnd>,
    terminal_values: Vec<f32>,
}

impl Rollout {
    fn clear(&mut self) {
        for buffer in [
            &mut self.actor_obs,
            &mut self.critic_obs,
            &mut self.actions,
            &mut self.log_prob,
            &mut self.mean,
            &mut self.std,
            &mut self.values,
            &mut self.rewards,
            &mut self.terminal_values,
        ] {
            buffer.clear();
        }
        self.ends.clear();
    }
}

fn gather(source: &[f32], width: usize, rows: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows.len() * width);
    for &r in rows {
        out.extend_from_slice(&source[r * width..(r + 1) * width]);
    }
    out
}

impl<B: ActorCritic> Trainer<B> {
    pub fn new(config: PpoConfig, backend: B) -> Self {
        let lr = AdaptiveLr {
            lr: config.learning_rate,
            desired_kl: (config.schedule == LrSchedule::Adaptive).then_some(config.desired_kl),
        };
        let state = TrainerState {
            iteration: 0,
            samples: 0,
            lr,
            actor_normalizer: Normalizer::new(backend.actor_dim()),
            critic_normalizer: Normalizer::new(backend.critic_dim()),
            config,
        };
        Self { backend, state, rollout: Rollout::default() }
    }

    pub fn config(&self) -> &PpoConfig {
        &self.state.config
    }

    /// Fails when the environment's dimensions are not the networks'.
    pub fn check_env(&self, env: &impl VecEnv) -> Result<(), LearnError> {
        let b = &self.backend;
        let ours = (b.actor_dim(), b.critic_dim(), b.action_dim());
        let theirs = (env.actor_dim(), env.critic_dim(), env.action_dim());
        if ours != theirs || env.num_envs() == 0 {
            return Err(LearnError::Env {
                message: format!(
                    "the policy expects (actor obs, critic obs, actions) = {ours:?}, the environment gives {theirs:?} \
                     with {} instances",
                    env.num_envs()
                ),
            });
        }
        Ok(())
    }

    fn normalized(normalizer: &Normalizer, enabled: bool, raw: &[f32], out: &mut Vec<f32>) {
        let start = out.len();
        out.extend_from_slice(raw);
        if enabled {
            normalizer.normalize(raw, &mut out[start..]);
        }
    }

    /// The deterministic policy's actions for raw (unnormalized) actor observations.
    pub fn policy_actions(&self, raw_actor_obs: &[f32]) -> Vec<f32> {
        let mut obs = Vec::with_capacity(raw_actor_obs.len());
        Self::normalized(
            &self.state.actor_normalizer,
            self.state.config.normalize_observations,
            raw_actor_obs,
            &mut obs,
        );
        self.backend.mean_action(&obs)
    }

    /// The deterministic policy, normalizer included, with per-time-step tables and metadata, ready
    /// for [`crate::onnx::PolicyGraph::write`].
    pub fn policy_graph(
        &self,
        tables: Vec<crate::onnx::TimeTable>,
        metadata: Vec<(String, String)>,
    ) -> crate::onnx::PolicyGraph {
        crate::onnx::PolicyGraph {
            actor: self.backend.actor_weights(),
            normalizer: self.state.config.normalize_observations.then(|| self.state.actor_normalizer.affine()),
            tables,
            action_offset: None,
            last_action_at: None,
            metadata,
        }
    }

    /// One PPO iteration: a rollout of `steps_per_env` steps on every instance, then the update.
    pub fn iterate<E: VecEnv>(&mut self, env: &mut E) -> IterationStats {
        let config = self.state.config.clone();
        let (n, steps) = (env.num_envs(), config.steps_per_env);
        let (dc, na) = (env.critic_dim(), env.action_dim());
        let metric_names = env.metric_names();
        let mut metric_sums = vec![0.0f64; metric_names.len()];
        // Noise and shuffling derive from (seed, iteration): a resumed run draws what it would have.
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ self.state.iteration.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mut rollout = std::mem::take(&mut self.rollout);
        rollout.clear();
        let (mut env_time, mut policy_time) = (Duration::ZERO, Duration::ZERO);
        let normalize = config.normalize_observations;

        for _ in 0..steps {
            let tick = Instant::now();
            if normalize {
                self.state.actor_normalizer.update(env.actor_obs());
                self.state.critic_normalizer.update(env.critic_obs());
            }
            let actor_start = rollout.actor_obs.len();
            Self::normalized(&self.state.actor_normalizer, normalize, env.actor_obs(), &mut rollout.actor_obs);
            let critic_start = rollout.critic_obs.len();
            Self::normalized(&self.state.critic_normalizer, normalize, env.critic_obs(), &mut rollout.critic_obs);
            let noise: Vec<f32> = (0..n * na).map(|_| StandardNormal.sample(&mut rng)).collect();
            let acted = self.backend.act(&rollout.actor_obs[actor_start..], &noise);
            rollout.values.extend(self.backend.values(&rollout.critic_obs[critic_start..]));
            policy_time += tick.elapsed();

            let tick = Instant::now();
            env.step(&acted.actions);
            env_time += tick.elapsed();

            let tick = Instant::now();
            rollout.rewards.extend_from_slice(env.rewards());
            let ends: Vec<StepEnd> = (0..n).map(|i| env.end(i)).collect();
            let truncated: Vec<usize> = (0..n).filter(|&i| ends[i] == StepEnd::Truncated).collect();
            let mut terminal_values = vec![0.0f32; n];
            if !truncated.is_empty() {
                let raw = gather(env.terminal_critic_obs(), dc, &truncated);
                let mut obs = Vec::with_capacity(raw.len());
                Self::normalized(&self.state.critic_normalizer, normalize, &raw, &mut obs);
                for (&i, v) in truncated.iter().zip(self.backend.values(&obs)) {
                    terminal_values[i] = v;
                }
            }
            rollout.terminal_values.extend(terminal_values);
            rollout.ends.extend(ends);
            for row in env.metrics().chunks_exact(metric_names.len().max(1)) {
                metric_sums.iter_mut().zip(row).for_each(|(s, &m)| *s += f64::from(m));
            }
            rollout.std.extend(acted.std.iter().cycle().take(n * na));
            rollout.actions.extend(acted.actions);
            rollout.log_prob.extend(acted.log_prob);
            rollout.mean.extend(acted.mean);
            policy_time += tick.elapsed();
        }

        let update_start = Instant::now();
        let mut last_obs = Vec::with_capacity(n * dc);
        Self::normalized(&self.state.critic_normalizer, normalize, env.critic_obs(), &mut last_obs);
        let last_values = self.backend.values(&last_obs);
        let (mut advantages, returns) = gae(
            &rollout.rewards,
            &rollout.values,
            &rollout.ends,
            &rollout.terminal_values,
            &last_values,
            config.gamma as f32,
            config.lambda as f32,
        );
        if config.normalize_advantages && advantages.len() > 1 {
            let len = advantages.len() as f64;
            let mean = advantages.iter().map(|&a| f64::from(a)).sum::<f64>() / len;
            let var = advantages.iter().map(|&a| (f64::from(a) - mean).powi(2)).sum::<f64>() / (len - 1.0);
            let scale = 1.0 / (var.sqrt() + 1e-8);
            advantages.iter_mut().for_each(|a| *a = ((f64::from(*a) - mean) * scale) as f32);
        }

        let total = n * steps;
        let minibatch = total.div_ceil(config.minibatches);
        let mut order: Vec<usize> = (0..total).collect();
        let mut sums = [0.0f64; 5];
        let mut split = UpdateTimes::default();
        let mut count = 0usize;
        let (mut lr_sum, mut lr_max) = (0.0f64, 0.0f64);
        let da = env.actor_dim();
        for _ in 0..config.epochs {
            order.shuffle(&mut rng);
            for rows in order.chunks(minibatch) {
                let actor_obs = gather(&rollout.actor_obs, da, rows);
                let critic_obs = gather(&rollout.critic_obs, dc, rows);
                let actions = gather(&rollout.actions, na, rows);
                let old_mean = gather(&rollout.mean, na, rows);
                let old_std = gather(&rollout.std, na, rows);
                let old_log_prob = gather(&rollout.log_prob, 1, rows);
                let old_values = gather(&rollout.values, 1, rows);
                let batch_advantages = gather(&advantages, 1, rows);
                let batch_returns = gather(&returns, 1, rows);
                let batch = Minibatch {
                    rows: rows.len(),
                    actor_obs: &actor_obs,
                    critic_obs: &critic_obs,
                    actions: &actions,
                    old_log_prob: &old_log_prob,
                    old_mean: &old_mean,
                    old_std: &old_std,
                    old_values: &old_values,
                    advantages: &batch_advantages,
                    returns: &batch_returns,
                };
                let stats = self.backend.ppo_step(&batch, &config, &mut self.state.lr);
                lr_sum += self.state.lr.lr;
                lr_max = lr_max.max(self.state.lr.lr);
                for (s, v) in
                    sums.iter_mut().zip([stats.surrogate, stats.value_loss, stats.entropy, stats.kl, stats.grad_norm])
                {
                    *s += v;
                }
                split += stats.times;
                count += 1;
            }
        }
        let update_time = update_start.elapsed();

        self.state.iteration += 1;
        self.state.samples += total as u64;
        let episodes = env.take_finished_episodes();
        let mean_of = |f: &dyn Fn(&crate::Episode) -> f64| {
            (!episodes.is_empty()).then(|| episodes.iter().map(f).sum::<f64>() / episodes.len() as f64)
        };
        let std = self.backend.action_std();
        let k = count.max(1) as f64;
        let mean_step_reward = rollout.rewards.iter().map(|&r| f64::from(r)).sum::<f64>() / total.max(1) as f64;
        self.rollout = rollout;
        IterationStats {
            iteration: self.state.iteration,
            samples: self.state.samples,
            mean_step_reward,
            episodes: episodes.len(),
            mean_episode_return: mean_of(&|e| e.total_reward),
            mean_episode_length: mean_of(&|e| e.length as f64),
            terminated_fraction: mean_of(&|e| f64::from(u8::from(e.terminated))),
            metrics: metric_names.into_iter().zip(metric_sums.iter().map(|s| s / total.max(1) as f64)).collect(),
            surrogate: sums[0] / k,
            value_loss: sums[1] / k,
            entropy: sums[2] / k,
            kl: sums[3] / k,
            grad_norm: sums[4] / k,
            learning_rate: self.state.lr.lr,
            learning_rate_mean: lr_sum / k,
            learning_rate_max: lr_max,
            mean_action_std: std.iter().map(|&s| f64::from(s)).sum::<f64>() / std.len().max(1) as f64,
            env_time,
            policy_time,
            update_time,
            update_split: split,
        }
    }

    /// Writes `dir/policy.safetensors` and `dir/trainer.json`. The folder appears whole or not at
    /// all: it is written beside as `dir.partial`, then renamed.
    pub fn save(&self, dir: &Path) -> Result<(), LearnError> {
        self.save_with(dir, &[])
    }

    /// [`Self::save`], with more files in the folder (`(name, bytes)`: the environment's state,
    /// which the learner does not know).
    pub fn save_with(&self, dir: &Path, extra: &[(&str, &[u8])]) -> Result<(), LearnError> {
        let partial = dir.with_extension("partial");
        let _ = fs::remove_dir_all(&partial);
        fs::create_dir_all(&partial).map_err(|e| LearnError::io(&partial, e))?;
        for (name, bytes) in extra {
            fs::write(partial.join(name), bytes).map_err(|e| LearnError::io(&partial, e))?;
        }
        self.backend.save(&partial.join(POLICY_FILE))?;
        let state = serde_json::to_string_pretty(&self.state).map_err(|e| LearnError::io(dir, e))?;
        fs::write(partial.join(STATE_FILE), state).map_err(|e| LearnError::io(&partial, e))?;
        if dir.exists() {
            fs::remove_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
        }
        fs::rename(&partial, dir).map_err(|e| LearnError::io(dir, e))
    }

    /// Continues from a folder [`Trainer::save`] wrote. The network sizes must be this trainer's.
    pub fn resume(&mut self, dir: &Path) -> Result<(), LearnError> {
        self.state = self.load_checkpoint(dir)?;
        Ok(())
    }

    /// Starts from a folder [`Trainer::save`] wrote under this trainer's own configuration: the
    /// policy and critic (their weights, action std and optimizer moments), the normalizers, the
    /// iteration and sample counts and the learning rate it had reached come from the checkpoint;
    /// every hyperparameter (KL target, clip, epochs, …) is this trainer's. A branch of a run,
    /// to change settings partway without starting over. The network sizes must be this trainer's.
    pub fn start_from(&mut self, dir: &Path) -> Result<(), LearnError> {
        let theirs = self.load_checkpoint(dir)?;
        let config = self.state.config.clone();
        let lr = match config.schedule {
            LrSchedule::Adaptive => AdaptiveLr {
                lr: theirs.lr.lr.clamp(config.min_learning_rate, config.max_learning_rate),
                desired_kl: Some(config.desired_kl),
            },
            LrSchedule::Fixed => AdaptiveLr { lr: config.learning_rate, desired_kl: None },
        };
        self.state = TrainerState { config, lr, ..theirs };
        Ok(())
    }

    /// Loads the networks of the checkpoint in `dir` and returns its learner state, after checking
    /// that its networks and observations are this trainer's.
    fn load_checkpoint(&mut self, dir: &Path) -> Result<TrainerState, LearnError> {
        let state = TrainerState::read(dir)?;
        state.check_networks(&self.state.config, dir)?;
        let bad = |message: String| LearnError::Checkpoint { path: dir.join(STATE_FILE), message };
        if state.actor_normalizer.dim() != self.backend.actor_dim()
            || state.critic_normalizer.dim() != self.backend.critic_dim()
        {
            return Err(bad("observation sizes differ from this run's (another task or observation set?)".into()));
        }
        self.backend.load(&dir.join(POLICY_FILE))?;
        Ok(state)
    }
}
