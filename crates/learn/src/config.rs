use serde::{Deserialize, Serialize};

use crate::LearnError;

/// How the learning rate moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// Adapted per minibatch to keep the policy's KL divergence near `desired_kl`.
    Adaptive,
    Fixed,
}

/// PPO hyperparameters. Defaults are BeyondMimic's (rsl_rl's `PPO` as its tracking task sets it),
/// except the number of environments, which is the caller's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Control steps each instance contributes per iteration.
    pub steps_per_env: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub clip: f64,
    pub gamma: f64,
    pub lambda: f64,
    pub value_coef: f64,
    pub clipped_value_loss: bool,
    pub entropy_coef: f64,
    pub learning_rate: f64,
    pub schedule: LrSchedule,
    pub desired_kl: f64,
    /// Bounds of the adaptive schedule's rate (rsl_rl's: 1e-5 and 1e-2).
    pub min_learning_rate: f64,
    pub max_learning_rate: f64,
    pub max_grad_norm: f64,
    /// Initial standard deviation of the Gaussian policy (learned, state-independent, per action).
    pub init_std: f64,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub normalize_observations: bool,
    /// Advantages scaled to zero mean, unit variance over the whole batch.
    pub normalize_advantages: bool,
    /// Seeds network initialization, action noise and minibatch shuffling.
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            steps_per_env: 24,
            epochs: 5,
            minibatches: 4,
            clip: 0.2,
            gamma: 0.99,
            lambda: 0.95,
            value_coef: 1.0,
            clipped_value_loss: true,
            entropy_coef: 0.005,
            learning_rate: 1e-3,
            schedule: LrSchedule::Adaptive,
            desired_kl: 0.01,
            min_learning_rate: crate::AdaptiveLr::MIN,
            max_learning_rate: crate::AdaptiveLr::MAX,
            max_grad_norm: 1.0,
            init_std: 1.0,
            actor_hidden: vec![512, 256, 128],
            critic_hidden: vec![512, 256, 128],
            normalize_observations: true,
            normalize_advantages: true,
            seed: 1,
        }
    }
}

impl PpoConfig {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, LearnError> {
        let config: Self =
            toml::from_str(text).map_err(|e| LearnError::Config { origin: origin.into(), message: e.to_string() })?;
        config.validate().map_err(|message| LearnError::Config { origin: origin.into(), message })?;
        Ok(config)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks the values make sense together; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("steps_per_env", self.steps_per_env),
            ("epochs", self.epochs),
            ("minibatches", self.minibatches),
            ("actor_hidden (layers)", self.actor_hidden.len()),
            ("critic_hidden (layers)", self.critic_hidden.len()),
        ];
        for (key, value) in positive {
            if value == 0 {
                return Err(format!("`{key}` must be at least 1"));
            }
        }
        if let Some(width) = self.actor_hidden.iter().chain(&self.critic_hidden).find(|&&w| w == 0) {
            return Err(format!("hidden layer widths must be at least 1, got {width}"));
        }
        for (key, value, lo, hi) in [
            ("gamma", self.gamma, 0.0, 1.0),
            ("lambda", self.lambda, 0.0, 1.0),
            ("clip", self.clip, 1e-6, 10.0),
            ("learning_rate", self.learning_rate, 1e-9, 1.0),
            ("init_std", self.init_std, 1e-6, 100.0),
            ("max_grad_norm", self.max_grad_norm, 1e-9, f64::INFINITY),
            ("desired_kl", self.desired_kl, 1e-9, f64::INFINITY),
            ("min_learning_rate", self.min_learning_rate, 1e-12, 1.0),
            ("max_learning_rate", self.max_learning_rate, 1e-12, 1.0),
        ] {
            if !(lo..=hi).contains(&value) {
                return Err(format!("`{key}` = {value} is outside [{lo}, {hi}]"));
            }
        }
        if self.min_learning_rate > self.max_learning_rate {
            return Err(format!(
                "`min_learning_rate` = {} is above `max_learning_rate` = {}",
                self.min_learning_rate, self.max_learning_rate
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_round_trips_and_names_a_bad_key() {
        let config = PpoConfig { epochs: 3, actor_hidden: vec![64, 64], ..PpoConfig::default() };
        assert_eq!(PpoConfig::from_toml(&config.to_toml(), "x").unwrap(), config);
        let err = PpoConfig::from_toml("epoch = 3", "ppo.toml").unwrap_err().to_string();
        assert!(err.contains("ppo.toml") && err.contains("epoch"), "{err}");
        let err = PpoConfig::from_toml("gamma = 1.5", "ppo.toml").unwrap_err().to_string();
        assert!(err.contains("gamma"), "{err}");
    }
}
