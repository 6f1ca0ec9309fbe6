//! Recordings are checked with the rerun CLI of the Python SDK (`rerun rrd verify`/`print`), an
//! independent reader of the same version, from the cross-check venv.

use std::path::{Path, PathBuf};
use std::process::Command;

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_motion::{Fps, RobotMotion, Vec3};
use understudy_robot::Robot;
use understudy_view::{Recording, ViewError, palette, robot_meshes};

fn g1() -> Robot {
    Robot::from_name("g1").expect("run `cargo xtask setup` first")
}

fn rerun_cli() -> PathBuf {
    understudy_testdata::check_python().with_file_name("rerun")
}

/// The G1 standing for `frames` frames at 50 fps with its left elbow bending.
fn bending_elbow(robot: &Robot, frames: usize) -> RobotMotion {
    let elbow = robot.joints().iter().position(|j| j.name == "left_elbow_joint").unwrap();
    let mut joints = Vec::new();
    for t in 0..frames {
        let mut q = robot.default_joint_pos();
        q[elbow] += 0.8 * t as f64 / frames as f64;
        joints.extend(q);
    }
    RobotMotion::new(
        Fps::new(50.0).unwrap(),
        robot.joint_names().clone(),
        vec![robot.default_root_pos(); frames],
        vec![robot.default_root_quat(); frames],
        joints,
    )
    .unwrap()
}

#[test]
fn the_robots_visual_meshes_are_whole() {
    let robot = g1();
    let meshes = robot_meshes(&robot);
    assert_eq!(meshes.len(), 35, "the G1 has 35 visual meshes");
    let vertices: usize = meshes.iter().map(|m| m.vertices.len()).sum();
    assert!(vertices > 100_000, "{vertices} vertices");
    for m in &meshes {
        assert!(m.body < robot.body_names().len());
        assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < m.vertices.len()));
        assert_eq!(m.normals.len(), m.vertices.len());
        for n in &m.normals {
            let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((length - 1.0).abs() < 1e-4, "normal of length {length}");
        }
    }
    // Every body but the rubber hands' holders has a mesh; the pelvis has two (body and contour).
    let pelvis = meshes.iter().filter(|m| robot.body_names()[m.body] == "pelvis").count();
    assert_eq!(pelvis, 2);
}

fn print(path: &Path) -> String {
    let out = Command::new(rerun_cli()).args(["rrd", "print", "-v"]).arg(path).output().unwrap();
    assert!(out.status.success(), "rerun rrd print: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_recording_of_a_robot_and_a_human_opens_in_rerun() {
    let robot = g1();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("side_by_side.rrd");
    let human = read_bvh(
        &understudy_testdata::shared_data().join("mocap/bandai/dataset-1_bow_normal_001.bvh"),
        BvhOptions::default(),
    )
    .unwrap()
    .motion;
    let mut recording = Recording::create(&path, "understudy test").unwrap();
    recording.robot("reference", &robot, &bending_elbow(&robot, 25), Vec3::zeros(), palette::REFERENCE).unwrap();
    recording.human("bow", &human, Vec3::new(0.0, 1.0, 0.0), palette::HUMAN).unwrap();
    assert!(matches!(
        recording.human("bow", &human, Vec3::zeros(), palette::HUMAN),
        Err(ViewError::DuplicateName(name)) if name == "bow"
    ));
    assert_eq!(recording.finish().unwrap(), path);
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["side_by_side.rrd"], "no partial file left");

    let verify = Command::new(rerun_cli()).args(["rrd", "verify"]).arg(&path).output().unwrap();
    assert!(verify.status.success(), "rerun rrd verify: {}", String::from_utf8_lossy(&verify.stderr));
    let printed = print(&path);
    for entity in
        ["/world/reference/pelvis", "/world/reference/left_elbow_link", "/world/bow/joints", "/world/bow/bones"]
    {
        assert!(printed.contains(entity), "{entity} missing from:\n{printed}");
    }
    assert!(printed.contains("Mesh3D:vertex_positions"), "no meshes in:\n{printed}");
    // One transform per frame for every body, one skeleton per frame of the human clip.
    let rows = |entity: &str| -> usize {
        printed
            .lines()
            .filter(|l| {
                l.ends_with(&format!(
                    "- {entity} - data columns: [{entity}@Transform3D:quaternion {entity}@Transform3D:translation]"
                )) || l.contains(&format!("- {entity} - data columns: [{entity}@Points3D"))
            })
            .filter_map(|l| l.split(" with ").nth(1)?.split(' ').next()?.parse::<usize>().ok())
            .sum()
    };
    assert_eq!(rows("/world/reference/left_elbow_link"), 25, "{printed}");
    assert_eq!(rows("/world/bow/joints"), human.frames(), "{printed}");
}

#[test]
fn a_recording_that_fails_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/folder/out.rrd");
    let Err(error) = Recording::create(&missing, "understudy test") else { panic!("created in a missing folder") };
    assert!(error.to_string().contains("out.rrd"), "{error}");
    let path = dir.path().join("dropped.rrd");
    let robot = g1();
    let mut recording = Recording::create(&path, "understudy test").unwrap();
    recording.robot("reference", &robot, &bending_elbow(&robot, 3), Vec3::zeros(), palette::REFERENCE).unwrap();
    drop(recording);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "a dropped recording leaves no file");
}

#[test]
fn curves_are_scalars_on_their_own_timeline_with_gaps_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("training.rrd");
    let mut recording = Recording::create(&path, "understudy test").unwrap();
    let reward = (1..=10).map(|i| (i, 0.1 * i as f64));
    recording.curve("reward", "iteration", reward).unwrap();
    recording.curve("episode_length", "iteration", [(1, 5.0), (2, f64::NAN), (3, 7.0)]).unwrap();
    assert!(matches!(recording.curve("reward", "iteration", []), Err(ViewError::DuplicateName(_))));
    recording.finish().unwrap();
    let printed = print(&path);
    let rows = |entity: &str| -> usize {
        printed
            .lines()
            .filter(|l| l.contains(&format!("- {entity} - data columns: [{entity}@Scalars:scalars]")))
            .filter_map(|l| l.split(" with ").nth(1)?.split(' ').next()?.parse::<usize>().ok())
            .sum()
    };
    assert_eq!(rows("/curves/reward"), 10, "{printed}");
    assert_eq!(rows("/curves/episode_length"), 2, "{printed}");
    let out = Command::new(rerun_cli()).args(["rrd", "print", "-vvv"]).arg(&path).output().unwrap();
    let detailed = String::from_utf8_lossy(&out.stdout);
    assert!(detailed.contains("iteration"), "no iteration timeline in:\n{detailed}");
}
