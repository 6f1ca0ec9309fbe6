//! Content-addressed stage results. A stage's key is the SHA-256 of what it depends on (the stage,
//! understudy's version, its options, and the SHA-256 of its input files), so re-running a
//! pipeline skips every stage whose inputs are unchanged, and a changed input or option re-runs
//! exactly the stages downstream of it.
//!
//! A stage works in `store/.partial/STAGE-KEY/` and is renamed to `store/STAGE-KEY/` only after
//! its `result.json` is written: a killed stage leaves no result behind. A stage that can resume
//! exactly from what it left may keep its partial folder (`resumable`); the others start afresh.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use sha2::{Digest, Sha256};

use crate::failure::Failure;

const RESULT_FILE: &str = "result.json";

pub struct Store {
    root: PathBuf,
}

/// A finished stage: its folder and result, and whether this run did the work.
pub struct Done<T> {
    pub dir: PathBuf,
    pub result: T,
    pub cached: bool,
}

fn io_failure(what: &str, path: &Path, e: std::io::Error) -> Failure {
    Failure::new(
        format!("cannot {what} {}: {e}", path.display()),
        "check the free space and permissions of the run folder",
    )
}

impl Store {
    pub fn open(root: &Path) -> Result<Self, Failure> {
        std::fs::create_dir_all(root.join(".partial")).map_err(|e| io_failure("create", root, e))?;
        Ok(Self { root: root.to_path_buf() })
    }

    /// The key of `stage` with `inputs` (any serializable description, file hashes included).
    pub fn key(stage: &str, inputs: &impl Serialize) -> String {
        let description = serde_json::to_string(inputs).unwrap_or_default();
        let digest =
            Sha256::digest(format!("understudy {} {stage} {description}", env!("CARGO_PKG_VERSION")).as_bytes());
        format!("{digest:x}")[..16].to_owned()
    }

    /// Runs `work` in a fresh (or, with `resumable`, the kept) partial folder unless the stage is
    /// done; `work` writes its files there and returns the result to keep.
    pub fn run<T: Serialize + DeserializeOwned>(
        &self,
        stage: &str,
        key: &str,
        resumable: bool,
        work: impl FnOnce(&Path) -> Result<T, Failure>,
    ) -> Result<Done<T>, Failure> {
        let name = format!("{stage}-{key}");
        let dir = self.root.join(&name);
        let result_path = dir.join(RESULT_FILE);
        if result_path.is_file() {
            let text = std::fs::read_to_string(&result_path).map_err(|e| io_failure("read", &result_path, e))?;
            if let Ok(result) = serde_json::from_str(&text) {
                return Ok(Done { dir, result, cached: true });
            }
            // A result from another version of understudy: do the stage again.
            std::fs::remove_dir_all(&dir).map_err(|e| io_failure("remove", &dir, e))?;
        }
        let partial = self.root.join(".partial").join(&name);
        if !resumable && partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(|e| io_failure("remove", &partial, e))?;
        }
        std::fs::create_dir_all(&partial).map_err(|e| io_failure("create", &partial, e))?;
        let result = work(&partial)?;
        let text = serde_json::to_string_pretty(&result).map_err(|e| Failure::new(e.to_string(), ""))?;
        understudy_formats::atomic::write_atomically(&partial.join(RESULT_FILE), |w| {
            std::io::Write::write_all(w, text.as_bytes())
        })?;
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| io_failure("remove", &dir, e))?;
        }
        std::fs::rename(&partial, &dir).map_err(|e| io_failure("finish", &dir, e))?;
        Ok(Done { dir, result, cached: false })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_runs_once_and_a_failed_one_leaves_no_result() {
        let tmp = tempfile::tempdir().unwrap();
        let store = Store::open(tmp.path()).unwrap();
        let key = Store::key("double", &("input", 21));
        assert_ne!(key, Store::key("double", &("input", 22)));
        let failed = store.run("double", &key, false, |dir| -> Result<u32, Failure> {
            std::fs::write(dir.join("half-written"), "x").unwrap();
            Err(Failure::new("killed", ""))
        });
        assert!(failed.is_err());
        assert!(!tmp.path().join(format!("double-{key}")).exists());
        let done = store
            .run("double", &key, false, |dir| {
                assert!(!dir.join("half-written").exists(), "a non-resumable stage starts afresh");
                std::fs::write(dir.join("out.txt"), "42").unwrap();
                Ok(42u32)
            })
            .unwrap();
        assert!(!done.cached);
        assert_eq!(std::fs::read_to_string(done.dir.join("out.txt")).unwrap(), "42");
        let again = store.run("double", &key, false, |_| -> Result<u32, Failure> { panic!("ran twice") }).unwrap();
        assert!(again.cached);
        assert_eq!(again.result, 42);
    }
}
