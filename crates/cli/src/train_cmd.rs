//! `understudy train MOTION -o RUN_DIR`: a tracking policy for one robot motion (or stitched
//! sequence), by PPO in the tracking environment. Re-running the same command resumes from the
//! newest checkpoint; Ctrl-C finishes the iteration, saves, and stops. `--init-from` starts a new
//! run from another's checkpoint under new settings.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use understudy_learn::{IterationStats, PpoConfig, TchActorCritic, Trainer, TrainerState, VecEnv};
use understudy_track::{EnvSnapshot, TrackingReference};

use crate::ReadArgs;
use crate::failure::{Failure, Outcome};
use crate::policy_run::{
    CURVES_FILE, ENV_FILE, InitFrom, PPO_FILE, RUN_FILE, Run, RunSpec, TrackingTask, checkpoint_dir, checkpoint_of_run,
    checkpoints, control_fps, env_config_file, latest_checkpoint, load_motion, new_trainer, ppo_config_file,
    sha256_file, tracking_env, write_text, write_training_figures,
};

/// Checkpoints kept besides the newest.
const KEEP_OLDER_CHECKPOINTS: usize = 1;

pub struct TrainArgs<'a> {
    pub motion: &'a Path,
    pub output: &'a Path,
    pub envs: usize,
    pub iterations: Option<u64>,
    pub budget_mins: Option<f64>,
    pub checkpoint_every: u64,
    /// Also keep every checkpoint whose iteration is a multiple of this (0: only the newest two).
    pub keep_every: u64,
    pub env_config: Option<&'a Path>,
    pub ppo_config: Option<&'a Path>,
    /// Another run (or one of its checkpoints) a new run starts from.
    pub init_from: Option<&'a Path>,
    pub threads: Option<usize>,
    pub read: &'a ReadArgs,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_interrupt(_: libc::c_int) {
    if INTERRUPTED.swap(true, Ordering::SeqCst) {
        // A second Ctrl-C: stop now.
        unsafe { libc::_exit(130) };
    }
}

const CURVE_COLUMNS: &[&str] = &[
    "iteration",
    "samples",
    "wall_secs",
    "mean_step_reward",
    "episode_return",
    "episode_length",
    "failed_fraction",
    "body_pos_error_m",
    "joint_pos_error_rad",
    "end_effector_error_m",
    "surrogate",
    "value_loss",
    "entropy",
    "kl",
    "learning_rate",
    "action_std",
    "steps_per_sec",
    "env_secs",
    "policy_secs",
    "update_secs",
    "learning_rate_mean",
    "learning_rate_max",
];

fn curve_row(s: &IterationStats, wall_secs: f64, steps: usize) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let metric = |name: &str| opt(s.metric(name));
    [
        s.iteration.to_string(),
        s.samples.to_string(),
        format!("{wall_secs:.3}"),
        format!("{:.6}", s.mean_step_reward),
        opt(s.mean_episode_return),
        opt(s.mean_episode_length),
        opt(s.terminated_fraction),
        metric("body_pos_error_m"),
        metric("joint_pos_error_rad"),
        metric("end_effector_error_m"),
        format!("{:.6}", s.surrogate),
        format!("{:.6}", s.value_loss),
        format!("{:.6}", s.entropy),
        format!("{:.6}", s.kl),
        format!("{:.3e}", s.learning_rate),
        format!("{:.4}", s.mean_action_std),
        format!("{:.1}", s.steps_per_sec(steps)),
        format!("{:.4}", s.env_time.as_secs_f64()),
        format!("{:.4}", s.policy_time.as_secs_f64()),
        format!("{:.4}", s.update_time.as_secs_f64()),
        format!("{:.3e}", s.learning_rate_mean),
        format!("{:.3e}", s.learning_rate_max),
    ]
    .join(",")
}

/// Puts the environments back as `checkpoint` saved them (checkpoints of older versions hold none:
/// their episodes start afresh).
fn restore_environment(env: &mut TrackingTask, checkpoint: &Path) -> Outcome {
    let path = checkpoint.join(ENV_STATE_FILE);
    let Ok(bytes) = std::fs::read(&path) else {
        println!(
            "note: {} holds no environment state; the episodes start afresh, so this run will differ from an uninterrupted one",
            checkpoint.display()
        );
        return Ok(());
    };
    let snapshot: EnvSnapshot = serde_json::from_slice(&bytes).map_err(|e| {
        Failure::new(
            format!("{}: {e}", path.display()),
            "the checkpoint is damaged; delete it to resume from the one before",
        )
    })?;
    env.env.restore(&snapshot)?;
    Ok(())
}

