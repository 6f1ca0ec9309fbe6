//! Snapshots of whole CLI runs: what a user sees, checked character by character. Paths are
//! filtered so the snapshots hold on any machine.

use std::process::Command;

fn run(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_understudy")).args(args).env("NO_COLOR", "1").output().unwrap();
    let mut text = String::from_utf8(out.stdout).unwrap();
    text.push_str(&String::from_utf8(out.stderr).unwrap());
    text.push_str(&format!("[exit {}]\n", out.status.code().unwrap_or(-1)));
    text
}

fn settings() -> insta::Settings {
    let mut settings = insta::Settings::clone_current();
    let data = understudy_testdata::shared_data().canonicalize().unwrap();
    settings.add_filter(&regex_escape(data.to_str().unwrap()), "[SHARED]");
    settings.add_filter(&regex_escape(understudy_testdata::shared_data().to_str().unwrap()), "[SHARED]");
    settings
}

fn regex_escape(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '/' || c == '_' { c.to_string() } else { format!("\\{c}") })
        .collect()
}

#[test]
fn robot_show() {
    settings().bind(|| insta::assert_snapshot!(run(&["robot", "show"])));
}

#[test]
fn inspect_a_lafan1_clip() {
    let path = understudy_testdata::shared_data().join("mocap/lafan1/fallAndGetUp1_subject1.bvh");
    settings().bind(|| insta::assert_snapshot!(run(&["inspect", path.to_str().unwrap()])));
}

#[test]
fn inspect_a_missing_file() {
    settings().bind(|| insta::assert_snapshot!(run(&["inspect", "no/such/clip.bvh"])));
}

#[test]
fn convert_without_a_known_output_format() {
    let path = understudy_testdata::shared_data().join("mocap/mass/walk.bvh");
    settings().bind(|| insta::assert_snapshot!(run(&["convert", path.to_str().unwrap(), "-o", "out.xyz"])));
}
