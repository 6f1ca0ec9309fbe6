//! Drives jobs to the end: submit (rate-limited), poll, download, check, save — each job on one of
//! `max_concurrent` workers, every state change written to its job file before the next request.
//!
//! What a re-run does with each state: `Pending` is submitted; `Submitted` is polled, never sent
//! again; `Done`, `Blocked` and `Failed` are left alone (`retry_failed` puts failed jobs back:
//! polled again when their operation is known, submitted again when it never produced a video).
//! The one window in which a video can be paid for twice is a kill between the backend accepting a
//! submission and its answer reaching the job file (one round trip).

use std::fs::File;
use std::io::BufWriter;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::backend::{Backend, BackendError, Poll};
use crate::error::Result;
use crate::job::{Attempt, Job, JobState, VideoSource};
use crate::secret::{Secret, redact};
use crate::store::{JobStore, temporary_beside};
use crate::video_check::{CheckOptions, check_video};

/// How the runner waits, retries and checks (the `[run]` section of the generation config).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Between polls of one operation (the Gemini SDK waits 10 s).
    pub poll_interval: Duration,
    /// How long one run keeps polling an operation before leaving it for the next run.
    pub operation_timeout: Duration,
    /// Tries after the first for one request that fails retryably (429, 5xx, timeouts, cut downloads).
    pub max_retries: u32,
    /// Backoff before retry k is `backoff_initial · 2^k`, at most `backoff_max` (or the server's
    /// `Retry-After`, capped the same way).
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
    /// Operations that ended in an error (not charged) are submitted again this many times.
    pub failed_operation_retries: usize,
    pub check: CheckOptions,
    pub retry_failed: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            poll_interval: Duration::from_secs(10),
            operation_timeout: Duration::from_secs(30 * 60),
            max_retries: 6,
            backoff_initial: Duration::from_secs(2),
            backoff_max: Duration::from_secs(120),
            failed_operation_retries: 1,
            check: CheckOptions { min_bytes: 10_000, decode: true },
            retry_failed: false,
        }
    }
}

/// What happened, for progress output.
#[derive(Debug)]
pub enum Event<'a> {
    Submitted {
        job: &'a Job,
    },
    Retrying {
        job: &'a Job,
        wait: Duration,
        message: &'a str,
    },
    Reworded {
        job: &'a Job,
        reasons: &'a [String],
    },
    Resubmitting {
        job: &'a Job,
        message: &'a str,
    },
    Done {
        job: &'a Job,
    },
    Blocked {
        job: &'a Job,
    },
    Failed {
        job: &'a Job,
    },
    /// Still running at the operation timeout; the next run polls it again.
    Unfinished {
        job: &'a Job,
    },
}

/// How a run went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    pub done: usize,
    pub blocked: usize,
    pub failed: usize,
    pub unfinished: usize,
    /// Submissions this run made (each one a video paid for, unless refused or failed).
    pub submissions: usize,
}

impl RunSummary {
    pub fn all_done(&self) -> bool {
        self.blocked + self.failed + self.unfinished == 0
    }
}

