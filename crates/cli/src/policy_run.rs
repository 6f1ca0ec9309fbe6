//! A training run's folder, and the tracking environment as the learner sees it.
//!
//! ```text
//! RUN_DIR/run.json            motion (path and SHA-256), robot, instances, the checkpoint it
//!                             branched from (`train --init-from`)
//! RUN_DIR/env.toml            the environment config the policy was trained in
//! RUN_DIR/ppo.toml            the PPO config
//! RUN_DIR/checkpoints/iter_N/ policy.safetensors + trainer.json (the newest two are kept)
//! RUN_DIR/training.csv        one row per iteration
//! RUN_DIR/training.png        its curves (reward, episode length, tracking errors)
//! RUN_DIR/training.rrd        the same curves as a rerun recording (the `view` feature)
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use understudy_formats::any::AnyMotion;
use understudy_learn::{Episode, PpoConfig, StepEnd, TchActorCritic, Trainer, VecEnv};
use understudy_motion::{Fps, RobotMotion};
use understudy_report::{CurvePoint, TrainingReport};
use understudy_robot::Robot;
use understudy_track::{Done, EnvConfig, METRICS, ReferenceClip, TrackingEnv, TrackingReference};

use crate::failure::Failure;
use crate::{BvhUnits, ReadArgs, input};

pub const RUN_FILE: &str = "run.json";
pub const ENV_FILE: &str = "env.toml";
pub const PPO_FILE: &str = "ppo.toml";
pub const CHECKPOINTS: &str = "checkpoints";
pub const CURVES_FILE: &str = "training.csv";
pub const CURVES_FIGURE: &str = "training.png";
#[cfg_attr(not(feature = "view"), allow(dead_code))]
pub const CURVES_RECORDING: &str = "training.rrd";

/// What a run was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    pub motion: PathBuf,
    pub motion_sha256: String,
    pub robot: String,
    /// Frame rate assumed for motion files that store none (CSV).
    pub input_fps: f64,
    pub envs: usize,
    /// The checkpoint this run branched from (`train --init-from`), if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<InitFrom>,
}

/// Where a branched run started: another run's checkpoint, its iteration and samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitFrom {
    pub checkpoint: PathBuf,
    pub iteration: u64,
    pub samples: u64,
}

/// A run folder, read back.
pub struct Run {
    pub dir: PathBuf,
    pub spec: RunSpec,
    pub env_config: EnvConfig,
    pub ppo: PpoConfig,
    /// The checkpoint named in place of the run (`RUN/checkpoints/iter_N`), if one was.
    pub pinned: Option<(u64, PathBuf)>,
}

/// Sizes the physics pool and the network backend for this process (`--threads`): `threads`, or
/// one per core. The pool is built once; a later call keeps the first size for the physics.
pub fn use_threads(threads: Option<usize>) -> Result<usize, Failure> {
    if threads == Some(0) {
        return Err(Failure::new("--threads must be at least 1", "e.g. `--threads 1` beside another run"));
    }
    let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().ok();
    understudy_learn::set_backend_threads(threads);
    Ok(threads)
}

fn io_failure(path: &Path, e: impl std::fmt::Display, hint: &str) -> Failure {
    Failure::new(format!("{}: {e}", path.display()), hint)
}

/// The hex SHA-256 of a file, read in blocks (videos can be larger than memory likes).
pub fn sha256_file(path: &Path) -> Result<String, Failure> {
    let mut hasher = Sha256::new();
    std::fs::File::open(path)
        .and_then(|mut file| std::io::copy(&mut file, &mut hasher))
        .map_err(|e| io_failure(path, e, "check that the file exists and is readable"))?;
    Ok(format!("{:x}", hasher.finalize()))
}

/// Writes through a temporary file and a rename.
pub fn write_text(path: &Path, text: &str) -> Result<(), Failure> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| io_failure(path, e, "check the run folder is writable"))
}

/// `path` as a checkpoint folder of a run (`RUN/checkpoints/iter_N` holding `trainer.json`): the
/// run folder and the checkpoint's iteration.
pub fn checkpoint_of_run(path: &Path) -> Option<(PathBuf, u64)> {
    if !path.join("trainer.json").is_file() {
        return None;
    }
    let iteration = checkpoint_iteration(path)?;
    let parent = path.parent()?;
    (parent.file_name()? == CHECKPOINTS).then(|| (parent.parent().unwrap_or(Path::new(".")).to_owned(), iteration))
}

