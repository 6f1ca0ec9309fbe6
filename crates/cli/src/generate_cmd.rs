//! `understudy generate` and `understudy jobs`: videos of a task from a prompt, many variations,
//! through any backend, resumable; and what a job folder holds and costs.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use understudy_generate::job::{Job, JobState, VideoParams};
use understudy_generate::runner::{Event, run};
use understudy_generate::tasks::{TaskSpec, load_tasks, plan_jobs};
use understudy_generate::{BackendKind, GenerateConfig, GenerateError, JobStore, Prompts, read_jobs, video_check};

use crate::failure::{Failure, Outcome};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendArg {
    /// Veo on the Gemini API (`GEMINI_API_KEY`).
    Veo,
    /// Veo on Vertex AI (`VERTEX_ACCESS_TOKEN`, `GOOGLE_CLOUD_PROJECT`).
    Vertex,
    /// A ComfyUI server running Wan 2.x (or your workflow).
    Comfyui,
    /// A folder of existing videos (`--endpoint DIR`).
    Folder,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// What the person does, e.g. "a person picks up a box and puts it on a table".
    #[arg(required_unless_present_any = ["tasks", "dump_prompts"], conflicts_with = "tasks")]
    prompt: Option<String>,
    /// Many tasks: a TOML of [[task]] entries (prompt, and optional name, variations, duration_secs,
    /// aspect_ratio, resolution).
    #[arg(long)]
    tasks: Option<PathBuf>,
    /// Videos per task, each with a different person, style, tempo and camera side.
    #[arg(long, default_value_t = 10)]
    variations: u32,
    #[arg(long, value_enum, default_value_t = BackendArg::Veo)]
    backend: BackendArg,
    /// Job folder: jobs/*.json and TASK/vNN-ID.mp4. Re-running the same command resumes.
    #[arg(short, long, required_unless_present = "dump_prompts")]
    output: Option<PathBuf>,
    /// Base URL of the backend's API (a proxy, a local server), or the folder for --backend folder.
    #[arg(long)]
    endpoint: Option<String>,
    /// Model name (default: the backend's, e.g. veo-3.0-generate-001).
    #[arg(long)]
    model: Option<String>,
    #[arg(long, default_value_t = 8)]
    duration_secs: u32,
    #[arg(long, default_value = "16:9")]
    aspect_ratio: String,
    #[arg(long, default_value = "720p")]
    resolution: String,
    /// Generation config TOML: [veo], [vertex], [comfyui], [folder], [run] (default:
    /// $UNDERSTUDY_GENERATE_CONFIG, else ~/.config/understudy/generate.toml when it exists).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Prompts file (instruction template, negative prompt, variation lists, rewording).
    #[arg(long)]
    prompts: Option<PathBuf>,
    /// Print the built-in prompts file and exit (a start for --prompts).
    #[arg(long)]
    dump_prompts: bool,
    /// Show the jobs and their prompts without sending anything.
    #[arg(long)]
    dry_run: bool,
    /// Try failed jobs again (their operation is polled again when known, so nothing is paid twice).
    #[arg(long)]
    retry_failed: bool,
}

impl From<GenerateError> for Failure {
    fn from(e: GenerateError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}

impl BackendArg {
    pub fn kind(self) -> BackendKind {
        match self {
            Self::Veo => BackendKind::Veo,
            Self::Vertex => BackendKind::Vertex,
            Self::Comfyui => BackendKind::ComfyUi,
            Self::Folder => BackendKind::Folder,
        }
    }
}

/// The generation config: `explicit`, else `$UNDERSTUDY_GENERATE_CONFIG`, else
/// `~/.config/understudy/generate.toml` when it exists, else the defaults.
pub fn load_config(explicit: Option<&Path>) -> Result<GenerateConfig, Failure> {
    Ok(match config_path(explicit) {
        Some(path) => GenerateConfig::load(&path)?,
        None => GenerateConfig::default(),
    })
}

/// An environment variable that is set to something (credentials, project ids).
pub fn env_var(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.trim().is_empty())
}

fn config_path(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(path) = explicit {
        return Some(path.to_path_buf());
    }
    if let Some(path) = std::env::var_os("UNDERSTUDY_GENERATE_CONFIG") {
        return Some(PathBuf::from(path));
    }
    let home = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(home.join("understudy/generate.toml")).filter(|p| p.is_file())
}

