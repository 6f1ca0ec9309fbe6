//! `understudy`: teach a humanoid robot new tasks from synthetic videos.
//!
//! This binary is the only place that prints, exits, or uses `anyhow`-style error plumbing; every
//! error from the libraries is handled once, in [`main`], as `error: …` then `hint: …`.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod bench_cmd;
mod convert;
mod demo;
mod eval_cmd;
mod eval_figures;
mod export_cmd;
mod extract_cmd;
mod failure;
mod generate_cmd;
mod human_example;
mod input;
mod inspect;
mod keyframes;
mod onnx_policy;
mod pipeline;
mod policy_run;
mod retarget_cmd;
mod robot_cmd;
mod stitch_cmd;
mod train_cmd;
mod view_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

pub use failure::Failure;

/// understudy — synthetic videos to humanoid robot skills: motion data, retargeting, stitching,
/// tracking policies, for the Unitree G1 in MuJoCo.
#[derive(Debug, Parser)]
#[command(name = "understudy", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Describe a robot: sizes, joints, actuators, limits, mass.
    Robot {
        #[command(subcommand)]
        command: RobotCommand,
    },
    /// Say what a motion file holds: format, frames, fps, duration, skeleton or joints, warnings.
    Inspect {
        /// A .bvh, .csv, .npz, .pkl or .umotion file.
        file: PathBuf,
        #[command(flatten)]
        read: ReadArgs,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write a rerun recording (.rrd) of motion files side by side on one timeline: human
    /// skeletons, robot motions as the robot's meshes, policy rollouts (`eval --rollout`).
    /// Needs the `view` feature.
    View {
        /// Motion files in any format `inspect` reads; the first robot motion is drawn grey, later
        /// ones orange, human motion blue.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// The recording to write (default: the first file with .rrd).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Metres between neighbouring motions along y; 0 draws them in the same place.
        #[arg(long, default_value_t = 1.0)]
        spacing: f64,
        /// Start the rerun viewer on the recording (`rerun` on PATH: `pip install rerun-sdk==0.36.3`).
        #[arg(long)]
        open: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Convert a motion between formats (robot: npz, csv, pkl, native; human: bvh, native).
    Convert {
        input: PathBuf,
        /// Output file; its extension picks the format unless --to is given.
        #[arg(short, long)]
        output: PathBuf,
        /// Output format.
        #[arg(long, value_enum)]
        to: Option<OutputFormat>,
        /// Resample to this frame rate (npz defaults to 50, the trainers' rate).
        #[arg(long)]
        fps: Option<f64>,
        /// Robot motion: smooth root and joints by a zero-phase Gaussian of this standard
        /// deviation (seconds; 0.04 removes the retargeter's frame-to-frame chatter that no motor
        /// or floor could produce — `inspect` shows the difference).
        #[arg(long, value_name = "SECS")]
        smooth_secs: Option<f64>,
        /// Keep only the part from this time on (seconds into the input; with `--until`, after
        /// resampling and smoothing, so the cut frames keep their neighbours' smoothing).
        #[arg(long, value_name = "SECS")]
        from: Option<f64>,
        /// Keep only the part up to this time (seconds into the input, the frame kept; `stitch`
        /// calls it `--to`, which here names the format).
        #[arg(long, value_name = "SECS")]
        until: Option<f64>,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Retarget human motion (BVH, AMASS/GVHMR npz, native) onto the robot; folders are processed in
    /// parallel and a failed clip does not stop the others.
    Retarget {
        /// Input files or folders.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output file (one input) or folder.
        #[arg(short, long)]
        output: PathBuf,
        /// Output format (npz is written at 50 fps).
        #[arg(long, value_enum)]
        to: Option<OutputFormat>,
        /// Retarget map: a built-in robot name or a TOML file (default: the robot's).
        #[arg(long)]
        map: Option<String>,
        /// Skeleton preset TOML, instead of detecting the family by joint names.
        #[arg(long)]
        preset: Option<PathBuf>,
        /// Start from the robot's default standing pose (under the clip's first root position,
        /// facing its first heading) and blend into the clip's first frame within half the
        /// velocity limits, as `understudy stitch` joins clips; blend frames are kept above the
        /// floor. The quality report covers the retargeted clip.
        #[arg(long)]
        blend_in: bool,
        /// Print the quality reports as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Chain robot clips into one continuous sequence: each clip aligned to where the last ended
    /// (x, y, heading), joined by a transition within the robot's speed and acceleration limits.
    Stitch {
        /// Robot motion files, in playing order.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output file; a `.segments.json` beside it keeps the clip boundaries and the seam report.
        #[arg(short, long)]
        output: PathBuf,
        /// Output format (default: from the output's extension).
        #[arg(long, value_enum)]
        format: Option<OutputFormat>,
        /// Transition length: `auto` (from the joint limits) or seconds.
        #[arg(long, default_value = "auto")]
        transition_secs: String,
        /// Start of each clip, seconds (one per clip, in order).
        #[arg(long, value_delimiter = ',')]
        from: Vec<f64>,
        /// End of each clip, seconds (one per clip, in order).
        #[arg(long = "to", value_delimiter = ',')]
        until: Vec<f64>,
        /// Mirror clip N (1-based) left↔right; repeatable.
        #[arg(long)]
        mirror: Vec<usize>,
        /// Frame rate of the sequence (default: the first clip's).
        #[arg(long)]
        fps: Option<f64>,
        /// Smooth the sequence by a zero-phase Gaussian of this standard deviation (seconds), as
        /// `convert --smooth-secs` does.
        #[arg(long, value_name = "SECS")]
        smooth_secs: Option<f64>,
        /// Print the segments and seam report as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Train a policy that tracks a robot motion (or stitched sequence) in MuJoCo, by asymmetric
    /// actor-critic PPO. Re-run the same command to resume from the newest checkpoint.
    Train {
        /// Robot motion file (npz, csv, pkl, umotion); a `.segments.json` beside it marks its clips.
        motion: PathBuf,
        /// Run folder: configs, checkpoints, training.csv.
        #[arg(short, long)]
        output: PathBuf,
        /// Parallel environment instances.
        #[arg(long, default_value_t = 64)]
        envs: usize,
        /// Train until this iteration (default 1000 unless --budget-mins is given).
        #[arg(long, conflicts_with = "budget_mins")]
        iterations: Option<u64>,
        /// Stop after this many minutes of wall time (the last iteration finishes and is saved).
        #[arg(long)]
        budget_mins: Option<f64>,
        /// Save a checkpoint every this many iterations (and always at the end).
        #[arg(long, default_value_t = 50)]
        checkpoint_every: u64,
        /// Besides the newest two, keep the checkpoints whose iteration is a multiple of this, and
        /// those a run stopped on (before a resume), to evaluate them later (`understudy eval
        /// RUN/checkpoints/iter_N`); 0 keeps only the two.
        #[arg(long, default_value_t = 0)]
        keep_every: u64,
        /// Environment config TOML (default: the seed paper's task, BeyondMimic's randomization).
        #[arg(long)]
        env_config: Option<PathBuf>,
        /// PPO config TOML (default: BeyondMimic's hyperparameters).
        #[arg(long)]
        ppo_config: Option<PathBuf>,
        /// Start a new run from another run's checkpoint (RUN or RUN/checkpoints/iter_N): its
        /// policy, normalizers, iteration, samples and learning rate, under this run's
        /// --env-config and --ppo-config (same network sizes). To change the KL target, the
        /// sampling or the rewards partway, or to fine-tune on another motion.
        #[arg(long)]
        init_from: Option<PathBuf>,
        /// Threads for physics and networks (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Evaluate a trained policy: success rate, body-position errors (all, upper, lower body),
    /// joint and end-effector errors.
    Eval {
        /// Run folder written by `understudy train` (its newest checkpoint), one of its
        /// `checkpoints/iter_N` folders, or a policy.onnx written by `understudy export` (run by
        /// ONNX Runtime as a deployer runs it; MOTION required).
        run: PathBuf,
        /// Motion to track (default: the one the run was trained on).
        motion: Option<PathBuf>,
        /// Trials, each from the reference's first frame with its own start noise and randomization.
        #[arg(long, default_value_t = 16)]
        episodes: usize,
        /// Mass added to --payload-body, kilograms (the seed paper's loaded experiments use 0.5).
        #[arg(long)]
        payload_kg: Option<f64>,
        /// End-effector role or body name that carries the payload.
        #[arg(long, default_value = "right_hand")]
        payload_body: String,
        /// No start noise and no domain randomization.
        #[arg(long)]
        clean: bool,
        /// Draw the trials' start noise and randomization from this seed instead of the run's
        /// (its env.toml `seed`): a second set of trials, e.g. to report a checkpoint that
        /// `--checkpoints` chose on the first set.
        #[arg(long)]
        seed: Option<u64>,
        /// Also write the first episode as executed (any robot-motion format, by extension), for
        /// `understudy view ROLLOUT MOTION`.
        #[arg(long)]
        rollout: Option<PathBuf>,
        /// Write the seed paper's figures (PNG) into this folder: upper/lower joint positions and
        /// wrist/ankle heights of the first episode against the reference, its joint torques
        /// (against the same episode without the payload, with --payload-kg), and error bars.
        #[arg(long, value_name = "DIR")]
        plots: Option<PathBuf>,
        /// Write a rerun recording of the reference and the first episode (the `view` feature).
        #[arg(long, value_name = "OUT.rrd")]
        recording: Option<PathBuf>,
        /// Evaluate every checkpoint the run kept (`train --keep-every`), oldest first, on the
        /// same trials: success and errors by iteration and samples, and the best checkpoint.
        #[arg(long)]
        checkpoints: bool,
        /// Threads for physics and networks (default: one per core; one leaves the other cores to
        /// a training run beside it).
        #[arg(long)]
        threads: Option<usize>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Export a trained policy as ONNX in BeyondMimic's deployment layout (obs and time_step in;
    /// actions and the reference at that step out; normalizer inside; metadata strings).
    Export {
        /// Run folder written by `understudy train` (its newest checkpoint), or one of its
        /// `checkpoints/iter_N` folders.
        run: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Extract the person's 3D motion from a video (BlazePose GHUM, a fitted skeleton with
    /// constant bones on a flat floor) as .bvh or .umotion, with a plausibility report.
    Extract(extract_cmd::ExtractArgs),
    /// Generate videos of a task from a prompt (the seed's instruction + user prompt, many
    /// variations) through Veo, Vertex AI, ComfyUI or a folder. Re-run the same command to resume:
    /// submitted jobs are polled, never paid for twice.
    Generate(generate_cmd::GenerateArgs),
    /// Show a job folder: each job's state and video or reason, and the cost so far and to go.
    Jobs {
        /// Folder given to `understudy generate -o`.
        dir: PathBuf,
        /// Config TOML with the backends' prices (as for `generate`).
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Measure throughput against its floor.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Run the built-in example end to end and write its outputs to a folder.
    Demo {
        /// Where the outputs go.
        #[arg(short, long, default_value = "understudy-demo")]
        output: PathBuf,
    },
    /// Prompts to policies: for each task of a tasks file, videos (generated or yours) → human
    /// motion → robot motion → a verdict per clip → the kept clips stitched → a policy trained,
    /// evaluated and exported; then RUN/batch.csv and RUN/report.html. Re-running resumes: every
    /// stage is stored under the hash of its inputs, so only what changed is done again.
    Pipeline {
        /// The tasks TOML ([[task]] prompt, name, variations, videos, motions; [generate],
        /// [extract], [judge], [train]; see examples/demo_tasks.toml).
        tasks: PathBuf,
        /// The run folder.
        #[arg(short, long)]
        output: PathBuf,
        /// Only clips k with k mod N = I, and only their per-clip stages (for a Slurm array or a
        /// Kubernetes indexed job sharing the run folder); a run without --shard finishes.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(usize, usize)>,
        /// PPO iterations per task (overrides [train] iterations).
        #[arg(long)]
        iterations: Option<u64>,
        /// Environments per task (overrides [train] envs).
        #[arg(long)]
        envs: Option<usize>,
        /// Evaluation episodes per task (overrides [train] eval_episodes).
        #[arg(long)]
        episodes: Option<usize>,
    },
}

fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (i, n) = text.split_once('/').ok_or_else(|| format!("`{text}` is not I/N, e.g. 0/4"))?;
    let parse = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("`{text}` is not I/N, e.g. 0/4"));
    Ok((parse(i)?, parse(n)?))
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// The learning loop's env steps/s (rollouts and PPO updates) vs the env alone, with the
    /// loop's and the update's time split.
    Learn {
        #[command(flatten)]
        scene: BenchScene,
        /// Timed iterations (after one to warm up).
        #[arg(long, default_value_t = 5)]
        iterations: usize,
    },
    /// One PPO minibatch step and one batched actor inference on synthetic data, at the sizes
    /// PyTorch was measured on (`../shared/reference/nn.md`).
    Update {
        #[arg(long, default_value_t = 300)]
        actor_obs: usize,
        #[arg(long, default_value_t = 450)]
        critic_obs: usize,
        #[arg(long, default_value_t = 29)]
        actions: usize,
        /// Minibatch rows.
        #[arg(long, default_value_t = 24_576)]
        batch: usize,
        /// Inference rows.
        #[arg(long, default_value_t = 4096)]
        infer_rows: usize,
        /// Timed repetitions (the median is reported).
        #[arg(long, default_value_t = 12)]
        reps: usize,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        json: bool,
    },
    /// Video → motion extraction frames/s vs the bare pose model's inference frames/s, same threads.
    Extract {
        video: PathBuf,
        /// Pose model: lite, full, heavy or an .onnx path.
        #[arg(long, default_value = "full")]
        model: String,
        /// ONNX Runtime threads (default: one per core but one, which decodes).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, default_value_t = 30.0)]
        fps: f64,
        /// Long side of the working frames ffmpeg delivers, pixels (as `extract --max-side`).
        #[arg(long, default_value_t = understudy_vision::ExtractOptions::default().max_side)]
        max_side: u32,
        /// Candidate crops one at a time on the model's core, without the spare session on the
        /// decoder's (the same track, for comparing the two).
        #[arg(long)]
        no_spare: bool,
        #[arg(long)]
        json: bool,
    },
    /// Tracking-environment steps/s vs raw `mj_step` on the same scene and threads.
    Env {
        #[command(flatten)]
        scene: BenchScene,
        /// Control steps to time (after a tenth as many to warm up).
        #[arg(long, default_value_t = 500)]
        steps: usize,
    },
}

/// The scene the environment benchmarks run.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchScene {
    #[arg(long, default_value = "g1")]
    pub robot: String,
    /// Parallel instances.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Environment config (TOML; default: the seed's task with BeyondMimic's randomization).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
enum RobotCommand {
    /// Sizes, joints (range, motor, gains, effort, speed), bodies, mass.
    Show {
        #[arg(long, default_value = "g1")]
        robot: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the composed MJCF (kinematics, meshes, actuators, floor, options, keyframe).
    Mjcf {
        #[arg(long, default_value = "g1")]
        robot: String,
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// How to read inputs.
#[derive(Debug, Clone, clap::Args)]
struct ReadArgs {
    /// Robot of robot-motion files: a built-in name or a robot TOML file.
    #[arg(long, default_value = "g1")]
    robot: String,
    /// Frame rate of inputs that store none (Unitree CSV).
    #[arg(long, default_value_t = understudy_formats::robot_csv::CSV_DEFAULT_FPS)]
    input_fps: f64,
    /// BVH length unit.
    #[arg(long, value_enum, default_value_t = BvhUnits::Auto)]
    bvh_units: BvhUnits,
    /// Your SMPL-X body-model file (.npz), for AMASS and GVHMR inputs.
    #[arg(long, env = "UNDERSTUDY_SMPLX_MODEL")]
    body_model: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum BvhUnits {
    /// Decide from the skeleton's rest height.
    Auto,
    Cm,
    M,
    /// CMU ASF units (1 inch / 0.45).
    Cmu,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OutputFormat {
    /// mjlab / BeyondMimic motion npz.
    Npz,
    /// Unitree CSV (xyzw, no header).
    Csv,
    /// GMR pickle.
    Pkl,
    /// understudy's lossless .umotion.
    Native,
    /// BVH (human motion).
    Bvh,
}

fn main() -> ExitCode {
    // Die quietly when the reader of our output goes away (`understudy inspect … | head`).
    // SAFETY: called first, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Robot { command: RobotCommand::Show { robot, json } } => robot_cmd::show(&robot, json),
        Command::Robot { command: RobotCommand::Mjcf { robot, output } } => robot_cmd::mjcf(&robot, &output),
        Command::Inspect { file, read, json } => inspect::run(&file, &read, json),
        Command::View { files, output, spacing, open, read } => {
            view_cmd::run(view_cmd::ViewArgs { files: &files, output: output.as_deref(), spacing, open, read: &read })
        }
        Command::Convert { input, output, to, fps, smooth_secs, from, until, read } => {
            convert::run(&input, &output, to, fps, smooth_secs, convert::Window { from, until }, &read)
        }
        Command::Retarget { inputs, output, to, map, preset, blend_in, json, read } => {
            retarget_cmd::run(retarget_cmd::RetargetArgs {
                inputs: &inputs,
                output: &output,
                to,
                map: map.as_deref(),
                preset: preset.as_deref(),
                blend_in,
                json,
                read: &read,
            })
        }
        Command::Stitch {
            inputs,
            output,
            format,
            transition_secs,
            from,
            until,
            mirror,
            fps,
            smooth_secs,
            json,
            read,
        } => stitch_cmd::run(stitch_cmd::StitchArgs {
            inputs: &inputs,
            output: &output,
            to: format,
            transition_secs: &transition_secs,
            from: &from,
            until: &until,
            mirror: &mirror,
            fps,
            smooth_secs,
            json,
            read: &read,
        }),
        Command::Bench { command: BenchCommand::Env { scene, steps } } => bench_cmd::env(&scene, steps),
        Command::Train {
            motion,
            output,
            envs,
            iterations,
            budget_mins,
            checkpoint_every,
            keep_every,
            env_config,
            ppo_config,
            init_from,
            threads,
            read,
        } => train_cmd::run(&train_cmd::TrainArgs {
            motion: &motion,
            output: &output,
            envs,
            iterations,
            budget_mins,
            checkpoint_every,
            keep_every,
            env_config: env_config.as_deref(),
            ppo_config: ppo_config.as_deref(),
            init_from: init_from.as_deref(),
            threads,
            read: &read,
        }),
        Command::Eval {
            run,
            motion,
            episodes,
            payload_kg,
            payload_body,
            clean,
            seed,
            rollout,
            plots,
            recording,
            checkpoints,
            threads,
            json,
        } => policy_run::use_threads(threads).and_then(|_| {
            eval_cmd::run(&eval_cmd::EvalArgs {
                run: &run,
                motion: motion.as_deref(),
                episodes,
                payload_kg,
                payload_body: &payload_body,
                clean,
                seed,
                json,
                trace: false,
                segments: true,
                rollout: rollout.as_deref(),
                plots: plots.as_deref(),
                recording: recording.as_deref(),
                checkpoints,
            })
        }),
        Command::Export { run, output } => export_cmd::run(&run, &output),
        Command::Bench { command: BenchCommand::Extract { video, model, threads, fps, max_side, no_spare, json } } => {
            extract_cmd::bench(
                &video,
                &model,
                extract_cmd::BenchSetup { threads, fps, max_side, spare: !no_spare },
                json,
            )
        }
        Command::Bench { command: BenchCommand::Learn { scene, iterations } } => bench_cmd::learn(&scene, iterations),
        Command::Bench {
            command: BenchCommand::Update { actor_obs, critic_obs, actions, batch, infer_rows, reps, threads, json },
        } => bench_cmd::update(&bench_cmd::UpdateArgs {
            workload: understudy_learn::bench::UpdateWorkload {
                actor_obs,
                critic_obs,
                actions,
                batch,
                infer_rows,
                reps,
            },
            threads,
            json,
        }),
        Command::Demo { output } => demo::run(&output),
        Command::Pipeline { tasks, output, shard, iterations, envs, episodes } => {
            pipeline::run(&pipeline::PipelineArgs {
                tasks: &tasks,
                output: &output,
                shard,
                overrides: pipeline::Overrides { iterations, envs, eval_episodes: episodes },
                command: std::env::args().collect::<Vec<_>>().join(" "),
            })
        }
        Command::Generate(args) => generate_cmd::generate(&args),
        Command::Extract(args) => extract_cmd::run(&args),
        Command::Jobs { dir, config, json } => generate_cmd::jobs(&dir, config.as_deref(), json),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {}", failure.message);
            if !failure.hint.is_empty() {
                eprintln!("hint: {}", failure.hint);
            }
            ExitCode::FAILURE
        }
    }
}