impl Run {
    /// A run folder, or one of its checkpoint folders (`RUN/checkpoints/iter_N`): the run with that
    /// checkpoint pinned in place of the newest.
    pub fn open(path: &Path) -> Result<Self, Failure> {
        let named = named_checkpoint(path)?;
        let path = named.as_deref().unwrap_or(path);
        if !path.exists() {
            return Err(Failure::new(
                format!("{}: no such run folder or file", path.display()),
                "check the path: give the folder `understudy train MOTION -o RUN_DIR` wrote, one of its \
                 checkpoints/iter_N folders, or (for eval) a policy.onnx from `understudy export` with its MOTION",
            ));
        }
        let (dir, pinned) = match checkpoint_of_run(path) {
            Some((run, iteration)) if !path.join(RUN_FILE).is_file() => {
                (run.clone(), Some((iteration, path.to_owned())))
            }
            _ => (path.to_owned(), None),
        };
        let dir = dir.as_path();
        let hint = "a run folder is what `understudy train MOTION -o RUN_DIR` writes (or one of its checkpoints/iter_N folders)";
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|e| io_failure(&path, e, hint))
        };
        let spec: RunSpec = serde_json::from_str(&read(RUN_FILE)?)
            .map_err(|e| io_failure(&dir.join(RUN_FILE), e, "the file is damaged; train again into a new folder"))?;
        let env_config = EnvConfig::from_toml(&read(ENV_FILE)?, &dir.join(ENV_FILE).display().to_string())?;
        let ppo = PpoConfig::from_toml(&read(PPO_FILE)?, &dir.join(PPO_FILE).display().to_string())?;
        Ok(Self { dir: dir.to_owned(), spec, env_config, ppo, pinned })
    }

    pub fn read_args(&self) -> ReadArgs {
        ReadArgs {
            robot: self.spec.robot.clone(),
            input_fps: self.spec.input_fps,
            bvh_units: BvhUnits::Auto,
            body_model: None,
        }
    }

    /// The pinned checkpoint folder, else the newest complete one, and its iteration.
    pub fn checkpoint(&self) -> Option<(u64, PathBuf)> {
        self.pinned.clone().or_else(|| latest_checkpoint(&self.dir))
    }

    /// The trained policy of [`Run::checkpoint`], for `env`'s task (a checkpoint of another
    /// observation set or network size is refused by [`Trainer::resume`]).
    pub fn load_policy(&self, env: &TrackingTask) -> Result<(Trainer<TchActorCritic>, u64), Failure> {
        let (iteration, checkpoint) = self.checkpoint().ok_or_else(|| {
            Failure::new(
                format!("{} holds no checkpoint yet", self.dir.display()),
                "train first (`understudy train MOTION -o RUN_DIR`); one is written every --checkpoint-every iterations",
            )
        })?;
        let mut trainer = new_trainer(env, self.ppo.clone());
        trainer.resume(&checkpoint)?;
        Ok((trainer, iteration))
    }
}

/// The training curves of a run folder's `training.csv`.
pub fn read_training(run_dir: &Path, envs: usize) -> Result<TrainingReport, Failure> {
    let path = run_dir.join(CURVES_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| io_failure(&path, e, "the run has not finished an iteration yet; train first"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name);
    let (iteration, samples, reward, length, body, joint) = (
        column("iteration"),
        column("samples"),
        column("mean_step_reward"),
        column("episode_length"),
        column("body_pos_error_m"),
        column("joint_pos_error_rad"),
    );
    let mut report = TrainingReport { envs, ..TrainingReport::default() };
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let get = |c: Option<usize>| c.and_then(|c| cells.get(c)).and_then(|v| v.parse::<f64>().ok());
        let Some(i) = get(iteration) else { continue };
        report.iterations = i as u64;
        report.samples = get(samples).unwrap_or(0.0) as u64;
        report.curve.push(CurvePoint {
            iteration: i as u64,
            mean_step_reward: get(reward).unwrap_or(f64::NAN),
            episode_length: get(length),
            body_pos_error_m: get(body),
            joint_pos_error_rad: get(joint),
        });
    }
    Ok(report)
}

