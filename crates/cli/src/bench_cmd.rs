//! `understudy bench env`: the tracking environment's throughput against raw MuJoCo stepping.

use std::path::PathBuf;
use std::sync::Arc;

use understudy_motion::Fps;
use understudy_robot::Robot;
use understudy_track::{EnvConfig, TrackingReference, bench};

use crate::failure::{Failure, Outcome};

pub struct EnvArgs {
    pub robot: String,
    pub envs: usize,
    pub steps: usize,
    pub threads: Option<usize>,
    pub config: Option<PathBuf>,
    pub json: bool,
}

pub fn env(args: &EnvArgs) -> Outcome {
    if args.envs == 0 || args.steps == 0 {
        return Err(Failure::new("--envs and --steps must be at least 1", "e.g. `understudy bench env --envs 64`"));
    }
    let config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                Failure::new(format!("cannot read {}: {e}", path.display()), "pass an environment config TOML file")
            })?;
            EnvConfig::from_toml(&text, &path.display().to_string())?
        }
        None => EnvConfig::default(),
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = args.threads {
        pool = pool.num_threads(threads);
    }
    let pool =
        pool.build().map_err(|e| Failure::new(format!("cannot start worker threads: {e}"), "try fewer --threads"))?;
    let robot = Robot::from_name(&args.robot)?;
    let control_fps = Fps::new(1.0 / (robot.config().sim.timestep_secs * config.decimation as f64))
        .map_err(|e| Failure::new(e.to_string(), "check timestep and decimation"))?;
    let reference = Arc::new(TrackingReference::standing(&robot, 10.0, control_fps)?);
    let report = pool.install(|| bench::run(&robot, reference, config, args.envs, args.steps))?;
    if args.json {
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