/// The curve rows up to `iteration` (a resumed run drops the rows after its checkpoint), and the
/// wall time they had reached.
fn curves_until(path: &Path, iteration: u64) -> (Vec<String>, f64) {
    let Ok(text) = std::fs::read_to_string(path) else { return (Vec::new(), 0.0) };
    let rows: Vec<String> = text
        .lines()
        .skip(1)
        .filter(|line| line.split(',').next().and_then(|i| i.parse::<u64>().ok()).is_some_and(|i| i <= iteration))
        .map(|line| {
            // Rows of runs from before a column was added get it empty.
            let missing = CURVE_COLUMNS.len().saturating_sub(line.split(',').count());
            format!("{line}{}", ",".repeat(missing))
        })
        .collect();
    let wall = rows.last().and_then(|r| r.split(',').nth(2)).and_then(|w| w.parse().ok()).unwrap_or(0.0);
    (rows, wall)
}

/// The checkpoint `train --init-from PATH` starts from: PATH's pinned or newest one, whose networks
/// must be the sizes `ppo` asks for.
fn source_checkpoint(path: &Path, ppo: &PpoConfig) -> Result<InitFrom, Failure> {
    let source = Run::open(path)?;
    let (iteration, checkpoint) = source.checkpoint().ok_or_else(|| {
        Failure::new(
            format!("{} holds no checkpoint to start from", path.display()),
            "train it first, or name one of its checkpoints/iter_N folders",
        )
    })?;
    let state = TrainerState::read(&checkpoint)?;
    state.check_networks(ppo, &checkpoint).map_err(|e| {
        Failure::new(
            e.to_string(),
            "give --ppo-config the source's actor_hidden and critic_hidden (its ppo.toml has them)",
        )
    })?;
    let checkpoint = std::path::absolute(&checkpoint).unwrap_or(checkpoint);
    Ok(InitFrom { checkpoint, iteration, samples: state.samples })
}

/// A new run's folder and its own files (motion, configs), written once everything it needs has
/// loaded: a run that fails to start leaves nothing a later command would take for a run to resume.
fn write_new_run(run: &Run) -> Outcome {
    std::fs::create_dir_all(&run.dir)
        .map_err(|e| Failure::new(format!("cannot create {}: {e}", run.dir.display()), "choose another -o folder"))?;
    write_text(&run.dir.join(ENV_FILE), &run.env_config.to_toml())?;
    write_text(&run.dir.join(PPO_FILE), &run.ppo.to_toml())?;
    write_text(&run.dir.join(RUN_FILE), &serde_json::to_string_pretty(&run.spec).unwrap_or_default())
}

/// A branched run's curves begin with its source run's rows up to the branch point (when the
/// branch has none of its own yet), so its figures show the whole history.
fn branch_curves(checkpoint: &Path, iteration: u64, curves_path: &Path) -> Outcome {
    let Some((source_run, _)) = checkpoint_of_run(checkpoint) else { return Ok(()) };
    if curves_path.exists() {
        return Ok(());
    }
    let (rows, _) = curves_until(&source_run.join(CURVES_FILE), iteration);
    if rows.is_empty() { Ok(()) } else { write_curves(curves_path, &rows) }
}

fn eta(secs: f64) -> String {
    let secs = secs.max(0.0) as u64;
    if secs >= 3600 {
        format!("{}h{:02}m", secs / 3600, secs % 3600 / 60)
    } else {
        format!("{}m{:02}s", secs / 60, secs % 60)
    }
}

/// The variables that say how libtorch's idle OpenMP threads wait; libgomp reads them as it loads.
const OPENMP_WAIT_VARS: [&str; 2] = ["OMP_WAIT_POLICY", "GOMP_SPINCOUNT"];

/// A note for a run about to start on cores that other work already keeps busy (`busy` tasks
/// running besides this one on `cores`), unless the user has chosen how libtorch's threads wait.
/// By default they spin for a while after each network operation, holding a core the other runs'
/// threads need: a two-thread run beside a one-thread run made 2,115 samples/s together that way
/// and 3,132 with `OMP_WAIT_POLICY=PASSIVE` (docs/BENCHMARKS.md, learning).
fn shared_cores_note(busy: usize, cores: usize, threads: usize, wait_chosen: bool) -> Option<String> {
    if wait_chosen || busy + threads <= cores {
        return None;
    }
    Some(format!(
        "{busy} other task{} running on the machine's {cores} cores and this run adds {threads} thread{}; runs \
         that share cores go faster when each is started with OMP_WAIT_POLICY=PASSIVE (docs/BENCHMARKS.md, learning)",
        if busy == 1 { " is" } else { "s are" },
        if threads == 1 { "" } else { "s" }
    ))
}

