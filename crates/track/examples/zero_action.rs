//! How long the G1 stays up on a reference motion with zero actions, from the environment's own
//! random starts, for each action base (BeyondMimic's environment otherwise): what an untrained
//! policy starts from.
//!
//! `cargo run --release -p understudy-track --example zero_action -- MOTION.npz [--envs 128]
//! [--steps 300] [--clean]` (`--clean`: no start noise, randomization or observation noise).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use understudy_formats::mjlab_npz::{ExpectedOrder, read_mjlab_npz};
use understudy_motion::Fps;
use understudy_robot::Robot;
use understudy_track::{ActionBase, EnvConfig, TaskSpec, TrackingEnv, TrackingReference};

/// The early window of each episode whose body error is reported.
const EARLY_STEPS: usize = 20;

struct Options {
    motion: PathBuf,
    envs: usize,
    steps: usize,
    clean: bool,
}

fn parse() -> Result<Options, String> {
    let mut args = std::env::args().skip(1);
    let mut options = Options { motion: PathBuf::new(), envs: 128, steps: 300, clean: false };
    let number = |flag: &str, value: Option<String>| -> Result<usize, String> {
        value.and_then(|v| v.parse().ok()).ok_or_else(|| format!("{flag} takes a whole number"))
    };
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--envs" => options.envs = number("--envs", args.next())?,
            "--steps" => options.steps = number("--steps", args.next())?,
            "--clean" => options.clean = true,
            _ if options.motion.as_os_str().is_empty() => options.motion = PathBuf::from(arg),
            _ => return Err(format!("unexpected argument `{arg}`")),
        }
    }
    if options.motion.as_os_str().is_empty() {
        return Err("usage: zero_action MOTION.npz [--envs 128] [--steps 300] [--clean]".into());
    }
    Ok(options)
}

fn run(options: &Options) -> Result<(), String> {
    let robot = Robot::from_name("g1").map_err(|e| e.to_string())?;
    let order = ExpectedOrder { joints: robot.joint_names(), bodies: robot.body_names() };
    let motion = read_mjlab_npz(&options.motion, order).map_err(|e| e.to_string())?.motion;
    // The environment's control rate, as its task derives it from the robot's timestep.
    let control_dt = TaskSpec::new(&robot, &EnvConfig::beyond_mimic()).map_err(|e| e.to_string())?.control_dt;
    let control_fps = Fps::new(1.0 / control_dt).map_err(|e| e.to_string())?;
    let reference = Arc::new(TrackingReference::new(&robot, &motion, &[], control_fps).map_err(|e| e.to_string())?);
    for base in [ActionBase::Default, ActionBase::Reference, ActionBase::Feedforward, ActionBase::InverseDynamics] {
        let mut config = EnvConfig { action_base: base, ..EnvConfig::beyond_mimic() };
        if options.clean {
            config = config.without_noise();
        }
        let started = std::time::Instant::now();
        let mut env = TrackingEnv::new(&robot, reference.clone(), config, options.envs).map_err(|e| e.to_string())?;
        let setup_secs = started.elapsed().as_secs_f64();
        let zeros = vec![0.0f32; options.envs * env.action_dim()];
        let mut lengths = Vec::new();
        let mut ends: BTreeMap<String, usize> = BTreeMap::new();
        // Body-position error over each episode's first half second, where every base is still up.
        let (mut age, mut early_error, mut early_steps) = (vec![0usize; options.envs], 0.0f64, 0usize);
        let metrics = understudy_track::METRICS.len();
        for _ in 0..options.steps {
            env.step(&zeros);
            for (i, row) in env.metrics().chunks_exact(metrics).enumerate() {
                age[i] = if env.dones()[i].is_done() { 0 } else { age[i] + 1 };
                if (1..=EARLY_STEPS).contains(&age[i]) {
                    early_error += f64::from(row[0]);
                    early_steps += 1;
                }
            }
            for episode in env.take_finished_episodes() {
                lengths.push(episode.length);
                *ends.entry(format!("{:?}", episode.end)).or_default() += 1;
            }
        }
        lengths.sort_unstable();
        let quantile = |q: f64| lengths.get((q * lengths.len() as f64) as usize).copied().unwrap_or(0);
        let mean = lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64;
        println!(
            "action base {base:?}: {} episodes, {mean:.1} steps on average (median {}, 90th percentile {}); \
             body error over steps 1–{EARLY_STEPS} {:.3} m; environment made in {setup_secs:.2} s; ends {ends:?}",
            lengths.len(),
            quantile(0.5),
            quantile(0.9),
            early_error / early_steps.max(1) as f64
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    match parse().and_then(|options| run(&options)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