/// Draws `training.csv` as `training.png` and, with the `view` feature, `training.rrd`.
pub fn write_training_figures(run_dir: &Path) -> Result<(), Failure> {
    let curve = read_training(run_dir, 0)?.curve;
    crate::eval_figures::write_png(&run_dir.join(CURVES_FIGURE), understudy_report::training_panels(&curve))?;
    #[cfg(feature = "view")]
    {
        let mut recording = understudy_view::Recording::create(&run_dir.join(CURVES_RECORDING), "understudy train")?;
        for series in &understudy_report::TRAINING_SERIES {
            let points = curve.iter().filter_map(|p| Some((p.iteration as i64, (series.value)(p)?)));
            recording.curve(series.name, "iteration", points)?;
        }
        recording.finish()?;
    }
    Ok(())
}

/// A TOML config file parsed by `parse`, or `T`'s default when no file is given.
fn config_file<T: Default>(
    path: Option<&Path>,
    parse: impl Fn(&str, &str) -> Result<T, Failure>,
) -> Result<T, Failure> {
    let Some(path) = path else { return Ok(T::default()) };
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::new(format!("cannot read {}: {e}", path.display()), "pass a TOML config file"))?;
    parse(&text, &path.display().to_string())
}

/// `--env-config` / `--config`: the environment config, or the default task.
pub fn env_config_file(path: Option<&Path>) -> Result<EnvConfig, Failure> {
    config_file(path, |text, origin| Ok(EnvConfig::from_toml(text, origin)?))
}

/// `--ppo-config`: the PPO config, or BeyondMimic's defaults.
pub fn ppo_config_file(path: Option<&Path>) -> Result<PpoConfig, Failure> {
    config_file(path, |text, origin| Ok(PpoConfig::from_toml(text, origin)?))
}

/// `RUN/checkpoints/iter_N` written without the folder's zero padding (`iter_1400` for
/// `iter_001400`): the folder it names. A name of that form that names no kept checkpoint is an
/// error listing the ones kept; any other path is left to [`Run::open`] (`None`).
fn named_checkpoint(path: &Path) -> Result<Option<PathBuf>, Failure> {
    let iteration = checkpoint_iteration(path);
    let (Some(iteration), Some(parent)) = (iteration, path.parent()) else { return Ok(None) };
    if path.exists() || parent.file_name().is_none_or(|n| n != CHECKPOINTS) {
        return Ok(None);
    }
    let run = parent.parent().unwrap_or(Path::new("."));
    let padded = checkpoint_dir(run, iteration);
    if padded.join("trainer.json").is_file() {
        return Ok(Some(padded));
    }
    let kept: Vec<String> = checkpoints(run).iter().map(|(n, _)| n.to_string()).collect();
    let hint = if kept.is_empty() {
        format!("{} keeps no checkpoint yet", run.display())
    } else {
        format!("the run keeps iterations {} (`train --keep-every K` keeps more)", kept.join(", "))
    };
    Err(Failure::new(format!("{}: no checkpoint of iteration {iteration}", path.display()), hint))
}

/// The iteration a checkpoint folder's name `iter_N` gives (padded or not).
fn checkpoint_iteration(path: &Path) -> Option<u64> {
    path.file_name()?.to_str()?.strip_prefix("iter_")?.parse().ok()
}

pub fn checkpoint_dir(run: &Path, iteration: u64) -> PathBuf {
    run.join(CHECKPOINTS).join(format!("iter_{iteration:06}"))
}

pub fn checkpoints(run: &Path) -> Vec<(u64, PathBuf)> {
    let mut found: Vec<(u64, PathBuf)> = std::fs::read_dir(run.join(CHECKPOINTS))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|entry| {
            let iteration = checkpoint_iteration(&entry.path())?;
            entry.path().join("trainer.json").is_file().then(|| (iteration, entry.path()))
        })
        .collect();
    found.sort();
    found
}

pub fn latest_checkpoint(run: &Path) -> Option<(u64, PathBuf)> {
    checkpoints(run).pop()
}

pub fn control_fps(robot: &Robot, config: &EnvConfig) -> Result<Fps, Failure> {
    Fps::new(1.0 / (robot.config().sim.timestep_secs * config.decimation.max(1) as f64))
        .map_err(|e| Failure::new(e.to_string(), "check the robot's timestep and the env's decimation"))
}