/// Drives `jobs` (already in `store`) with `backend` until each is done, blocked, failed or left
/// unfinished at the operation timeout.
pub fn run(
    store: &JobStore,
    backend: &dyn Backend,
    jobs: Vec<Job>,
    options: &RunOptions,
    on_event: &(dyn Fn(&Event) + Sync),
) -> Result<RunSummary> {
    let limits = backend.limits();
    let runner = Runner {
        store,
        backend,
        options,
        on_event,
        secrets: backend.secrets(),
        limiter: RateLimiter::new(limits.requests_per_minute),
        submissions: AtomicUsize::new(0),
    };
    let queue = Mutex::new(jobs.into_iter());
    let finished: Mutex<Vec<Job>> = Mutex::new(Vec::new());
    let failure: Mutex<Option<crate::error::GenerateError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..limits.max_concurrent.max(1) {
            scope.spawn(|| {
                loop {
                    let next = queue.lock().map(|mut q| q.next()).unwrap_or(None);
                    let Some(job) = next else { break };
                    match runner.drive(job) {
                        Ok(job) => finished.lock().map(|mut f| f.push(job)).unwrap_or(()),
                        Err(e) => {
                            if let Ok(mut slot) = failure.lock() {
                                slot.get_or_insert(e);
                            }
                            break;
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut summary = RunSummary { submissions: runner.submissions.load(Ordering::Relaxed), ..Default::default() };
    for job in finished.into_inner().unwrap_or_default() {
        match job.state {
            JobState::Done => summary.done += 1,
            JobState::Blocked => summary.blocked += 1,
            JobState::Failed => summary.failed += 1,
            JobState::Pending | JobState::Submitted => summary.unfinished += 1,
        }
    }
    Ok(summary)
}

struct Runner<'a> {
    store: &'a JobStore,
    backend: &'a dyn Backend,
    options: &'a RunOptions,
    on_event: &'a (dyn Fn(&Event) + Sync),
    secrets: Vec<Secret>,
    limiter: RateLimiter,
    submissions: AtomicUsize,
}

/// How one pass over a submitted job ended.
enum Step {
    /// Its state changed (submitted again after a refusal, finished): look at it again.
    Again,
    /// Nothing more this run.
    Stop,
}

impl Runner<'_> {
    fn drive(&self, mut job: Job) -> Result<Job> {
        if self.options.retry_failed && job.state == JobState::Failed {
            job.state = if job.operation.is_some() { JobState::Submitted } else { JobState::Pending };
            job.error = None;
            self.store.save(&job)?;
        }
        loop {
            let step = match job.state {
                JobState::Done | JobState::Blocked | JobState::Failed => return Ok(job),
                JobState::Pending => self.submit(&mut job)?,
                JobState::Submitted => self.follow(&mut job)?,
            };
            if let Step::Stop = step {
                return Ok(job);
            }
        }
    }

    fn submit(&self, job: &mut Job) -> Result<Step> {
        if let Err(message) = self.backend.check(job) {
            return self.fail(job, message);
        }
        self.limiter.wait();
        let prompt = job.prompt.clone();
        match self.with_retries(job, |b| b.submit(job, &prompt)) {
            Ok(operation) => {
                self.submissions.fetch_add(1, Ordering::Relaxed);
                job.attempts.push(Attempt {
                    prompt,
                    operation: operation.clone(),
                    submitted_unix_secs: unix_secs(),
                    outcome: "running".into(),
                });
                job.operation = Some(operation);
                job.state = JobState::Submitted;
                job.error = None;
                self.store.save(job)?;
                (self.on_event)(&Event::Submitted { job });
                Ok(Step::Again)
            }
            Err(e) => self.fail(job, e.message().to_string()),
        }
    }

    /// Polls the job's operation until it ends or the operation timeout passes, then acts on it.
    fn follow(&self, job: &mut Job) -> Result<Step> {
        let Some(operation) = job.operation.clone() else {
            job.state = JobState::Pending;
            return Ok(Step::Again);
        };
        let deadline = Instant::now() + self.options.operation_timeout;
        let outcome = loop {
            match self.with_retries(job, |b| b.poll(&operation)) {
                Ok(Poll::Running) if Instant::now() >= deadline => {
                    let waited = self.options.operation_timeout.as_secs_f64();
                    job.error = Some(format!("still running after {waited:.0} s; re-run to keep polling it"));
                    self.set_outcome(job, &format!("not finished after {waited:.0} s"));
                    self.store.save(job)?;
                    (self.on_event)(&Event::Unfinished { job });
                    return Ok(Step::Stop);
                }
                Ok(Poll::Running) => std::thread::sleep(self.options.poll_interval),
                Ok(outcome) => break outcome,
                Err(e) => return self.fail(job, e.message().to_string()),
            }
        };
        match outcome {
            Poll::Running => Ok(Step::Again),
            Poll::Done(videos) => {
                if job.attempts.last().is_none_or(|a| a.outcome != "done") {
                    job.charged_secs += f64::from(job.params.duration_secs);
                }
                self.set_outcome(job, "done");
                self.fetch(job, videos)
            }
            Poll::Blocked { reasons } => {
                let reasons_text = if reasons.is_empty() { "no reason given".to_string() } else { reasons.join("; ") };
                self.set_outcome(job, &format!("blocked: {reasons_text}"));
                job.operation = None;
                let used = job.blocked_attempts() - 1;
                match job.rewordings.get(used).cloned() {
                    Some(reworded) => {
                        job.prompt = reworded;
                        job.state = JobState::Pending;
                        job.error = Some(format!("refused by the safety filter ({reasons_text}); reworded"));
                        self.store.save(job)?;
                        (self.on_event)(&Event::Reworded { job, reasons: &reasons });
                        Ok(Step::Again)
                    }
                    None => {
                        job.state = JobState::Blocked;
                        job.error = Some(format!(
                            "refused by the safety filter {} times ({reasons_text})",
                            job.blocked_attempts()
                        ));
                        self.store.save(job)?;
                        (self.on_event)(&Event::Blocked { job });
                        Ok(Step::Stop)
                    }
                }
            }
            Poll::Failed { message } => {
                let message = redact(&message, &self.secrets);
                self.set_outcome(job, &format!("failed: {message}"));
                job.operation = None;
                if job.failed_operations() <= self.options.failed_operation_retries {
                    job.state = JobState::Pending;
                    job.error = Some(message.clone());
                    self.store.save(job)?;
                    (self.on_event)(&Event::Resubmitting { job, message: &message });
                    Ok(Step::Again)
                } else {
                    self.fail(job, message)
                }
            }
        }
    }

    /// Downloads the first video into `TASK/vNN-ID.EXT`, checks it, and only then marks the job done.
    fn fetch(&self, job: &mut Job, videos: Vec<VideoSource>) -> Result<Step> {
        let Some(source) = videos.into_iter().next() else {
            return self.fail(job, "the operation listed no video".into());
        };
        job.video = match &source {
            VideoSource::Inline { .. } => None,
            stored => Some(stored.clone()),
        };
        self.store.save(job)?;
        let relative = job.output_path(source.extension());
        let path = self.store.root().join(&relative);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| crate::error::GenerateError::store(dir, e))?;
        }
        let partial = temporary_beside(&path);
        let check = self.options.check;
        let fetched = self.with_retries(job, |backend| {
            let file =
                File::create(&partial).map_err(|e| BackendError::fatal(format!("{}: {e}", partial.display())))?;
            let mut out = BufWriter::new(file);
            backend.download(&source, &mut out)?;
            let file = out.into_inner().map_err(|e| BackendError::fatal(format!("{}: {e}", partial.display())))?;
            file.sync_all().map_err(|e| BackendError::fatal(format!("{}: {e}", partial.display())))?;
            check_video(&partial, check)
                .map_err(|m| BackendError::retryable(format!("the downloaded file is not a whole video: {m}")))
        });
        match fetched {
            Ok(info) => {
                std::fs::rename(&partial, &path).map_err(|e| crate::error::GenerateError::store(&path, e))?;
                job.output = Some(relative);
                job.info = Some(info);
                job.state = JobState::Done;
                job.error = None;
                self.store.save(job)?;
                (self.on_event)(&Event::Done { job });
                Ok(Step::Stop)
            }
            Err(e) => {
                let _ = std::fs::remove_file(&partial);
                self.fail(job, e.message().to_string())
            }
        }
    }

    fn fail(&self, job: &mut Job, message: String) -> Result<Step> {
        job.state = JobState::Failed;
        job.error = Some(redact(&message, &self.secrets));
        self.store.save(job)?;
        (self.on_event)(&Event::Failed { job });
        Ok(Step::Stop)
    }

    fn set_outcome(&self, job: &mut Job, outcome: &str) {
        if let Some(last) = job.attempts.last_mut() {
            last.outcome = redact(outcome, &self.secrets);
        }
    }

    /// Calls `request` until it succeeds, fails fatally, or has failed retryably
    /// `1 + max_retries` times, with exponential backoff between tries.
    fn with_retries<T>(
        &self,
        job: &Job,
        mut request: impl FnMut(&dyn Backend) -> Result<T, BackendError>,
    ) -> Result<T, BackendError> {
        let mut retry = 0;
        loop {
            match request(self.backend) {
                Ok(value) => return Ok(value),
                Err(BackendError::Retryable { message, retry_after }) if retry < self.options.max_retries => {
                    let backoff = self.options.backoff_initial.saturating_mul(1 << retry.min(20));
                    let wait = retry_after.unwrap_or(backoff).min(self.options.backoff_max);
                    let message = redact(&message, &self.secrets);
                    (self.on_event)(&Event::Retrying { job, wait, message: &message });
                    std::thread::sleep(wait);
                    retry += 1;
                }
                Err(BackendError::Retryable { message, .. }) => {
                    return Err(BackendError::fatal(format!("{message} (gave up after {} tries)", retry + 1)));
                }
                Err(fatal) => return Err(fatal),
            }
        }
    }
}

/// Spaces submissions at least `60 / requests_per_minute` seconds apart across workers.
struct RateLimiter {
    interval: Duration,
    next_slot: Mutex<Instant>,
}

impl RateLimiter {
    fn new(requests_per_minute: f64) -> Self {
        let interval = if requests_per_minute.is_finite() && requests_per_minute > 0.0 {
            Duration::from_secs_f64(60.0 / requests_per_minute)
        } else {
            Duration::ZERO
        };
        Self { interval, next_slot: Mutex::new(Instant::now()) }
    }

    fn wait(&self) {
        if self.interval.is_zero() {
            return;
        }
        let slot = match self.next_slot.lock() {
            Ok(mut next) => {
                let slot = (*next).max(Instant::now());
                *next = slot + self.interval;
                slot
            }
            Err(_) => Instant::now(),
        };
        std::thread::sleep(slot.saturating_duration_since(Instant::now()));
    }
}

fn unix_secs() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
}
