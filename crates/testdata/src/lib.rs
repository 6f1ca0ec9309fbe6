//! Where tests find real public data and the cross-check Python.
//!
//! The data is never copied into the repository: tests read it from `shared/data` beside the
//! checkout (found by walking up from the workspace), or from `UNDERSTUDY_SHARED_DATA`.

use std::path::PathBuf;

/// The checkout's root. `cargo test` names the running test's package directory at run time; the
/// compile-time one can be another checkout's when clones share a target directory.
fn workspace_root() -> PathBuf {
    let package =
        std::env::var_os("CARGO_MANIFEST_DIR").map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    package.join("../..")
}

/// The shared data folder. Panics with a hint when it cannot be found: a test that needs real data
/// must not pass without it.
pub fn shared_data() -> PathBuf {
    if let Some(dir) = std::env::var_os("UNDERSTUDY_SHARED_DATA") {
        return PathBuf::from(dir);
    }
    let root = workspace_root();
    for ancestor in root.ancestors() {
        let candidate = ancestor.join("shared/data");
        if candidate.is_dir() {
            return candidate;
        }
    }
    panic!("shared test data not found above {}; set UNDERSTUDY_SHARED_DATA", root.display());
}

/// Every BVH file under `shared/data/mocap`, sorted.
pub fn mocap_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mocap = shared_data().join("mocap");
    let Ok(families) = std::fs::read_dir(&mocap) else { panic!("cannot read {}", mocap.display()) };
    for family in families.flatten() {
        if let Ok(entries) = std::fs::read_dir(family.path()) {
            files.extend(entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "bvh")));
        }
    }
    files.sort();
    files
}

/// The Python of the cross-check venv that `cargo xtask setup --dev` makes (has `mujoco`, `numpy`).
pub fn check_python() -> PathBuf {
    let python = workspace_root().join(".deps/pyenv/bin/python");
    assert!(python.is_file(), "{} missing; run `cargo xtask setup --dev`", python.display());
    python
}

/// A fresh scratch folder under the target dir, removed and recreated.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = workspace_root().join("target/test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    dir
}
pub mod video_api;
