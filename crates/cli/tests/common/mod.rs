//! Helpers the CLI test files share.

use std::path::Path;
use std::process::{Command, Output};

pub fn understudy(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_understudy")).args(args).output().expect("run understudy")
}

pub fn ok(args: &[&str]) -> String {
    let out = understudy(args);
    assert!(out.status.success(), "understudy {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

pub fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}