/// Tasks running now and the cores, as `/proc/stat` counts them (`procs_running`, the `cpuN` lines).
fn running_and_cores(stat: &str) -> Option<(usize, usize)> {
    let running = stat.lines().find_map(|line| line.strip_prefix("procs_running "))?.trim().parse().ok()?;
    let is_core = |line: &str| line.strip_prefix("cpu").is_some_and(|n| n.starts_with(|c: char| c.is_ascii_digit()));
    Some((running, stat.lines().filter(|line| is_core(line)).count()))
}

/// Tasks running besides this one, and the cores: the whole machine's as `/proc/stat` has them
/// (also from inside a container). The median of five readings, since one also counts the reader
/// and whatever was starting that instant.
fn busy_cores() -> Option<(usize, usize)> {
    let mut readings = Vec::new();
    for _ in 0..5 {
        readings.push(running_and_cores(&std::fs::read_to_string("/proc/stat").ok()?)?);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let cores = readings[0].1;
    let mut busy: Vec<usize> = readings.iter().map(|&(running, _)| running.saturating_sub(1)).collect();
    busy.sort_unstable();
    Some((busy[busy.len() / 2], cores))
}

pub fn run(args: &TrainArgs<'_>) -> Outcome {
    if args.envs == 0 || args.checkpoint_every == 0 {
        return Err(Failure::new("--envs and --checkpoint-every must be at least 1", "e.g. `--envs 64`"));
    }
    let threads = crate::policy_run::use_threads(args.threads)?;

    let motion_path = std::path::absolute(args.motion).unwrap_or_else(|_| args.motion.to_owned());
    let motion_sha256 = sha256_file(&motion_path)?;
    if let Some((run, iteration)) = checkpoint_of_run(args.output) {
        return Err(Failure::new(
            format!(
                "{} is the checkpoint of iteration {iteration} of the run {}",
                args.output.display(),
                run.display()
            ),
            format!("to resume the run, train with -o {}", run.display()),
        ));
    }
    let resuming = args.output.join(RUN_FILE).is_file();
    let run = if resuming {
        let run = Run::open(args.output)?;
        if run.spec.motion_sha256 != motion_sha256 {
            return Err(Failure::new(
                format!(
                    "{} was trained on {} (SHA-256 {}…), not on this motion",
                    args.output.display(),
                    run.spec.motion.display(),
                    &run.spec.motion_sha256[..12]
                ),
                "train into a new folder (-o), or pass the run's own motion to resume it",
            ));
        }
        if args.env_config.is_some() || args.ppo_config.is_some() || args.init_from.is_some() {
            eprintln!("note: resuming {}; its own env.toml, ppo.toml and starting point apply", args.output.display());
        }
        run
    } else {
        let env_config = env_config_file(args.env_config)?;
        let ppo = ppo_config_file(args.ppo_config)?;
        let init_from = args.init_from.map(|path| source_checkpoint(path, &ppo)).transpose()?;
        let spec = RunSpec {
            motion: motion_path.clone(),
            motion_sha256,
            robot: args.read.robot.clone(),
            input_fps: args.read.input_fps,
            envs: args.envs,
            init_from,
        };
        Run { dir: args.output.to_owned(), spec, env_config, ppo, pinned: None }
    };

    let (robot, motion, clips) = load_motion(&motion_path, &run.read_args())?;
    let reference = Arc::new(TrackingReference::new(&robot, &motion, &clips, control_fps(&robot, &run.env_config)?)?);
    let mut env = tracking_env(&robot, reference.clone(), run.env_config.clone(), run.spec.envs)?;
    let mut trainer = new_trainer(&env, run.ppo.clone());
    let mut start_iteration = 0;
    let mut branched_from = None;
    if let Some((iteration, checkpoint)) = latest_checkpoint(&run.dir) {
        trainer.resume(&checkpoint)?;
        restore_environment(&mut env, &checkpoint)?;
        start_iteration = iteration;
    } else if let Some(from) = &run.spec.init_from {
        trainer.start_from(&from.checkpoint)?;
        start_iteration = from.iteration;
        branched_from = Some(from);
    }
    if !resuming {
        write_new_run(&run)?;
    }
    if let Some(from) = branched_from {
        branch_curves(&from.checkpoint, from.iteration, &run.dir.join(CURVES_FILE))?;
        println!(
            "starting from {} (iteration {}, {} samples) under this run's env.toml and ppo.toml; its episodes start afresh",
            from.checkpoint.display(),
            from.iteration,
            from.samples
        );
    }
    let target = args.iterations.unwrap_or(if args.budget_mins.is_some() { u64::MAX } else { 1000 });
    let steps_per_iteration = run.spec.envs * trainer.config().steps_per_env;
    println!(
        "training {} on {} ({} frames, {:.1} s at {} fps, {} clip{}): {} instances × {} steps per iteration, {} thread{}, \
         actor {} / critic {} observations, {} actions",
        robot.name(),
        motion_path.display(),
        reference.frames(),
        reference.frames() as f64 / reference.fps().get(),
        reference.fps(),
        reference.clips().len(),
        if reference.clips().len() == 1 { "" } else { "s" },
        run.spec.envs,
        trainer.config().steps_per_env,
        threads,
        if threads == 1 { "" } else { "s" },
        env.actor_dim(),
        env.critic_dim(),
        env.action_dim()
    );
    if start_iteration > 0 {
        println!("resuming from iteration {start_iteration} ({} samples)", trainer.state.samples);
    }
    if start_iteration >= target {
        // Runs from before the figures were drawn get them now.
        write_training_figures(&run.dir)?;
        println!("already at iteration {start_iteration}; raise --iterations to train further");
        return Ok(());
    }
    let wait_chosen = OPENMP_WAIT_VARS.iter().any(|var| std::env::var_os(var).is_some());
    if let Some(note) = busy_cores().and_then(|(busy, cores)| shared_cores_note(busy, cores, threads, wait_chosen)) {
        eprintln!("note: {note}");
    }

    let curves_path = run.dir.join(CURVES_FILE);
    let (mut rows, mut wall_secs) = curves_until(&curves_path, start_iteration);
    INTERRUPTED.store(false, Ordering::SeqCst);
    // SAFETY: the handler only touches an atomic (and `_exit` on a second signal).
    unsafe {
        libc::signal(libc::SIGINT, on_interrupt as *const () as libc::sighandler_t);
    }
    let started = Instant::now();
    let budget = args.budget_mins.map(|m| m * 60.0);
    let mut last_saved = start_iteration;
    loop {
        let stats = trainer.iterate(&mut env);
        let secs = (stats.env_time + stats.policy_time + stats.update_time).as_secs_f64();
        wall_secs += secs;
        rows.push(curve_row(&stats, wall_secs, steps_per_iteration));
        let done_by_count = stats.iteration >= target;
        let elapsed = started.elapsed().as_secs_f64();
        let done_by_budget = budget.is_some_and(|b| elapsed >= b);
        let interrupted = INTERRUPTED.load(Ordering::SeqCst);
        let remaining = match budget {
            Some(b) => (b - elapsed).max(0.0),
            None => secs * (target - stats.iteration) as f64,
        };
        let metric = |name: &str| stats.metric(name).unwrap_or(f64::NAN);
        eprintln!(
            "iter {:>5}{}  reward/step {:.4}  episode {:>4.0} steps, {:>3.0} % failed  body err {:.3} m  joint err {:.3} rad  \
             lr {:.1e} (≤ {:.1e})  std {:.2}  {:>6.0} steps/s  eta {}",
            stats.iteration,
            if target == u64::MAX { String::new() } else { format!("/{target}") },
            stats.mean_step_reward,
            stats.mean_episode_length.unwrap_or(f64::NAN),
            100.0 * stats.terminated_fraction.unwrap_or(f64::NAN),
            metric("body_pos_error_m"),
            metric("joint_pos_error_rad"),
            stats.learning_rate,
            stats.learning_rate_max,
            stats.mean_action_std,
            stats.steps_per_sec(steps_per_iteration),
            eta(remaining)
        );
        let stop = done_by_count || done_by_budget || interrupted;
        write_curves(&curves_path, &rows)?;
        let stopped = stop.then_some(if interrupted {
            "interrupted"
        } else if done_by_count {
            "reached --iterations"
        } else {
            "budget spent"
        });
        if stop || stats.iteration.is_multiple_of(args.checkpoint_every) {
            save(&trainer, &env, &run.dir, stats.iteration, args.keep_every, stopped)?;
            write_training_figures(&run.dir)?;
            last_saved = stats.iteration;
        }
        if let Some(why) = stopped {
            println!(
                "stopped at iteration {} ({why}): {} samples, {:.1} min this run; checkpoint {}",
                stats.iteration,
                stats.samples,
                elapsed / 60.0,
                checkpoint_dir(&run.dir, last_saved).display()
            );
            if interrupted {
                return Err(Failure::new("interrupted", "run the same command again to resume"));
            }
            return Ok(());
        }
    }
}

fn write_curves(path: &Path, rows: &[String]) -> Outcome {
    let mut text = CURVE_COLUMNS.join(",");
    text.push('\n');
    for row in rows {
        text.push_str(row);
        text.push('\n');
    }
    write_text(path, &text)
}

/// The environments' state beside the learner's in each checkpoint, so a resumed run continues
/// the episodes in progress and matches an uninterrupted one bit for bit.
const ENV_STATE_FILE: &str = "env.json";

/// Beside a checkpoint a run stopped on: why it stopped. With `--keep-every`, such a checkpoint
/// outlives the pruning, so the end of every run (evaluated, perhaps, before a resume) stays.
const STOPPED_FILE: &str = "stopped.txt";

/// A checkpoint (marked as where the run stopped, and why, when `stopped` says so), then the
/// older ones pruned: but, when `keep_every` is not 0, those on a multiple of it and those a run
/// stopped on.
fn save(
    trainer: &Trainer<TchActorCritic>,
    env: &TrackingTask,
    run: &Path,
    iteration: u64,
    keep_every: u64,
    stopped: Option<&str>,
) -> Outcome {
    let state = serde_json::to_vec(&env.env.snapshot()).map_err(|e| Failure::new(e.to_string(), ""))?;
    // The mark goes in with the checkpoint's own files, so it is there exactly when the checkpoint is.
    let mark = stopped.map(|why| format!("a run stopped here: {why}\n"));
    let mut files: Vec<(&str, &[u8])> = vec![(ENV_STATE_FILE, &state)];
    files.extend(mark.as_deref().map(|mark| (STOPPED_FILE, mark.as_bytes())));
    trainer.save_with(&checkpoint_dir(run, iteration), &files)?;
    let all = checkpoints(run);
    for (old_iteration, old) in all.iter().take(all.len().saturating_sub(1 + KEEP_OLDER_CHECKPOINTS)) {
        let kept = keep_every > 0 && (old_iteration.is_multiple_of(keep_every) || old.join(STOPPED_FILE).is_file());
        if !kept {
            let _ = std::fs::remove_dir_all(old);
        }
    }
    let _ = std::io::stdout().flush();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{running_and_cores, shared_cores_note};

    #[test]
    fn proc_stat_gives_the_running_tasks_and_the_cores() {
        let stat = "cpu  2255 34 2290 22625563 6290 127 456 0 0 0\ncpu0 1132 34 1441 11311718 3675 127 438 0 0 0\n\
                    cpu1 1123 0 849 11313845 2614 0 18 0 0 0\nintr 114930548 113199788 3\nctxt 1990473\n\
                    btime 1062191376\nprocesses 2915\nprocs_running 3\nprocs_blocked 0\n";
        assert_eq!(running_and_cores(stat), Some((3, 2)));
        assert_eq!(running_and_cores("cpu0 1 2 3\n"), None);
    }

    #[test]
    fn a_run_on_busy_cores_is_told_how_to_let_the_threads_sleep() {
        // A two-thread run started beside a one-thread run on two cores.
        let note = shared_cores_note(1, 2, 2, false).expect("a note");
        assert!(
            note.starts_with("1 other task is running on the machine's 2 cores and this run adds 2 threads;"),
            "{note}"
        );
        assert!(note.contains("OMP_WAIT_POLICY=PASSIVE"), "{note}");
        // A one-thread run joining a two-thread one.
        let note = shared_cores_note(2, 2, 1, false).expect("a note");
        assert!(
            note.starts_with("2 other tasks are running on the machine's 2 cores and this run adds 1 thread;"),
            "{note}"
        );
    }

    #[test]
    fn no_note_on_free_cores_or_once_the_wait_is_chosen() {
        assert_eq!(shared_cores_note(0, 2, 2, false), None);
        // A one-thread run beside another one-thread run: each has its core.
        assert_eq!(shared_cores_note(1, 2, 1, false), None);
        assert_eq!(shared_cores_note(6, 16, 8, false), None);
        assert_eq!(shared_cores_note(1, 2, 2, true), None);
    }
}
