//! `understudy bench env|learn|update`: the tracking environment against raw MuJoCo stepping, the
//! whole learning loop against the environment alone, and the networks' update on nn.md's workload.

use std::sync::Arc;
use std::time::{Duration, Instant};

use understudy_learn::VecEnv;
use understudy_motion::Fps;
use understudy_robot::Robot;
use understudy_track::{TrackingReference, bench};

use crate::BenchScene;
use crate::failure::{Failure, Outcome};

pub fn env(scene: &BenchScene, steps: usize) -> Outcome {
    if scene.envs == 0 || steps == 0 {
        return Err(Failure::new("--envs and --steps must be at least 1", "e.g. `understudy bench env --envs 64`"));
    }
    let config = crate::policy_run::env_config_file(scene.config.as_deref())?;
    let pool = thread_pool(scene.threads)?;
    let robot = Robot::from_name(&scene.robot)?;
    let control_fps = Fps::new(1.0 / (robot.config().sim.timestep_secs * config.decimation as f64))
        .map_err(|e| Failure::new(e.to_string(), "check timestep and decimation"))?;
    let reference = Arc::new(TrackingReference::standing(&robot, 10.0, control_fps)?);
    let report = pool.install(|| bench::run(&robot, reference, config, scene.envs, steps))?;
    if scene.json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
        return Ok(());
    }
    println!(
        "tracking env, {} instances on {} threads, {} control steps (decimation {})",
        report.envs, report.threads, report.control_steps, report.decimation
    );
    println!("  env steps/s            {:>12.0}", report.env_steps_per_sec);
    println!("  raw mj_step steps/s    {:>12.0}", report.raw_physics_steps_per_sec);
    println!("  raw ÷ decimation       {:>12.0}", report.raw_physics_steps_per_sec / report.decimation as f64);
    println!("  ratio                  {:>12.3}  (1.0 = the physics floor)", report.ratio);
    println!(
        "  CPU time: physics {:.1} %, observations {:.1} %, reward {:.1} %, resets {:.1} %",
        100.0 * report.physics_share,
        100.0 * report.observation_share,
        100.0 * report.reward_share,
        100.0 * report.reset_share
    );
    println!("  mean episode {:.0} steps, {} diverged", report.mean_episode_steps, report.divergences);
    Ok(())
}

/// What `understudy bench learn` measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LearnReport {
    pub envs: usize,
    pub threads: usize,
    pub iterations: usize,
    pub steps_per_iteration: usize,
    /// Environment steps per second of the whole loop: rollouts (physics and batched policy
    /// inference) and PPO updates.
    pub learning_steps_per_sec: f64,
    /// The same environment stepped with zero actions, nothing else.
    pub env_steps_per_sec: f64,
    pub ratio: f64,
    /// Shares of the loop's wall time.
    pub env_share: f64,
    pub policy_share: f64,
    pub update_share: f64,
    /// Shares of the update's network time.
    pub update_forward_share: f64,
    pub update_backward_share: f64,
    pub update_optimizer_share: f64,
    pub update_secs_per_iteration: f64,
}

fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = threads {
        pool = pool.num_threads(threads);
    }
    pool.build().map_err(|e| Failure::new(format!("cannot start worker threads: {e}"), "try fewer --threads"))
}

