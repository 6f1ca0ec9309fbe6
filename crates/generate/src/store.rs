//! The job store: one JSON file per job under `DIR/jobs/`, each written whole or not at all
//! (temporary file, fsync, rename), and a lock so two processes never drive the same jobs.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{GenerateError, Result};
use crate::job::Job;

const JOBS_DIR: &str = "jobs";
const LOCK_FILE: &str = ".lock";

/// An open job store; holds the folder's lock until dropped (the OS releases it if the process
/// dies, so a killed run never leaves the folder locked).
pub struct JobStore {
    root: PathBuf,
    _lock: File,
}

impl JobStore {
    pub fn open(root: &Path) -> Result<Self> {
        let jobs = root.join(JOBS_DIR);
        fs::create_dir_all(&jobs).map_err(|e| GenerateError::store(&jobs, e))?;
        let lock_path = root.join(LOCK_FILE);
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| GenerateError::store(&lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => Ok(Self { root: root.to_path_buf(), _lock: lock }),
            Err(fs::TryLockError::WouldBlock) => Err(GenerateError::Busy { path: root.to_path_buf() }),
            Err(fs::TryLockError::Error(e)) => Err(GenerateError::store(&lock_path, e)),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn job_path(&self, id: &str) -> PathBuf {
        self.root.join(JOBS_DIR).join(format!("{id}.json"))
    }

    /// The stored version of each planned job, or the planned job itself (saved) when new.
    pub fn adopt(&self, planned: Vec<Job>) -> Result<Vec<Job>> {
        planned
            .into_iter()
            .map(|job| {
                let path = self.job_path(&job.id);
                if path.exists() {
                    read_job(&path)
                } else {
                    self.save(&job)?;
                    Ok(job)
                }
            })
            .collect()
    }

    pub fn save(&self, job: &Job) -> Result<()> {
        let path = self.job_path(&job.id);
        let text = serde_json::to_string_pretty(job).map_err(|e| GenerateError::store(&path, e.into()))?;
        write_whole(&path, text.as_bytes())
    }
}

/// Every job in the store at `root`, by task then variation (reading needs no lock).
pub fn read_jobs(root: &Path) -> Result<Vec<Job>> {
    let dir = root.join(JOBS_DIR);
    let entries = fs::read_dir(&dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            GenerateError::file(root, "no jobs here", "pass the folder given to `understudy generate -o`")
        } else {
            GenerateError::store(&dir, e)
        }
    })?;
    let mut jobs = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| GenerateError::store(&dir, e))?.path();
        if path.extension().is_some_and(|x| x == "json")
            && !path.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.'))
        {
            jobs.push(read_job(&path)?);
        }
    }
    jobs.sort_by(|a, b| (&a.task, a.variation, &a.id).cmp(&(&b.task, b.variation, &b.id)));
    Ok(jobs)
}

fn read_job(path: &Path) -> Result<Job> {
    let text = fs::read_to_string(path).map_err(|e| GenerateError::store(path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        GenerateError::file(
            path,
            format!("not a job file (line {}, column {}): {e}", e.line(), e.column()),
            "restore it, or delete it to plan that job afresh (its video may then be paid for again)",
        )
    })
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it onto `path`.
pub(crate) fn write_whole(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temporary_beside(path);
    let outcome = (|| {
        let mut file = File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    outcome.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        GenerateError::store(path, e)
    })
}

pub(crate) fn temporary_beside(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.part"))
}
