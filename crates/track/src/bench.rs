//! Throughput of the environment against its floor: raw `mj_step` on the same scene (the same
//! per-instance randomized models, the same start state, the same PD targets), the same instances
//! and the same rayon threads.
//!
//! So that both loops simulate the very same trajectories, the measured environment starts without
//! noise, never terminates early, is not pushed and keeps its nominal pose: it then calls exactly the
//! physics the raw loop calls (`the_physics_is_exactly_mj_step` in the tests), and the ratio is the
//! price of everything else — observations, rewards, bookkeeping, the per-step barrier.

use std::sync::Arc;
use std::time::Instant;

use mujoco_rs::prelude::*;
use rayon::prelude::*;
use serde::Serialize;
use understudy_robot::Robot;

use crate::{
    EnvConfig, InitNoise, Randomization, Sampling, Termination, TrackError, TrackingEnv, TrackingReference, randomize,
};

#[derive(Debug, Clone, Serialize)]
pub struct EnvBenchReport {
    pub envs: usize,
    pub threads: usize,
    pub decimation: usize,
    pub control_steps: usize,
    pub env_steps_per_sec: f64,
    pub raw_physics_steps_per_sec: f64,
    /// `env_steps_per_sec / (raw_physics_steps_per_sec / decimation)`; 1.0 is the physics floor.
    pub ratio: f64,
    /// Shares of the instances' CPU time.
    pub physics_share: f64,
    pub observation_share: f64,
    pub reward_share: f64,
    pub reset_share: f64,
    /// Mean episode length in the measured window, control steps.
    pub mean_episode_steps: f64,
    pub divergences: u64,
}

/// Runs `control_steps` zero-action steps of `envs` instances, then the raw physics equivalent.
/// Episodes last until the time limit or the reference's end, whichever is first.
pub fn run(
    robot: &Robot,
    reference: Arc<TrackingReference>,
    config: EnvConfig,
    envs: usize,
    control_steps: usize,
) -> Result<EnvBenchReport, TrackError> {
    let decimation = config.decimation;
    let config = EnvConfig {
        init: InitNoise::none(),
        termination: Termination { anchor_height_m: None, anchor_tilt: None, end_effector_height_m: None },
        randomization: Randomization { push: None, joint_offset_rad: None, ..config.randomization },
        sampling: Sampling { from_start: true, ..config.sampling },
        ..config
    };
    let mut env = TrackingEnv::new(robot, reference.clone(), config.clone(), envs)?;
    let actions = vec![0.0f32; envs * env.action_dim()];
    let before = env.phase_times();
    let started = Instant::now();
    for _ in 0..control_steps {
        env.step(&actions);
    }
    let env_secs = started.elapsed().as_secs_f64();
    let after = env.phase_times();
    let episodes = env.take_finished_episodes();
    let mean_episode_steps = if episodes.is_empty() {
        control_steps as f64
    } else {
        episodes.iter().map(|e| e.length as f64).sum::<f64>() / episodes.len() as f64
    };

    let spent = |a: std::time::Duration, b: std::time::Duration| (a - b).as_secs_f64();
    let physics = spent(after.physics, before.physics);
    let observation = spent(after.observation, before.observation);
    let reward = spent(after.reward, before.reward);
    let reset = spent(after.reset, before.reset);
    let total = (physics + observation + reward + reset).max(f64::MIN_POSITIVE);

    let episode_steps = env.episode_steps_limit().min(reference.frames() - 1);
    let raw_secs = raw_physics(robot, &reference, &config, envs, control_steps, episode_steps)?;
    let env_steps_per_sec = (envs * control_steps) as f64 / env_secs;
    let raw_physics_steps_per_sec = (envs * control_steps * decimation) as f64 / raw_secs;
    Ok(EnvBenchReport {
        envs,
        threads: rayon::current_num_threads(),
        decimation,
        control_steps,
        env_steps_per_sec,
        raw_physics_steps_per_sec,
        ratio: env_steps_per_sec / (raw_physics_steps_per_sec / decimation as f64),
        physics_share: physics / total,
        observation_share: observation / total,
        reward_share: reward / total,
        reset_share: reset / total,
        mean_episode_steps,
        divergences: env.divergences(),
    })
}

/// Seconds for `envs × control_steps × decimation` plain `mj_step` calls, in lockstep per control
/// step as a vectorized environment must run, restarting each instance from the reference's first
/// frame every `episode_steps` control steps.
fn raw_physics(
    robot: &Robot,
    reference: &TrackingReference,
    config: &EnvConfig,
    envs: usize,
    control_steps: usize,
    episode_steps: usize,
) -> Result<f64, TrackError> {
    let base = robot.compile_physics_model()?;
    let models = randomize::instance_models(robot, &base, config, envs)?;
    let mut qpos0 = vec![0.0; robot.nq()];
    robot.write_qpos(&mut qpos0, &reference.root_pos(0), &reference.root_quat(0), reference.joint_pos(0));
    let ctrl0 = robot.default_joint_pos();
    let restart = |data: &mut MjData<Arc<MjModel>>| {
        data.reset();
        data.qpos_mut().copy_from_slice(&qpos0);
        data.ctrl_mut().copy_from_slice(&ctrl0);
        data.forward();
    };
    let mut datas: Vec<MjData<Arc<MjModel>>> = models.into_iter().map(MjData::new).collect();
    datas.iter_mut().for_each(restart);
    let period = episode_steps.max(1);
    let started = Instant::now();
    for k in 1..=control_steps {
        datas.par_iter_mut().for_each(|data| {
            for _ in 0..config.decimation {
                data.step();
            }
            if k % period == 0 {
                restart(data);
            }
        });
    }
    Ok(started.elapsed().as_secs_f64())
}