pub fn learn(scene: &BenchScene, iterations: usize) -> Outcome {
    if scene.envs == 0 || iterations == 0 {
        return Err(Failure::new(
            "--envs and --iterations must be at least 1",
            "e.g. `understudy bench learn --envs 64`",
        ));
    }
    let config = crate::policy_run::env_config_file(scene.config.as_deref())?;
    let pool = thread_pool(scene.threads)?;
    let threads = pool.current_num_threads();
    understudy_learn::set_backend_threads(threads);
    let robot = Robot::from_name(&scene.robot)?;
    let reference =
        Arc::new(TrackingReference::standing(&robot, 10.0, crate::policy_run::control_fps(&robot, &config)?)?);
    let report = pool.install(|| -> Result<LearnReport, Failure> {
        let mut env = crate::policy_run::tracking_env(&robot, reference.clone(), config.clone(), scene.envs)?;
        let mut trainer = crate::policy_run::new_trainer(&env, understudy_learn::PpoConfig::default());
        trainer.iterate(&mut env);
        let (mut env_time, mut policy_time, mut update_time) = (Duration::ZERO, Duration::ZERO, Duration::ZERO);
        let mut split = understudy_learn::UpdateTimes::default();
        for _ in 0..iterations {
            let stats = trainer.iterate(&mut env);
            env_time += stats.env_time;
            policy_time += stats.policy_time;
            update_time += stats.update_time;
            split += stats.update_split;
        }
        let steps_per_iteration = scene.envs * trainer.config().steps_per_env;
        let total_steps = steps_per_iteration * iterations;
        let mut bare = crate::policy_run::tracking_env(&robot, reference.clone(), config.clone(), scene.envs)?;
        let zeros = vec![0.0f32; scene.envs * bare.action_dim()];
        let tick = Instant::now();
        for _ in 0..total_steps / scene.envs {
            bare.step(&zeros);
        }
        let env_only = tick.elapsed().as_secs_f64();
        let loop_secs = (env_time + policy_time + update_time).as_secs_f64();
        let network = split.total().as_secs_f64().max(1e-12);
        let learning = total_steps as f64 / loop_secs;
        let env_rate = total_steps as f64 / env_only;
        Ok(LearnReport {
            envs: scene.envs,
            threads,
            iterations,
            steps_per_iteration,
            learning_steps_per_sec: learning,
            env_steps_per_sec: env_rate,
            ratio: learning / env_rate,
            env_share: env_time.as_secs_f64() / loop_secs,
            policy_share: policy_time.as_secs_f64() / loop_secs,
            update_share: update_time.as_secs_f64() / loop_secs,
            update_forward_share: split.forward.as_secs_f64() / network,
            update_backward_share: split.backward.as_secs_f64() / network,
            update_optimizer_share: split.optimizer.as_secs_f64() / network,
            update_secs_per_iteration: update_time.as_secs_f64() / iterations as f64,
        })
    })?;
    if scene.json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
        return Ok(());
    }
    println!(
        "PPO on the tracking env, {} instances × {} steps per iteration, {} threads, {} iterations",
        report.envs,
        report.steps_per_iteration / report.envs,
        report.threads,
        report.iterations
    );
    println!("  learning steps/s       {:>10.0}  (rollouts + updates)", report.learning_steps_per_sec);
    println!("  env-only steps/s       {:>10.0}", report.env_steps_per_sec);
    println!("  ratio                  {:>10.3}", report.ratio);
    println!(
        "  loop time: env {:.1} %, policy inference {:.1} %, update {:.1} % ({:.2} s per iteration)",
        100.0 * report.env_share,
        100.0 * report.policy_share,
        100.0 * report.update_share,
        report.update_secs_per_iteration
    );
    println!(
        "  update network time: forward {:.1} %, backward {:.1} %, optimizer {:.1} %",
        100.0 * report.update_forward_share,
        100.0 * report.update_backward_share,
        100.0 * report.update_optimizer_share
    );
    Ok(())
}

pub struct UpdateArgs {
    pub workload: understudy_learn::bench::UpdateWorkload,
    pub threads: Option<usize>,
    pub json: bool,
}

pub fn update(args: &UpdateArgs) -> Outcome {
    let w = args.workload;
    if w.batch == 0 || w.reps == 0 || w.actor_obs == 0 || w.critic_obs == 0 || w.actions == 0 {
        return Err(Failure::new("sizes and --reps must be at least 1", "the defaults are nn.md's workload"));
    }
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let report = understudy_learn::bench::update(w, &understudy_learn::PpoConfig::default(), threads);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
        return Ok(());
    }
    println!(
        "PPO networks (libtorch): actor {} → [512, 256, 128] → {}, critic {} → [512, 256, 128] → 1, {} threads",
        w.actor_obs, w.actions, w.critic_obs, threads
    );
    println!(
        "  train step, {} rows     {:>8.1} ms  (forward {:.1}, backward {:.1}, optimizer {:.1})",
        w.batch, report.train_step_ms, report.forward_ms, report.backward_ms, report.optimizer_ms
    );
    println!("  actor inference, {} rows {:>6.1} ms", w.infer_rows, report.infer_ms);
    println!("  one PPO update (5 × 4 steps) {:>5.1} s", report.ppo_update_secs);
    Ok(())
}
