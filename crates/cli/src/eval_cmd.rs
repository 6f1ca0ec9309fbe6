//! `understudy eval RUN_DIR [MOTION]` (or `eval policy.onnx MOTION`, the exported policy through
//! ONNX Runtime with its actions fed back as a deployer does): how well the trained policy
//! tracks. Every instance starts at the reference's first frame and runs the deterministic policy
//! to the end of the reference or to a failure; with the run's start noise and domain randomization each is a different trial
//! (`--clean` turns both off), observation noise and pushes are off. Errors are world-frame
//! distances to the reference, averaged over bodies and steps.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;
use understudy_learn::{TchActorCritic, Trainer, TrainerState, VecEnv};
use understudy_motion::{Quat, RobotMotion, Vec3};
use understudy_track::{
    ActionBase, Bodies, Done, EnvConfig, Failure as TrackFailure, Payload, TrackingReference, Truncation, reanchor,
};

use crate::failure::{Failure, Outcome};
use crate::onnx_policy::{ENV_CONFIG_KEY, OnnxPolicy, is_onnx_file};
use crate::policy_run::{
    Run, TrackingTask, checkpoint_dir, checkpoints, control_fps, load_motion, sha256_file, tracking_env,
};

pub struct EvalArgs<'a> {
    pub run: &'a Path,
    pub motion: Option<&'a Path>,
    pub episodes: usize,
    pub payload_kg: Option<f64>,
    pub payload_body: &'a str,
    pub clean: bool,
    /// Draw the trials' start noise and randomization from this seed instead of the run's
    /// (`env.toml`'s `seed`): another set of trials, e.g. to report a checkpoint chosen on the first.
    pub seed: Option<u64>,
    pub json: bool,
    /// Record one joint of the first episode (the one the reference moves most) for a figure.
    pub trace: bool,
    /// For a stitched sequence, also evaluate each segment from its own first frame.
    pub segments: bool,
    /// Write the first episode as executed here, in the format its extension names (for
    /// `understudy view`).
    pub rollout: Option<&'a Path>,
    /// Write the evaluation's figures (PNG) into this folder.
    pub plots: Option<&'a Path>,
    /// Write a rerun recording of the reference and the first episode here (the `view` feature).
    pub recording: Option<&'a Path>,
    /// Evaluate every checkpoint the run folder kept instead of its newest ([`sweep`]).
    pub checkpoints: bool,
}

/// Mean absolute errors over the steps before an episode ended.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Errors {
    pub body_pos_m: f64,
    pub upper_body_pos_m: f64,
    pub lower_body_pos_m: f64,
    pub joint_pos_rad: f64,
    pub end_effector_pos_m: f64,
    /// The body errors against the reference moved onto the robot as BeyondMimic's reward and
    /// metrics compare them: anchors coinciding horizontally, headings aligned, heights kept. What
    /// is left is the pose's error, not the drift over the floor.
    pub anchored_body_pos_m: f64,
    pub anchored_upper_body_pos_m: f64,
    pub anchored_lower_body_pos_m: f64,
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// It reached the reference's last frame.
    EndOfReference,
    /// It reached the last frame of the segment it was tried on.
    SegmentEnd,
    /// The episode's time limit ran out first.
    TimeLimit,
    AnchorHeight,
    AnchorTilt,
    EndEffectorHeight,
    Diverged,
}

impl Ending {
    /// `None` while the episode runs.
    fn of(done: Done) -> Option<Self> {
        Some(match done {
            Done::Running => return None,
            Done::Truncated(Truncation::EndOfReference) => Self::EndOfReference,
            Done::Truncated(Truncation::TimeLimit) => Self::TimeLimit,
            Done::Terminated(TrackFailure::AnchorHeight) => Self::AnchorHeight,
            Done::Terminated(TrackFailure::AnchorTilt) => Self::AnchorTilt,
            Done::Terminated(TrackFailure::EndEffectorHeight) => Self::EndEffectorHeight,
            Done::Terminated(TrackFailure::Diverged) => Self::Diverged,
        })
    }

    pub fn success(self) -> bool {
        matches!(self, Self::EndOfReference | Self::SegmentEnd | Self::TimeLimit)
    }

    pub fn describe(self) -> &'static str {
        match self {
            Self::EndOfReference => "reached the end",
            Self::SegmentEnd => "reached the segment's end",
            Self::TimeLimit => "ran out of episode time",
            Self::AnchorHeight => "anchor height off",
            Self::AnchorTilt => "anchor tilted",
            Self::EndEffectorHeight => "hand or foot height off",
            Self::Diverged => "simulation diverged",
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    pub success: bool,
    pub steps: usize,
    pub end: Ending,
    /// With [`Ending::EndEffectorHeight`]: which one ("left hand", …, "right foot").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_effector: Option<String>,
    pub errors: Errors,
    /// Each body's anchored error over the episode's steps, in the robot's body order.
    #[serde(skip)]
    pub anchored_per_body: Vec<f64>,
}

/// The task's end effectors' roles, in its order: hands, then feet.
const END_EFFECTOR_ROLES: [&str; 4] = ["left hand", "right hand", "left foot", "right foot"];

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub motion: String,
    pub iteration: u64,
    pub episodes: usize,
    pub reference_steps: usize,
    pub payload_kg: f64,
    /// The seed the trials' start noise and randomization were drawn from.
    pub seed: u64,
    pub success_rate: f64,
    pub errors: Errors,
    pub per_episode: Vec<EpisodeResult>,
    /// Each body's anchored error, averaged as [`Errors`] are, in the robot's body order: where
    /// the error sits (a stance wider than the reference's shows in the feet).
    pub anchored_per_body: Vec<BodyError>,
    /// The anchored errors frame by frame, over the trials still running at each.
    pub over_time: OverTime,
    /// For a stitched sequence: each segment (clip or transition) on its own, the trials starting
    /// at its first frame and succeeding when they reach its last.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_segment: Vec<SegmentResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace: Option<understudy_report::JointTrace>,
    #[serde(skip)]
    pub first: FirstEpisode,
}

