//! `understudy view`: a recording of a human clip beside a robot motion, checked with the rerun
//! CLI of the Python SDK (the cross-check venv); without the `view` feature, the way to get it.

use std::process::Command;

fn understudy() -> Command {
    Command::new(env!("CARGO_BIN_EXE_understudy"))
}

fn workspace_file(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

#[cfg(feature = "view")]
#[test]
fn a_human_clip_and_a_robot_motion_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wave.rrd");
    let human = understudy_testdata::shared_data().join("mocap/bandai/dataset-1_byebye_normal_001.bvh");
    let robot = workspace_file("examples/g1_wave.toml");
    let run = understudy().arg("view").arg(&human).arg(&robot).arg("-o").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(String::from_utf8_lossy(&run.stdout).contains("rerun "), "says how to open it");
    let rerun = understudy_testdata::check_python().with_file_name("rerun");
    let verify = Command::new(&rerun).args(["rrd", "verify"]).arg(&out).output().unwrap();
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stderr));
    let printed = Command::new(&rerun).args(["rrd", "print", "-v"]).arg(&out).output().unwrap();
    let printed = String::from_utf8_lossy(&printed.stdout);
    for entity in ["/world/dataset-1_byebye_normal_001/bones", "/world/g1_wave/right_wrist_yaw_link"] {
        assert!(printed.contains(entity), "{entity} missing");
    }
}

#[cfg(not(feature = "view"))]
#[test]
fn without_the_view_feature_the_command_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wave.rrd");
    let run =
        understudy().arg("view").arg(workspace_file("examples/g1_wave.toml")).arg("-o").arg(&out).output().unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("--features view"), "{stderr}");
    assert!(!out.exists());
}
