//! Reinforcement learning for understudy: asymmetric actor-critic PPO that turns any vectorized
//! environment into a policy.
//!
//! * [`VecEnv`] — all the learner knows of a task: batched actor and critic observations, rewards,
//!   and whether each instance ran on, failed ([`StepEnd::Terminated`]) or was cut off
//!   ([`StepEnd::Truncated`], whose value is bootstrapped). No robot, no MuJoCo.
//! * [`Trainer`] — rollouts with one batched actor forward pass per step, [`gae`], advantage
//!   normalization, epochs of shuffled minibatches, the adaptive-KL learning rate
//!   ([`AdaptiveLr`]), empirical observation normalization ([`Normalizer`]), and checkpoints that
//!   resume ([`Trainer::save`], [`Trainer::resume`]).
//! * [`ActorCritic`] — the small trait the networks live behind (act, value, one PPO minibatch step,
//!   save/load, export of the actor's weights); [`TchActorCritic`] implements it on libtorch.
//! * [`onnx`] — writes a policy (normalizer, MLP and per-time-step tables) as an ONNX graph.
//! * [`toy`] — a small control task the learner is tested on.
//!
//! Defaults follow BeyondMimic (rsl_rl): [`PpoConfig`].

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod backend;
pub mod bench;
mod config;
mod env;
mod error;
mod gae;
mod normalizer;
pub mod onnx;
mod tch_backend;
pub mod toy;
mod trainer;

pub use backend::{Acted, ActorCritic, Dense, Minibatch, MlpWeights, StepStats, UpdateTimes};
pub use config::{LrSchedule, PpoConfig};
pub use env::{Episode, StepEnd, VecEnv};
pub use error::LearnError;
pub use gae::{AdaptiveLr, gae};
pub use normalizer::Normalizer;
pub use tch_backend::TchActorCritic;
pub use trainer::{IterationStats, Trainer, TrainerState};

/// Threads libtorch uses for one network operation (its own pool, separate from rayon's).
pub fn set_backend_threads(threads: usize) {
    tch::set_num_threads(threads.clamp(1, i32::MAX as usize) as i32);
}