/// One body's anchored position error.
#[derive(Debug, Clone, Serialize)]
pub struct BodyError {
    pub body: String,
    pub anchored_m: f64,
}

/// The anchored body errors at each reference frame from `start_frame`, averaged over the trials
/// still running there (every trial starts at `start_frame − 1`; the vectors end with the last
/// frame a trial reached).
#[derive(Debug, Clone, Default, Serialize)]
pub struct OverTime {
    /// Seconds per frame.
    pub dt: f64,
    pub start_frame: usize,
    pub trials: Vec<usize>,
    pub anchored_body_pos_m: Vec<f64>,
    pub anchored_upper_body_pos_m: Vec<f64>,
    pub anchored_lower_body_pos_m: Vec<f64>,
}

impl OverTime {
    fn new(dt: f64, start_frame: usize) -> Self {
        Self { dt, start_frame, ..Self::default() }
    }

    /// Adds one trial's anchored errors (all, upper, lower) at `frame`.
    fn add(&mut self, frame: usize, anchored: [f64; 3]) {
        let Some(k) = frame.checked_sub(self.start_frame) else { return };
        if k >= self.trials.len() {
            self.trials.resize(k + 1, 0);
            for v in [
                &mut self.anchored_body_pos_m,
                &mut self.anchored_upper_body_pos_m,
                &mut self.anchored_lower_body_pos_m,
            ] {
                v.resize(k + 1, 0.0);
            }
        }
        self.trials[k] += 1;
        self.anchored_body_pos_m[k] += anchored[0];
        self.anchored_upper_body_pos_m[k] += anchored[1];
        self.anchored_lower_body_pos_m[k] += anchored[2];
    }

    /// The anchored errors (all, upper, lower) over the steps `from_s ≤ t < to_s` into the trials,
    /// every step of every trial running then counting once (so not the per-trial means of
    /// [`Errors`]); `None` where no trial ran then. Call on a finished one.
    pub fn window(&self, from_s: f64, to_s: f64) -> Option<[f64; 3]> {
        let (mut sums, mut count) = ([0.0; 3], 0);
        for (k, &n) in self.trials.iter().enumerate() {
            // Index k is each trial's (k + 1)-th step, the one over [k·dt, (k + 1)·dt).
            let t = k as f64 * self.dt;
            if n == 0 || t < from_s || t >= to_s {
                continue;
            }
            let means =
                [self.anchored_body_pos_m[k], self.anchored_upper_body_pos_m[k], self.anchored_lower_body_pos_m[k]];
            for (sum, mean) in sums.iter_mut().zip(means) {
                *sum += mean * n as f64;
            }
            count += n;
        }
        (count > 0).then(|| sums.map(|sum| sum / count as f64))
    }

    /// The sums made means.
    fn finish(mut self) -> Self {
        for (k, &n) in self.trials.iter().enumerate() {
            let n = n.max(1) as f64;
            self.anchored_body_pos_m[k] /= n;
            self.anchored_upper_body_pos_m[k] /= n;
            self.anchored_lower_body_pos_m[k] /= n;
        }
        self
    }
}

/// One segment of a sequence, evaluated from its first frame to its last.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentResult {
    pub name: String,
    /// Control steps of the reference, `[start_frame, end_frame)`.
    pub start_frame: usize,
    pub end_frame: usize,
    pub success_rate: f64,
    pub errors: Errors,
    /// Standard deviation of the body-position error over the segment's trials.
    pub body_pos_std_m: f64,
    pub mean_steps: f64,
}

impl EvalReport {
    /// Mean and standard deviation over the episodes of one of their errors.
    pub fn mean_and_spread(&self, error: fn(&Errors) -> f64) -> (f64, f64) {
        mean_and_spread(&self.per_episode, error)
    }
}