pub fn generate(args: &GenerateArgs) -> Outcome {
    if args.dump_prompts {
        print!("{}", understudy_generate::prompt::BUILT_IN_PROMPTS);
        return Ok(());
    }
    let Some(output) = args.output.as_deref() else {
        return Err(Failure::new("no job folder", "pass -o DIR"));
    };
    let config = load_config(args.config.as_deref())?;
    let prompts = match &args.prompts {
        Some(path) => Prompts::load(path)?,
        None => Prompts::built_in(),
    };
    let tasks = match (&args.tasks, &args.prompt) {
        (Some(path), _) => load_tasks(path)?,
        (None, Some(prompt)) if !prompt.trim().is_empty() => vec![TaskSpec {
            name: None,
            prompt: prompt.clone(),
            variations: None,
            duration_secs: None,
            aspect_ratio: None,
            resolution: None,
        }],
        _ => return Err(Failure::new("the prompt is empty", "say what the person does, e.g. \"a person waves\"")),
    };
    if args.variations == 0 {
        return Err(Failure::new("--variations 0 asks for nothing", "ask for 1 or more"));
    }
    let kind = args.backend.kind();
    let mut config = config;
    if let Some(model) = &args.model {
        config.veo.model = model.clone();
        config.vertex.model = model.clone();
        config.comfyui.model = model.clone();
    }
    let defaults = VideoParams {
        duration_secs: args.duration_secs,
        aspect_ratio: args.aspect_ratio.clone(),
        resolution: args.resolution.clone(),
    };
    let backend = if args.dry_run && kind != BackendKind::Folder {
        None
    } else {
        Some(config.backend(kind, args.endpoint.as_deref(), &env_var)?)
    };
    let (backend_name, model) = match &backend {
        Some(b) => (b.name(), b.model().to_string()),
        None => dry_run_identity(kind, &config),
    };
    let planned =
        plan_jobs(&tasks, args.variations, &defaults, &prompts, config.run.safety_rewordings, backend_name, &model);
    if args.dry_run {
        for job in &planned {
            println!("{} v{:02} [{}]\n  {}\n", job.task, job.variation, job.id, job.prompt);
        }
        println!("{} jobs, nothing sent", planned.len());
        return Ok(());
    }
    let Some(backend) = backend else { unreachable!("only a dry run has no backend") };
    let total = planned.len();
    let (summary, _) = run_batch(output, backend.as_ref(), planned, &config, args.retry_failed)?;
    if summary.all_done() {
        Ok(())
    } else {
        Err(Failure::new(
            format!("{} of {total} jobs did not finish", summary.blocked + summary.failed + summary.unfinished),
            format!(
                "`understudy jobs {}` shows why; re-run the same command to resume (add --retry-failed to try failed jobs again)",
                output.display()
            ),
        ))
    }
}

/// Sends `planned` through `backend` into the job folder `output` (resuming what it already
/// holds), with progress on stderr; returns how it went and every job the folder holds.
pub fn run_batch(
    output: &Path,
    backend: &dyn understudy_generate::backend::Backend,
    planned: Vec<Job>,
    config: &GenerateConfig,
    retry_failed: bool,
) -> Result<(understudy_generate::runner::RunSummary, Vec<Job>), Failure> {
    for job in &planned {
        backend.check(job).map_err(|m| {
            Failure::new(
                format!("{} v{:02}: {m}", job.task, job.variation),
                "change --duration-secs, --aspect-ratio or --resolution",
            )
        })?;
    }
    if config.run.decode_check && !video_check::ffprobe_available() {
        return Err(Failure::new(
            "ffprobe is not installed, so downloaded videos cannot be checked",
            "install ffmpeg (`apt-get install ffmpeg`), or set decode_check = false in [run]",
        ));
    }
    let store = JobStore::open(output)?;
    let jobs = store.adopt(planned)?;
    let total = jobs.len();
    let already = jobs.iter().filter(|j| j.state == JobState::Done).count();
    let waiting = jobs.iter().filter(|j| j.state == JobState::Submitted).count();
    eprintln!(
        "{total} jobs on {} ({}): {already} done, {waiting} submitted earlier (polled, not paid again), {} to submit",
        backend.name(),
        backend.model(),
        jobs.iter().filter(|j| j.state == JobState::Pending).count()
    );
    let options = config.run.options(retry_failed);
    let on_event = |event: &Event| eprintln!("{}", describe(event));
    let summary = run(&store, backend, jobs, &options, &on_event)?;
    let jobs = read_jobs(output)?;
    let cost: f64 = jobs.iter().map(|j| j.charged_secs).sum::<f64>() * backend.price_per_second_usd();
    eprintln!(
        "{} done, {} blocked, {} failed, {} still running; {} submissions this run; charged so far ≈ ${cost:.2}",
        summary.done, summary.blocked, summary.failed, summary.unfinished, summary.submissions
    );
    Ok((summary, jobs))
}