/// A robot motion file and the clip boundaries of its `.segments.json` sidecar, when it has one.
pub fn load_motion(path: &Path, args: &ReadArgs) -> Result<(Robot, RobotMotion, Vec<ReferenceClip>), Failure> {
    let input = input::read(path, args)?;
    let (AnyMotion::Robot(motion), Some(robot)) = (input.loaded.motion, input.robot) else {
        return Err(Failure::new(
            format!("{} holds human motion; training tracks a robot motion", path.display()),
            format!("retarget it first: `understudy retarget {} -o robot.npz`", path.display()),
        ));
    };
    let clips = read_segments(path, motion.fps())?;
    Ok((robot, motion, clips))
}

/// `MOTION.segments.json` (written by `understudy stitch`) as reference clips at the motion's rate.
fn read_segments(motion: &Path, fps: Fps) -> Result<Vec<ReferenceClip>, Failure> {
    let path = motion.with_extension("segments.json");
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(Vec::new()) };
    let hint = "the sidecar is written by `understudy stitch`; delete it to train on the motion as one clip";
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| io_failure(&path, e, hint))?;
    let scale = value.get("fps").and_then(serde_json::Value::as_f64).map_or(1.0, |f| fps.get() / f);
    let segments = value
        .get("segments")
        .and_then(serde_json::Value::as_array)
        .ok_or_else(|| Failure::new(format!("{}: no `segments` array", path.display()), hint))?;
    segments
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let frame =
                |key: &str| s.get(key).and_then(serde_json::Value::as_u64).map(|f| (f as f64 * scale).round() as usize);
            match (s.get("name").and_then(serde_json::Value::as_str), frame("start_frame"), frame("end_frame")) {
                (Some(name), Some(start), Some(end)) => Ok(ReferenceClip { name: name.to_owned(), start, end }),
                _ => Err(Failure::new(
                    format!("{}: segment {k} lacks name, start_frame or end_frame", path.display()),
                    hint,
                )),
            }
        })
        .collect()
}

pub fn tracking_env(
    robot: &Robot,
    reference: Arc<TrackingReference>,
    config: EnvConfig,
    envs: usize,
) -> Result<TrackingTask, Failure> {
    let env = TrackingEnv::new(robot, reference, config, envs)?;
    let n = env.num_envs();
    Ok(TrackingTask { env, ends: vec![StepEnd::Running; n] })
}

pub fn new_trainer(env: &TrackingTask, config: PpoConfig) -> Trainer<TchActorCritic> {
    let backend = TchActorCritic::new(env.actor_dim(), env.critic_dim(), env.action_dim(), &config);
    Trainer::new(config, backend)
}

/// [`TrackingEnv`] behind the learner's [`VecEnv`]: a failure (including a diverged simulation)
/// terminates, the time limit and the end of the reference truncate.
pub struct TrackingTask {
    pub env: TrackingEnv,
    ends: Vec<StepEnd>,
}

impl VecEnv for TrackingTask {
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    fn actor_dim(&self) -> usize {
        self.env.actor_dim()
    }

    fn critic_dim(&self) -> usize {
        self.env.critic_dim()
    }

    fn action_dim(&self) -> usize {
        self.env.action_dim()
    }

    fn actor_obs(&self) -> &[f32] {
        self.env.actor_obs()
    }

    fn critic_obs(&self) -> &[f32] {
        self.env.critic_obs()
    }

    fn terminal_critic_obs(&self) -> &[f32] {
        self.env.terminal_critic_obs()
    }

    fn step(&mut self, actions: &[f32]) {
        self.env.step(actions);
        for (end, done) in self.ends.iter_mut().zip(self.env.dones()) {
            *end = match done {
                Done::Running => StepEnd::Running,
                Done::Terminated(_) => StepEnd::Terminated,
                Done::Truncated(_) => StepEnd::Truncated,
            };
        }
    }

    fn rewards(&self) -> &[f32] {
        self.env.rewards()
    }

    fn end(&self, env: usize) -> StepEnd {
        self.ends[env]
    }

    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|m| (*m).to_owned()).collect()
    }

    fn metrics(&self) -> &[f32] {
        self.env.metrics()
    }

    fn take_finished_episodes(&mut self) -> Vec<Episode> {
        self.env
            .take_finished_episodes()
            .into_iter()
            .map(|e| Episode {
                length: e.length,
                total_reward: e.total_reward,
                terminated: matches!(e.end, Done::Terminated(_)),
            })
            .collect()
    }
}