fn mean_and_spread(episodes: &[EpisodeResult], error: fn(&Errors) -> f64) -> (f64, f64) {
    let n = episodes.len().max(1) as f64;
    let mean = episodes.iter().map(|e| error(&e.errors)).sum::<f64>() / n;
    let var = episodes.iter().map(|e| (error(&e.errors) - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The first episode as executed, step by step, beside the reference at the same steps.
#[derive(Debug, Clone, Default)]
pub struct FirstEpisode {
    /// Seconds per step.
    pub dt: f64,
    pub joint_names: Vec<String>,
    /// Indices into `joint_names` of the robot's `upper_body` and `lower_body` joint groups.
    pub upper_joints: Vec<usize>,
    pub lower_joints: Vec<usize>,
    /// Hands and feet, in the order of the heights below.
    pub end_effector_names: Vec<String>,
    pub root_pos: Vec<Vec3>,
    pub root_quat: Vec<Quat>,
    /// Steps × joints.
    pub joint_pos: Vec<f64>,
    pub reference_joint_pos: Vec<f64>,
    /// Steps × end effectors: world height (m).
    pub end_effector_z: Vec<f64>,
    pub reference_end_effector_z: Vec<f64>,
    /// Steps × joints: applied torque (N·m; one actuator per joint, in joint order).
    pub torques: Vec<f64>,
}

impl FirstEpisode {
    pub fn steps(&self) -> usize {
        self.root_pos.len()
    }

    /// Column `k` of a steps × `width` table.
    pub fn column(table: &[f64], width: usize, k: usize) -> impl Iterator<Item = f64> + '_ {
        table.chunks_exact(width.max(1)).map(move |row| row[k])
    }
}

#[derive(Default, Clone)]
struct Sums {
    all: f64,
    upper: f64,
    lower: f64,
    joints: f64,
    ee: f64,
    anchored: [f64; 3],
    anchored_per_body: Vec<f64>,
    steps: usize,
}

pub fn evaluate(args: &EvalArgs<'_>) -> Result<EvalReport, Failure> {
    if let Some(path) = args.recording {
        crate::view_cmd::require_feature(path)?;
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !folder.is_dir() {
            return Err(Failure::new(
                format!("cannot write {}: {} is not a folder", path.display(), folder.display()),
                "create the folder first, or write the recording elsewhere",
            ));
        }
    }
    let source = Source::open(args.run, args.motion)?;
    let setup = Setup::new(args, &source)?;
    evaluate_with(args, source, &setup)
}

/// What evaluating needs besides the policy: the robot, the motion and its tracking reference
/// (inverse-dynamics table included), and the environment's settings. The same for every
/// checkpoint of a run, so `--checkpoints` builds it once.
struct Setup {
    robot: understudy_robot::Robot,
    /// The motion as read, for the recording.
    #[cfg(feature = "view")]
    motion: RobotMotion,
    reference: Arc<TrackingReference>,
    config: EnvConfig,
    payload_kg: f64,
}

impl Setup {
    fn new(args: &EvalArgs<'_>, source: &Source) -> Result<Self, Failure> {
        if args.episodes == 0 {
            return Err(Failure::new("--episodes must be at least 1", "e.g. `--episodes 16`"));
        }
        if let Some(kg) = args.payload_kg.filter(|kg| !(0.0..=1000.0).contains(kg)) {
            return Err(Failure::new(
                format!("--payload-kg {kg} is not a mass"),
                "give kilograms, e.g. `--payload-kg 0.5`",
            ));
        }
        let (robot, motion, clips) = load_motion(&source.motion, &source.read_args)?;
        let mut config = source.env_config.clone();
        if args.clean {
            config = config.without_noise();
        }
        if let Some(seed) = args.seed {
            config.seed = seed;
        }
        config.noise.enabled = false;
        config.randomization.push = None;
        config.sampling.from_start = true;
        config.sampling.adaptive = false;
        let reference = Arc::new(TrackingReference::new(&robot, &motion, &clips, control_fps(&robot, &config)?)?);
        let steps = reference.frames() - 1;
        // No time limit inside the reference: trials end at its end, a segment's end, or a failure.
        config.episode_secs = (steps + 2) as f64 / reference.fps().get();
        let payload_kg = args.payload_kg.unwrap_or(0.0);
        if payload_kg > 0.0 {
            config.payload.push(Payload { body: args.payload_body.to_owned(), mass_kg: payload_kg });
        }
        Ok(Self {
            robot,
            #[cfg(feature = "view")]
            motion,
            reference,
            config,
            payload_kg,
        })
    }
}

/// [`evaluate`] on a prepared [`Setup`]: fresh environments (so every policy meets the same start
/// noise and randomization), the source's policy, the trials.
fn evaluate_with(args: &EvalArgs<'_>, source: Source, setup: &Setup) -> Result<EvalReport, Failure> {
    let Setup { robot, config, .. } = setup;
    let (reference, payload_kg) = (setup.reference.clone(), setup.payload_kg);
    let steps = reference.frames() - 1;
    let mut env = tracking_env(robot, reference.clone(), config.clone(), args.episodes)?;
    let motion_path = source.motion.clone();
    let (mut policy, iteration) = source.policy(&env)?;

    let scorer = Scorer::new(robot, env.env.spec());
    let mut first = FirstEpisode {
        dt: 1.0 / reference.fps().get(),
        joint_names: robot.joint_names().to_vec(),
        upper_joints: robot.joint_group("upper_body").unwrap_or_default(),
        lower_joints: robot.joint_group("lower_body").unwrap_or_default(),
        end_effector_names: END_EFFECTOR_ROLES
            .iter()
            .zip(&env.env.spec().end_effectors)
            .map(|(role, &b)| format!("{role} ({})", robot.body_names()[b]))
            .collect(),
        ..FirstEpisode::default()
    };
    let mut over_time = OverTime::new(first.dt, 1);
    let per_episode = scorer.trials(
        &mut env,
        &mut policy,
        &reference,
        0..reference.frames(),
        Some(&mut first),
        Some(&mut over_time),
    )?;
    // A sequence's segments, each from its own first frame (the trials above mostly end in the first).
    let per_segment: Vec<SegmentResult> = if args.segments && reference.clips().len() > 1 {
        reference
            .clips()
            .iter()
            .map(|clip| {
                let results = scorer.trials(&mut env, &mut policy, &reference, clip.start..clip.end, None, None)?;
                let n = results.len().max(1) as f64;
                Ok(SegmentResult {
                    name: clip.name.clone(),
                    start_frame: clip.start,
                    end_frame: clip.end,
                    success_rate: results.iter().filter(|e| e.success).count() as f64 / n,
                    errors: mean_errors(&results),
                    body_pos_std_m: mean_and_spread(&results, |e| e.body_pos_m).1,
                    mean_steps: mean_steps(&results),
                })
            })
            .collect::<Result<_, Failure>>()?
    } else {
        Vec::new()
    };
    // The first episode as a motion, once, where a file wants it.
    let rollout = if (args.rollout.is_some() || args.recording.is_some()) && first.steps() > 0 {
        let motion = RobotMotion::new(
            reference.fps(),
            robot.joint_names().clone(),
            first.root_pos.clone(),
            first.root_quat.clone(),
            first.joint_pos.clone(),
        )
        .map_err(|e| Failure::new(e.to_string(), "this is a bug in understudy's evaluation"))?;
        Some(motion)
    } else {
        None
    };
    if let (Some(path), Some(rollout)) = (args.rollout, &rollout) {
        let format = crate::convert::format_from_extension(path).ok_or_else(|| {
            Failure::new(format!("{}: unknown motion format", path.display()), "use .npz, .csv, .pkl or .umotion")
        })?;
        crate::convert::write_robot(path, format, rollout, robot)?;
        eprintln!("wrote {} ({} steps of the first episode)", path.display(), first.steps());
    }
    if let (Some(path), Some(rollout)) = (args.recording, &rollout) {
        #[cfg(feature = "view")]
        crate::view_cmd::record_reference_and_policy(path, "understudy eval", robot, &setup.motion, Some(rollout))?
            .finish()?;
        #[cfg(not(feature = "view"))]
        let _ = rollout;
        eprintln!("wrote {} (the reference in grey, the first episode in orange)", path.display());
    }
    let trace = args.trace.then(|| most_moving_joint(&reference)).flatten().map(|j| {
        let width = first.joint_names.len();
        understudy_report::JointTrace {
            joint: robot.joints()[j].name.clone(),
            dt_secs: first.dt,
            reference_rad: FirstEpisode::column(&first.reference_joint_pos, width, j).collect(),
            policy_rad: FirstEpisode::column(&first.joint_pos, width, j).collect(),
        }
    });
    let count = per_episode.len().max(1) as f64;
    let report = EvalReport {
        motion: motion_path.display().to_string(),
        iteration,
        episodes: per_episode.len(),
        reference_steps: steps,
        payload_kg,
        seed: config.seed,
        success_rate: per_episode.iter().filter(|e| e.success).count() as f64 / count,
        errors: mean_errors(&per_episode),
        anchored_per_body: per_body_means(robot.body_names(), &per_episode),
        over_time: over_time.finish(),
        per_episode,
        per_segment,
        trace,
        first,
    };
    Ok(report)
}

/// The trials' mean length in control steps.
fn mean_steps(episodes: &[EpisodeResult]) -> f64 {
    episodes.iter().map(|e| e.steps as f64).sum::<f64>() / episodes.len().max(1) as f64
}

/// The episode means over the trials.
fn mean_errors(episodes: &[EpisodeResult]) -> Errors {
    let mean = |error: fn(&Errors) -> f64| mean_and_spread(episodes, error).0;
    Errors {
        body_pos_m: mean(|e| e.body_pos_m),
        upper_body_pos_m: mean(|e| e.upper_body_pos_m),
        lower_body_pos_m: mean(|e| e.lower_body_pos_m),
        joint_pos_rad: mean(|e| e.joint_pos_rad),
        end_effector_pos_m: mean(|e| e.end_effector_pos_m),
        anchored_body_pos_m: mean(|e| e.anchored_body_pos_m),
        anchored_upper_body_pos_m: mean(|e| e.anchored_upper_body_pos_m),
        anchored_lower_body_pos_m: mean(|e| e.anchored_lower_body_pos_m),
    }
}

/// Each body's anchored error, the mean over the episodes of each episode's mean.
fn per_body_means(names: &[String], episodes: &[EpisodeResult]) -> Vec<BodyError> {
    let n = episodes.len().max(1) as f64;
    names
        .iter()
        .enumerate()
        .map(|(b, name)| BodyError {
            body: name.clone(),
            anchored_m: episodes.iter().filter_map(|e| e.anchored_per_body.get(b)).sum::<f64>() / n,
        })
        .collect()
}

/// The `count` bodies with the largest anchored error, largest first: "left ankle roll 0.155 m, …".
fn largest_body_errors(bodies: &[BodyError], count: usize) -> String {
    let mut ranked: Vec<&BodyError> = bodies.iter().collect();
    ranked.sort_by(|a, b| b.anchored_m.total_cmp(&a.anchored_m));
    ranked
        .iter()
        .take(count)
        .map(|b| format!("{} {:.3} m", b.body.trim_end_matches("_link").replace('_', " "), b.anchored_m))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What is evaluated: a run folder's checkpoint, or an exported policy with the motion it tracks.
struct Source {
    motion: PathBuf,
    read_args: crate::ReadArgs,
    env_config: EnvConfig,
    kind: SourceKind,
}

enum SourceKind {
    Run(Box<Run>),
    Exported(Box<OnnxPolicy>),
}

/// The policy acting in the trials.
enum Policy {
    Trained(Box<Trainer<TchActorCritic>>),
    /// Through ONNX Runtime, as a deployer runs it: `time_step` is each instance's reference frame.
    /// (A trial from a segment's first frame `s > 0` starts, as the environment does, from zero
    /// previous actions, which the graph reads as a deployer's output at step `s − 1`: its first
    /// step differs from the checkpoint's by that step's action offset.)
    Exported(Box<OnnxPolicy>),
}

impl Policy {
    fn act(&mut self, env: &TrackingTask) -> Result<Vec<f32>, Failure> {
        match self {
            Self::Trained(trainer) => Ok(trainer.policy_actions(env.actor_obs())),
            Self::Exported(policy) => {
                let time: Vec<f32> = (0..env.num_envs()).map(|i| env.env.frame(i) as f32).collect();
                policy.actions(env.actor_obs(), &time)
            }
        }
    }
}

impl Source {
    fn open(path: &Path, motion: Option<&Path>) -> Result<Self, Failure> {
        if !is_onnx_file(path) {
            let run = Run::open(path)?;
            return Ok(Self {
                motion: motion.map_or_else(|| run.spec.motion.clone(), Path::to_path_buf),
                read_args: run.read_args(),
                env_config: run.env_config.clone(),
                kind: SourceKind::Run(Box::new(run)),
            });
        }
        let motion = motion.ok_or_else(|| {
            Failure::new(
                format!("{} is an exported policy, and no motion was given", path.display()),
                "name the motion it tracks: `understudy eval policy.onnx MOTION`",
            )
        })?;
        let policy = OnnxPolicy::load(path)?;
        let origin = format!("{} (metadata `{ENV_CONFIG_KEY}`)", path.display());
        let mut env_config = EnvConfig::from_toml(policy.require(ENV_CONFIG_KEY)?, &origin)?;
        // The graph adds the action base itself: its `actions` are relative to the default pose.
        if policy.get("action_base").is_some() {
            if sha256_file(motion)? != policy.require("motion_sha256")? {
                return Err(Failure::new(
                    format!("{} was exported for another motion than {}", path.display(), motion.display()),
                    "its graph adds the reference's action base per step; pass the motion it was trained on",
                ));
            }
            env_config.action_base = ActionBase::Default;
        }
        let input_fps = policy.get("input_fps").and_then(|v| v.parse().ok()).unwrap_or(30.0);
        let read_args = crate::ReadArgs {
            robot: policy.require("robot")?.to_owned(),
            input_fps,
            bvh_units: crate::BvhUnits::Auto,
            body_model: None,
        };
        Ok(Self { motion: motion.to_owned(), read_args, env_config, kind: SourceKind::Exported(Box::new(policy)) })
    }

    /// The policy for `env`, and the training iteration it comes from.
    fn policy(self, env: &TrackingTask) -> Result<(Policy, u64), Failure> {
        match self.kind {
            SourceKind::Run(run) => {
                let (trainer, iteration) = run.load_policy(env)?;
                Ok((Policy::Trained(Box::new(trainer)), iteration))
            }
            SourceKind::Exported(policy) => {
                let names = env.env.actor_layout().names(env.env.spec()).join(",");
                let fits = policy.obs_dim() == env.actor_dim() && policy.action_dim() == env.action_dim();
                if !fits || policy.get("observation_names").is_some_and(|n| n != names) {
                    return Err(Failure::new(
                        format!(
                            "the policy takes {} observations and gives {} actions; this task has {} and {}{}",
                            policy.obs_dim(),
                            policy.action_dim(),
                            env.actor_dim(),
                            env.action_dim(),
                            if fits { ", in another order" } else { "" }
                        ),
                        "evaluate it on the robot and observation set it was trained for",
                    ));
                }
                let iteration = policy.get("training_iteration").and_then(|v| v.parse().ok()).unwrap_or(0);
                Ok((Policy::Exported(policy), iteration))
            }
        }
    }
}

/// What the errors are measured over: the task's bodies split into upper and lower body, its end
/// effectors, and the joints' positions in `qpos`.
struct Scorer {
    body_count: usize,
    anchor: usize,
    end_effectors: Vec<usize>,
    is_lower: Vec<bool>,
    lower_count: usize,
    upper_count: usize,
    qpos_index: Vec<usize>,
}

impl Scorer {
    fn new(robot: &understudy_robot::Robot, spec: &understudy_track::TaskSpec) -> Self {
        let legs: Vec<usize> = robot
            .config()
            .body_groups
            .get("legs")
            .into_iter()
            .flatten()
            .filter_map(|name| robot.body_index(name))
            .chain([spec.root])
            .collect();
        let is_lower: Vec<bool> = (0..spec.body_count).map(|b| legs.contains(&b)).collect();
        let lower_count = is_lower.iter().filter(|&&l| l).count().max(1);
        Self {
            body_count: spec.body_count,
            anchor: spec.anchor,
            end_effectors: spec.end_effectors.clone(),
            upper_count: (spec.body_count - lower_count).max(1),
            is_lower,
            lower_count,
            qpos_index: robot.joints().iter().map(|j| j.qpos_index).collect(),
        }
    }

    /// Empty sums for one trial, sized for the task's bodies.
    fn sums(&self) -> Sums {
        Sums { anchored_per_body: vec![0.0; self.body_count], ..Sums::default() }
    }

    /// Adds one step's errors: the robot's bodies and joints (`qpos`, MuJoCo layout) against the
    /// reference's at the same frame. Returns the step's anchored errors (all, upper, lower body).
    fn add_step(&self, s: &mut Sums, robot: Bodies<'_>, target: Bodies<'_>, qpos: &[f64], joints: &[f64]) -> [f64; 3] {
        let share = |b: usize| if self.is_lower[b] { self.lower_count } else { self.upper_count } as f64;
        let mut step = [0.0; 3];
        for (b, (p, q)) in robot.pos.iter().zip(target.pos).enumerate() {
            let d = (p - q).norm();
            s.all += d / self.body_count as f64;
            let anchored = (p - reanchor(target, robot, self.anchor, b).0).norm();
            s.anchored_per_body[b] += anchored;
            step[0] += anchored / self.body_count as f64;
            if self.is_lower[b] {
                s.lower += d / share(b);
                step[2] += anchored / share(b);
            } else {
                s.upper += d / share(b);
                step[1] += anchored / share(b);
            }
        }
        for (sum, e) in s.anchored.iter_mut().zip(step) {
            *sum += e;
        }
        for &e in &self.end_effectors {
            s.ee += (robot.pos[e] - target.pos[e]).norm() / self.end_effectors.len() as f64;
        }
        s.joints += self.qpos_index.iter().zip(joints).map(|(&k, &q)| (qpos[k] - q).abs()).sum::<f64>()
            / joints.len().max(1) as f64;
        s.steps += 1;
        step
    }

    /// One trial per instance from reference frame `frames.start`, with the deterministic policy,
    /// until a failure or frame `frames.end − 1` (success). `first` records instance 0 step by step,
    /// `over_time` every trial's anchored errors frame by frame. A fresh environment's instances
    /// already start at frame 0; any other start resets them (drawing new start noise).
    fn trials(
        &self,
        env: &mut crate::policy_run::TrackingTask,
        policy: &mut Policy,
        reference: &TrackingReference,
        frames: std::ops::Range<usize>,
        mut first: Option<&mut FirstEpisode>,
        mut over_time: Option<&mut OverTime>,
    ) -> Result<Vec<EpisodeResult>, Failure> {
        let n = env.num_envs();
        if frames.start > 0 || (0..n).any(|i| env.env.frame(i) != 0) {
            for i in 0..n {
                env.env.reset_to(i, frames.start);
            }
        }
        let last = frames.end.min(reference.frames()) - 1;
        let mut sums = vec![self.sums(); n];
        let mut results: Vec<Option<EpisodeResult>> = vec![None; n];
        let finish = |s: &Sums, end: Ending, end_effector: Option<String>| {
            let k = s.steps.max(1) as f64;
            EpisodeResult {
                success: end.success(),
                steps: s.steps + 1,
                end,
                end_effector,
                errors: Errors {
                    body_pos_m: s.all / k,
                    upper_body_pos_m: s.upper / k,
                    lower_body_pos_m: s.lower / k,
                    joint_pos_rad: s.joints / k,
                    end_effector_pos_m: s.ee / k,
                    anchored_body_pos_m: s.anchored[0] / k,
                    anchored_upper_body_pos_m: s.anchored[1] / k,
                    anchored_lower_body_pos_m: s.anchored[2] / k,
                },
                anchored_per_body: s.anchored_per_body.iter().map(|e| e / k).collect(),
            }
        };
        // On a terminal only (indicatif draws nothing when stderr is not one).
        let progress = indicatif::ProgressBar::new((last + 4 - frames.start) as u64).with_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let mut shown = usize::MAX;
        for _ in frames.start..last + 4 {
            let actions = policy.act(env)?;
            env.step(&actions);
            progress.inc(1);
            let running = results.iter().filter(|r| r.is_none()).count();
            if running != shown {
                // A new message only when the count changes: no string per step.
                shown = running;
                progress.set_message(format!("{running} of {n} trials running"));
            }
            for i in 0..n {
                if results[i].is_some() {
                    continue;
                }
                if let Some(end) = Ending::of(env.env.dones()[i]) {
                    let end_effector = (end == Ending::EndEffectorHeight)
                        .then(|| env.env.failed_end_effector(i))
                        .flatten()
                        .and_then(|body| self.end_effectors.iter().position(|&e| e == body))
                        .and_then(|k| END_EFFECTOR_ROLES.get(k))
                        .map(|role| (*role).to_owned());
                    results[i] = Some(finish(&sums[i], end, end_effector));
                    continue;
                }
                let frame = env.env.frame(i);
                let target = reference.bodies(frame);
                let actual = env.env.body_positions(i);
                let qpos = env.env.qpos(i);
                let joints = reference.joint_pos(frame);
                let step = self.add_step(&mut sums[i], env.env.bodies(i), target, qpos, joints);
                if let Some(over_time) = over_time.as_deref_mut() {
                    over_time.add(frame, step);
                }
                if let (0, Some(first)) = (i, first.as_deref_mut()) {
                    first.root_pos.push(Vec3::new(qpos[0], qpos[1], qpos[2]));
                    first
                        .root_quat
                        .push(Quat::from_quaternion(nalgebra::Quaternion::new(qpos[3], qpos[4], qpos[5], qpos[6])));
                    first.joint_pos.extend(self.qpos_index.iter().map(|&k| qpos[k]));
                    first.reference_joint_pos.extend_from_slice(joints);
                    first.end_effector_z.extend(self.end_effectors.iter().map(|&e| actual[e].z));
                    first.reference_end_effector_z.extend(self.end_effectors.iter().map(|&e| target.pos[e].z));
                    first.torques.extend_from_slice(env.env.actuator_force(i));
                }
                if frame >= last && frames.end < reference.frames() {
                    results[i] = Some(finish(&sums[i], Ending::SegmentEnd, None));
                }
            }
            if results.iter().all(Option::is_some) {
                break;
            }
        }
        progress.finish_and_clear();
        Ok(results.into_iter().flatten().collect())
    }
}

/// The anchored error of a trial's first second, its second and the rest: how much of the mean
/// the start makes (for trials from the clip's first frame, also the clip's own first seconds).
fn over_time_summary(over_time: &OverTime) -> String {
    let windows = [("0–1 s", 0.0, 1.0), ("1–2 s", 1.0, 2.0), ("from 2 s", 2.0, f64::INFINITY)];
    let parts: Vec<String> = windows
        .iter()
        .filter_map(|&(name, from, to)| over_time.window(from, to).map(|[all, ..]| format!("{name} {all:.3} m")))
        .collect();
    format!("{}  (every step of the trials running then)", parts.join(", "))
}

/// How the trials ended, most common first, with each kind's mean length and, for end effectors,
/// which: "13 × hand or foot height off (mean 52 steps: left hand 9, right foot 4), 3 × anchor
/// height off (mean 40 steps)".
fn endings(episodes: &[EpisodeResult]) -> String {
    let mut kinds: std::collections::BTreeMap<Ending, Vec<&EpisodeResult>> = Default::default();
    for e in episodes {
        kinds.entry(e.end).or_default().push(e);
    }
    let mut kinds: Vec<_> = kinds.into_iter().collect();
    kinds.sort_by_key(|(end, trials)| (std::cmp::Reverse(trials.len()), *end));
    kinds
        .iter()
        .map(|(end, trials)| {
            let mean = trials.iter().map(|e| e.steps).sum::<usize>() as f64 / trials.len() as f64;
            let mut which: Vec<(&str, usize)> = END_EFFECTOR_ROLES
                .iter()
                .map(|&role| (role, trials.iter().filter(|e| e.end_effector.as_deref() == Some(role)).count()))
                .filter(|&(_, n)| n > 0)
                .collect();
            which.sort_by_key(|&(_, n)| std::cmp::Reverse(n));
            let which: Vec<String> = which.iter().map(|(role, n)| format!("{role} {n}")).collect();
            let which = if which.is_empty() { String::new() } else { format!(": {}", which.join(", ")) };
            format!("{} × {} (mean {mean:.0} steps{which})", trials.len(), end.describe())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The joint whose reference position spans the widest range.
fn most_moving_joint(reference: &TrackingReference) -> Option<usize> {
    let joints = reference.joint_pos(0).len();
    (0..joints)
        .map(|j| (j, crate::eval_figures::span((0..reference.frames()).map(|t| reference.joint_pos(t)[j]))))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(j, _)| j)
}

/// One kept checkpoint of a run, evaluated on the same trials as the others.
#[derive(Debug, Clone, Serialize)]
pub struct CheckpointResult {
    pub iteration: u64,
    /// Environment steps the policy had been trained on.
    pub samples: u64,
    pub success_rate: f64,
    pub errors: Errors,
    pub mean_steps: f64,
}

/// Every checkpoint the run folder `args.run` kept (`train --keep-every`), oldest first, each
/// evaluated as `understudy eval RUN/checkpoints/iter_N` would: the same seeds, so the same
/// start noise and randomization, for all of them.
pub fn sweep(args: &EvalArgs<'_>) -> Result<Vec<CheckpointResult>, Failure> {
    let hint = "name the run folder itself: `understudy eval RUN_DIR --checkpoints`";
    let one_policy = || {
        Failure::new(
            format!("--checkpoints evaluates the checkpoints of a run folder; {} is one policy", args.run.display()),
            hint,
        )
    };
    if is_onnx_file(args.run) {
        return Err(one_policy());
    }
    let given = [
        ("--rollout", args.rollout.is_some()),
        ("--plots", args.plots.is_some()),
        ("--recording", args.recording.is_some()),
    ];
    if let Some((flag, _)) = given.iter().find(|(_, set)| *set) {
        return Err(Failure::new(
            format!("{flag} draws one policy's episode, and --checkpoints evaluates many"),
            "evaluate the checkpoint you want on its own: `understudy eval RUN/checkpoints/iter_N --plots DIR`",
        ));
    }
    let run = Run::open(args.run)?;
    if run.pinned.is_some() {
        return Err(one_policy());
    }
    let found = checkpoints(&run.dir);
    if found.is_empty() {
        return Err(Failure::new(format!("{} holds no checkpoint yet", run.dir.display()), hint));
    }
    let mut results = Vec::with_capacity(found.len());
    let mut setup = None;
    for (k, (iteration, dir)) in found.iter().enumerate() {
        eprintln!("checkpoint {} of {}: iteration {iteration}", k + 1, found.len());
        let one = EvalArgs { run: dir, segments: false, trace: false, checkpoints: false, ..*args };
        let source = Source::open(dir, args.motion)?;
        let setup = match &mut setup {
            Some(setup) => setup,
            None => setup.insert(Setup::new(&one, &source)?),
        };
        let report = evaluate_with(&one, source, setup)?;
        let state = TrainerState::read(dir)
            .map_err(|e| Failure::new(e.to_string(), "the checkpoint is damaged; delete its folder"))?;
        results.push(CheckpointResult {
            iteration: *iteration,
            samples: state.samples,
            success_rate: report.success_rate,
            errors: report.errors,
            mean_steps: mean_steps(&report.per_episode),
        });
    }
    Ok(results)
}

/// The checkpoint to keep: the highest success, then the smallest anchored body error.
pub fn best_checkpoint(results: &[CheckpointResult]) -> Option<&CheckpointResult> {
    results.iter().max_by(|a, b| {
        a.success_rate
            .total_cmp(&b.success_rate)
            .then(b.errors.anchored_body_pos_m.total_cmp(&a.errors.anchored_body_pos_m))
    })
}

fn run_sweep(args: &EvalArgs<'_>) -> Outcome {
    let results = sweep(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&results).unwrap_or_default());
        return Ok(());
    }
    println!(
        "{} checkpoints of {}, {} episodes each{}",
        results.len(),
        args.run.display(),
        args.episodes,
        args.payload_kg
            .filter(|&kg| kg > 0.0)
            .map(|kg| format!(", {kg} kg in {}", args.payload_body))
            .unwrap_or_default()
    );
    println!(
        "  {:>9} {:>12} {:>8} {:>13} {:>7} {:>7} {:>10} {:>10}",
        "iteration", "samples", "success", "anchored MAE", "upper", "lower", "world MAE", "mean steps"
    );
    for r in &results {
        println!(
            "  {:>9} {:>12} {:>7.1}% {:>12.3}m {:>6.3}m {:>6.3}m {:>9.3}m {:>10.1}",
            r.iteration,
            r.samples,
            100.0 * r.success_rate,
            r.errors.anchored_body_pos_m,
            r.errors.anchored_upper_body_pos_m,
            r.errors.anchored_lower_body_pos_m,
            r.errors.body_pos_m,
            r.mean_steps
        );
    }
    if let Some(best) = best_checkpoint(&results) {
        println!(
            "  best: iteration {} ({:.1} %, anchored {:.3} m): `understudy export {} -o policy.onnx`",
            best.iteration,
            100.0 * best.success_rate,
            best.errors.anchored_body_pos_m,
            checkpoint_dir(args.run, best.iteration).display()
        );
    }
    Ok(())
}

pub fn run(args: &EvalArgs<'_>) -> Outcome {
    if args.checkpoints {
        return run_sweep(args);
    }
    let report = evaluate(args)?;
    let payload_kg = report.payload_kg;
    if let Some(dir) = args.plots {
        // The torque figure compares against the same first episode without the payload.
        let unloaded = if payload_kg > 0.0 {
            let args = EvalArgs {
                episodes: 1,
                payload_kg: None,
                segments: false,
                rollout: None,
                plots: None,
                recording: None,
                ..*args
            };
            Some(evaluate(&args)?.first)
        } else {
            None
        };
        let written = crate::eval_figures::write(dir, &report, unloaded.as_ref())?;
        eprintln!("wrote {} figures to {}", written.len(), dir.display());
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
        return Ok(());
    }
    println!(
        "policy of iteration {} on {} ({} steps), {} episodes{}{}",
        report.iteration,
        report.motion,
        report.reference_steps,
        report.episodes,
        if payload_kg > 0.0 { format!(", {payload_kg} kg in {}", args.payload_body) } else { String::new() },
        args.seed.map(|seed| format!(", trials of seed {seed}")).unwrap_or_default()
    );
    println!("  success rate           {:>7.1} %", 100.0 * report.success_rate);
    println!("  body position MAE      {:>7.3} m", report.errors.body_pos_m);
    println!("    upper body           {:>7.3} m", report.errors.upper_body_pos_m);
    println!("    lower body           {:>7.3} m", report.errors.lower_body_pos_m);
    println!("  joint position error   {:>7.3} rad", report.errors.joint_pos_rad);
    println!("  end-effector error     {:>7.3} m", report.errors.end_effector_pos_m);
    println!(
        "  body MAE, anchored     {:>7.3} m  (upper {:.3}, lower {:.3}; BeyondMimic's: anchors together, drift left out)",
        report.errors.anchored_body_pos_m,
        report.errors.anchored_upper_body_pos_m,
        report.errors.anchored_lower_body_pos_m
    );
    println!("    largest              {}", largest_body_errors(&report.anchored_per_body, 3));
    println!("    by time into a trial {}", over_time_summary(&report.over_time));
    let lengths: Vec<usize> = report.per_episode.iter().map(|e| e.steps).collect();
    println!("  episode steps          {lengths:?}");
    println!("  ended                  {}", endings(&report.per_episode));
    if !report.per_segment.is_empty() {
        println!("  each segment from its own first frame:");
        println!(
            "    {:<28} {:>6} {:>8} {:>9} {:>7} {:>7} {:>11}",
            "segment", "steps", "success", "body MAE", "upper", "lower", "mean steps"
        );
        for seg in &report.per_segment {
            println!(
                "    {:<28} {:>6} {:>7.1}% {:>8.3}m {:>6.3}m {:>6.3}m {:>11.1}",
                seg.name,
                seg.end_frame - seg.start_frame,
                100.0 * seg.success_rate,
                seg.errors.body_pos_m,
                seg.errors.upper_body_pos_m,
                seg.errors.lower_body_pos_m,
                seg.mean_steps
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use understudy_motion::Fps;
    use understudy_track::BodyBuffer;

    /// The reference's bodies at `frame`, moved rigidly: rotated by `yaw` about the anchor, then
    /// shifted by `shift`.
    fn moved(reference: &TrackingReference, frame: usize, anchor: usize, yaw: f64, shift: Vec3) -> BodyBuffer {
        let target = reference.bodies(frame);
        let turn = Quat::from_axis_angle(&Vec3::z_axis(), yaw);
        let pivot = target.pos[anchor];
        let mut out = BodyBuffer::with_len(target.pos.len());
        for b in 0..target.pos.len() {
            out.pos[b] = pivot + turn * (target.pos[b] - pivot) + shift;
            out.quat[b] = turn * target.quat[b];
        }
        out
    }

    #[test]
    fn windows_over_time_count_every_step_of_every_trial_running_then() {
        let mut over_time = OverTime::new(0.5, 1);
        for (frame, error) in [(1, 1.0), (2, 2.0), (3, 3.0), (4, 4.0), (1, 3.0), (2, 4.0)] {
            over_time.add(frame, [error, error / 2.0, 2.0 * error]);
        }
        let over_time = over_time.finish();
        // The first second: steps 0 and 1 of both trials; then only the longer trial's two.
        assert_eq!(over_time.window(0.0, 1.0), Some([2.5, 1.25, 5.0]));
        assert_eq!(over_time.window(1.0, f64::INFINITY), Some([3.5, 1.75, 7.0]));
        assert_eq!(over_time.window(0.5, 1.5), Some([3.0, 1.5, 6.0]));
        assert_eq!(over_time.window(2.0, f64::INFINITY), None);
        assert_eq!(
            over_time_summary(&over_time),
            "0–1 s 2.500 m, 1–2 s 3.500 m  (every step of the trials running then)"
        );
    }

    #[test]
    fn anchored_errors_leave_out_drift_over_the_floor_and_keep_height() {
        let robot = understudy_robot::Robot::from_name("g1").unwrap();
        let reference = TrackingReference::standing(&robot, 1.0, Fps::new(50.0).unwrap()).unwrap();
        let env = understudy_track::TrackingEnv::new(
            &robot,
            Arc::new(reference.clone()),
            understudy_track::EnvConfig::beyond_mimic(),
            1,
        )
        .unwrap();
        let scorer = Scorer::new(&robot, env.spec());
        let qpos = env.qpos(0).to_vec();
        let joints: Vec<f64> = scorer.qpos_index.iter().map(|&k| qpos[k]).collect();
        let errors = |yaw: f64, shift: Vec3| {
            let body = moved(&reference, 0, scorer.anchor, yaw, shift);
            let mut s = scorer.sums();
            let step = scorer.add_step(&mut s, body.view(), reference.bodies(0), &qpos, &joints);
            assert_eq!(step, s.anchored);
            (s.all, s.anchored)
        };
        // Walked off 0.36 m and turned half a radian: all of the world error, none of the anchored.
        let (world, anchored) = errors(0.5, Vec3::new(0.3, -0.2, 0.0));
        assert!(world > 0.3, "{world}");
        assert!(anchored.iter().all(|&e| e < 1e-12), "{anchored:?}");
        // Sunk 0.1 m: heights are kept, so both see it, on every body.
        let (world, anchored) = errors(0.0, Vec3::new(0.0, 0.0, -0.1));
        assert!((world - 0.1).abs() < 1e-12 && anchored.iter().all(|&e| (e - 0.1).abs() < 1e-12), "{anchored:?}");
    }
}