/// The backend and model a dry run plans for, without credentials.
fn dry_run_identity(kind: BackendKind, config: &GenerateConfig) -> (&'static str, String) {
    match kind {
        BackendKind::Veo => ("veo", config.veo.model.clone()),
        BackendKind::Vertex => ("vertex", config.vertex.model.clone()),
        BackendKind::ComfyUi => ("comfyui", config.comfyui.model.clone()),
        BackendKind::Folder => ("folder", "existing videos".into()),
    }
}

fn label(job: &Job) -> String {
    format!("{} v{:02}", job.task, job.variation)
}

fn describe(event: &Event) -> String {
    match event {
        Event::Submitted { job } => format!("{}: submitted ({})", label(job), job.operation.as_deref().unwrap_or("")),
        Event::Retrying { job, wait, message } => {
            format!("{}: {message}; trying again in {:.1} s", label(job), wait.as_secs_f64())
        }
        Event::Reworded { job, reasons } => {
            format!("{}: refused by the safety filter ({}); trying a reworded prompt", label(job), reasons.join("; "))
        }
        Event::Resubmitting { job, message } => format!("{}: {message}; submitting again", label(job)),
        Event::Done { job } => {
            let info = job.info.as_ref();
            format!(
                "{}: done → {} ({})",
                label(job),
                job.output.as_deref().unwrap_or(""),
                info.map(|i| format!("{}×{}, {} frames at {:.0} fps, {}", i.width, i.height, i.frames, i.fps, i.codec))
                    .unwrap_or_default()
            )
        }
        Event::Blocked { job } => format!("{}: blocked: {}", label(job), job.error.as_deref().unwrap_or("")),
        Event::Failed { job } => format!("{}: failed: {}", label(job), job.error.as_deref().unwrap_or("")),
        Event::Unfinished { job } => format!("{}: {}", label(job), job.error.as_deref().unwrap_or("still running")),
    }
}

pub fn jobs(dir: &Path, config: Option<&Path>, json: bool) -> Outcome {
    let config = load_config(config)?;
    let jobs = read_jobs(dir)?;
    let count = |state: JobState| jobs.iter().filter(|j| j.state == state).count();
    let spent: f64 = jobs.iter().map(|j| j.charged_secs * config.price_per_second_usd(&j.backend)).sum();
    let to_go: f64 = jobs
        .iter()
        .filter(|j| matches!(j.state, JobState::Pending))
        .map(|j| f64::from(j.params.duration_secs) * config.price_per_second_usd(&j.backend))
        .sum();
    if json {
        let report = serde_json::json!({
            "jobs": jobs.len(),
            "done": count(JobState::Done),
            "pending": count(JobState::Pending),
            "submitted": count(JobState::Submitted),
            "blocked": count(JobState::Blocked),
            "failed": count(JobState::Failed),
            "charged_usd": (spent * 100.0).round() / 100.0,
            "to_go_usd": (to_go * 100.0).round() / 100.0,
            "list": jobs.iter().map(|j| serde_json::json!({
                "id": j.id, "task": j.task, "variation": j.variation, "backend": j.backend, "state": j.state,
                "attempts": j.attempts.len(), "output": j.output, "error": j.error,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&report).map_err(|e| Failure::new(e.to_string(), ""))?);
        return Ok(());
    }
    println!("{:<40} {:>3}  {:<9} {:>8}  video or reason", "task", "var", "state", "attempts");
    for job in &jobs {
        let state = format!("{:?}", job.state).to_lowercase();
        let detail = match job.state {
            JobState::Done => job.output.clone().unwrap_or_default(),
            _ => job.error.clone().unwrap_or_default(),
        };
        println!("{:<40} {:>3}  {:<9} {:>8}  {detail}", job.task, job.variation, state, job.attempts.len());
    }
    println!(
        "\n{} jobs: {} done, {} pending, {} submitted, {} blocked, {} failed; charged ≈ ${spent:.2}, still to pay ≈ ${to_go:.2}",
        jobs.len(),
        count(JobState::Done),
        count(JobState::Pending),
        count(JobState::Submitted),
        count(JobState::Blocked),
        count(JobState::Failed)
    );
    Ok(())
}
