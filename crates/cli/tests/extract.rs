//! `understudy extract` end to end on a real clip: the BVH, the .umotion, the report and the
//! overlay; and bad input leaves nothing behind.

mod common;

use common::{ok, s, understudy};
use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_formats::native::{NativeMotion, read_native};

fn lite_model() -> std::path::PathBuf {
    understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx")
}

fn clip() -> std::path::PathBuf {
    understudy_testdata::shared_data().join("video/pose2sim_singleperson_cam01.mp4")
}

#[test]
fn extract_writes_a_bvh_that_reproduces_the_motion_plus_report_and_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let (bvh, native, overlay) =
        (dir.path().join("walk.bvh"), dir.path().join("walk30.umotion"), dir.path().join("overlay.mp4"));
    let model = lite_model();
    let text = ok(&["extract", s(&clip()), "-o", s(&bvh), "--model", s(&model), "--overlay", s(&overlay)]);
    assert!(text.contains("person on 50/50 frames"), "{text}");
    ok(&["extract", s(&clip()), "-o", s(&native), "--model", s(&model)]);
    let fast = dir.path().join("walk60.umotion");
    ok(&["extract", s(&clip()), "-o", s(&fast), "--model", s(&model), "--fps", "60"]);

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("walk.report.json")).unwrap()).unwrap();
    assert_eq!(report["frames_with_person"], 50);
    assert_eq!(report["bones"].as_array().unwrap().len(), 10);

    // The BVH reproduces the fitted motion: its forward kinematics give the same joint positions.
    let from_bvh = read_bvh(&bvh, BvhOptions::default()).unwrap().motion;
    assert_eq!(from_bvh.frames(), 50);
    assert_eq!(from_bvh.skeleton().len(), 27);
    let NativeMotion::Human(same) = read_native(&native).unwrap() else { panic!("not human motion") };
    assert!(same.confidence().is_some(), "the native format keeps landmark confidences");
    let worst = (0..50)
        .flat_map(|t| (0..27).map(move |j| (t, j)))
        .map(|(t, j)| (from_bvh.position(t, j) - same.position(t, j)).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "BVH and native motions differ by {worst} m");
    let NativeMotion::Human(at_60) = read_native(&fast).unwrap() else { panic!("not human motion") };
    assert_eq!((at_60.fps().get(), at_60.frames()), (60.0, 100));

    // The BVH goes on to the retargeter as it is (its joint names pick the BlazePose preset).
    let robot = dir.path().join("walk_g1.npz");
    let reports: serde_json::Value =
        serde_json::from_str(&ok(&["retarget", s(&bvh), "-o", s(&robot), "--json"])).unwrap();
    assert_eq!(reports[0]["report"]["preset"], "blazepose", "{reports}");
    assert!(robot.is_file());

    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width", "-of", "csv=p=0"])
        .arg(&overlay)
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "1080,50");
}

#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("clip.mp4");
    std::fs::write(&fake, "hello").unwrap();
    let out_path = dir.path().join("out.bvh");
    let model = lite_model();
    let out = understudy(&["extract", s(&fake), "-o", s(&out_path), "--model", s(&model)]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("clip.mp4: not a video") && stderr.contains("hint:"), "{stderr}");
    let out = understudy(&["extract", s(&dir.path().join("gone.mp4")), "-o", s(&out_path), "--model", s(&model)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("gone.mp4: no such file"), "{stderr}");
    assert!(stderr.contains("hint: check the path"), "{stderr}");
    let out = understudy(&["extract", s(&clip()), "-o", s(&out_path), "--model", s(&fake)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("cannot load the pose model"), "{stderr}");
    let out = understudy(&["extract", s(&clip()), "-o", s(&dir.path().join("out.txt")), "--model", s(&model)]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot tell the output format"));
    let out = understudy(&["extract", s(&clip()), "-o", s(&out_path), "--model", s(&model), "--max-side", "8"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--max-side 8 is not a frame size") && stderr.contains("hint:"));
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("clip.mp4")], "nothing else is written");
}
