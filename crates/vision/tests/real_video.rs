//! The shared public clips, end to end: the person is found, the measured bones hold their length,
//! and the extracted motion retargets onto the G1 within the retargeting quality limits.

use std::path::PathBuf;

use understudy_retarget::{RetargetMap, detect_preset, retarget};
use understudy_robot::Robot;
use understudy_vision::{ExtractOptions, PoseModel, extract};

fn lite_model() -> PathBuf {
    understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx")
}

fn video(name: &str) -> PathBuf {
    understudy_testdata::shared_data().join("video").join(name)
}

/// Extracts `name` with the lite model, checks what every clip must show, and returns the report.
fn check_clip(name: &str, min_person_fraction: f64) -> understudy_vision::Extraction {
    let mut model = PoseModel::load(&lite_model(), 0).unwrap();
    let mut last = 0;
    let extraction = extract(&video(name), &mut model, &ExtractOptions::default(), &mut |done, _| last = done).unwrap();
    let r = &extraction.report;
    eprintln!("{name}: {}", serde_json::to_string_pretty(r).unwrap());
    eprintln!("{name}: timings {:?}, {} inferences", extraction.timings, extraction.inferences);
    assert_eq!(last, r.decoded_frames, "progress reaches the last frame");
    assert!(r.person_fraction >= min_person_fraction, "{name}: person on {:.3} of frames", r.person_fraction);
    let motion = &extraction.motion;
    assert_eq!(motion.fps().get(), 30.0);
    // The fitted skeleton has exactly constant bones.
    let first = motion.bone_lengths(0);
    for t in [motion.frames() / 2, motion.frames() - 1] {
        for (a, b) in first.iter().zip(motion.bone_lengths(t)) {
            assert!((a - b).abs() < 1e-9, "{name}: bone {a} → {b} at frame {t}");
        }
    }

    extraction
}

fn retarget_within_limits(name: &str) {
    let mut model = PoseModel::load(&lite_model(), 0).unwrap();
    let motion = extract(&video(name), &mut model, &ExtractOptions::default(), &mut |_, _| {}).unwrap().motion;
    let motion = &motion;
    let robot = Robot::from_name("g1").unwrap();
    let map = RetargetMap::resolve("g1", &robot).unwrap();
    let preset = detect_preset(motion.skeleton()).unwrap();
    assert_eq!(preset.family, "blazepose");
    let q = retarget(&robot, &map, &preset, motion).unwrap().report;
    eprintln!(
        "{name}: retarget margin {:.3} speed/limit {:.2} pen {:.4} m slide {:.3} m/s contact {:.2} kp err {:.3} m self {:?}",
        q.joints.joint_limit_margin_rad,
        q.joints.max_speed_to_limit,
        q.penetration_m,
        q.feet.foot_slide_median_m_per_sec,
        q.feet.foot_contact_fraction,
        q.keypoint_error_mean_m,
        q.self_collisions
    );
    assert!(q.joints.joint_limit_margin_rad >= -1e-9, "{name}: {} outside its range", q.joints.tightest_joint);
    assert!(q.joints.max_speed_to_limit <= 1.0 + 1e-6, "{name}: speed/limit {}", q.joints.max_speed_to_limit);
    assert!(q.penetration_m <= 0.005, "{name}: penetration {} m", q.penetration_m);
    assert!(q.feet.foot_slide_median_m_per_sec <= 0.02, "{name}: slide {} m/s", q.feet.foot_slide_median_m_per_sec);
}

#[test]
fn pose2sim_single_person_is_found_throughout_and_its_legs_hold_their_length() {
    let r = check_clip("pose2sim_singleperson_cam01.mp4", 1.0).report;
    assert_eq!(r.frames_with_person, r.decoded_frames);
    // The lite model's world landmarks: legs within 5 % over the clip; the arms, crossing the body
    // while the person turns, vary more (their spread is in the report).
    for bone in r.bones.iter().filter(|b| b.bone.contains("thigh") || b.bone.contains("shin")) {
        assert!(bone.coefficient_of_variation <= 0.05, "{}: {:.3}", bone.bone, bone.coefficient_of_variation);
    }
    assert!(r.warnings.iter().all(|w| !w.contains("m/s (>")), "no tracking jump: {:?}", r.warnings);
}

#[test]
fn mediapipes_tflite_file_loads_as_is_and_extracts_what_its_onnx_conversion_does() {
    // The npm package's own file, converted in memory when it loads; the shared model is tf2onnx's.
    let deps = understudy_vision::model::deps_dir().expect("the setup's folder");
    let tflite = deps.join("models/pose_landmark_lite.tflite");
    let clip = video("pose2sim_singleperson_cam01.mp4");
    let run = |path: &std::path::Path| {
        let mut model = PoseModel::load(path, 0).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        extract(&clip, &mut model, &ExtractOptions::default(), &mut |_, _| {}).unwrap()
    };
    let (ours, theirs) = (run(&tflite), run(&lite_model()));
    assert_eq!(ours.inferences, theirs.inferences);
    for (a, b) in ours.detections.iter().zip(&theirs.detections) {
        let (Some(a), Some(b)) = (a, b) else {
            assert_eq!(a.is_some(), b.is_some());
            continue;
        };
        assert_eq!(a.world, b.world, "frame {}", a.frame);
        assert_eq!(a.image, b.image, "frame {}", a.frame);
    }
}

#[test]
fn pose2sim_extraction_retargets_to_the_g1_within_the_quality_limits() {
    retarget_within_limits("pose2sim_singleperson_cam01.mp4");
}

#[test]
fn sports2d_keeps_the_flipping_man_and_never_takes_the_woman_walking_past() {
    // A man stands on a box, flips off it and runs right, behind a tree; a woman walks right to
    // left in front of the box meanwhile (her hips at x < 520 px from frame 150 on, his at > 700).
    // The lite model shrinks his limbs mid-flip to fractal-like proportions; the confirmed track
    // keeps him (228 of 230 frames, the issue asks for 95 %).
    let extraction = check_clip("sports2d_demo.mp4", 0.95);
    assert_never_on_the_woman(&extraction, 1.0);
    // Model runs are extraction's cost: 251 for the 230 frames (9 to find him on the first frame;
    // a frame where the tracked crop loses him asks the crops near him, never the tracked one
    // again, then refines the find twice). 287 when the tracked crop was asked twice and the
    // track held only above presence 0.5.
    let runs = extraction.runs;
    let total = runs.tracked + runs.nearby + runs.search + runs.refine;
    assert_eq!(total, extraction.inferences);
    assert!(total <= 280 && runs.nearby <= 27, "{runs:?}");
}

#[test]
fn the_spare_session_changes_no_answer_only_who_computes_it() {
    // Sports2D's flip and first frame ask many candidate crops; with the spare session they go two
    // at a time, and the track must be the same to the bit: every frame's crop, presence and
    // landmarks, and the runs by kind.
    let run = |spare_session: bool| {
        let mut model = PoseModel::load(&lite_model(), 1).unwrap();
        let mut options = ExtractOptions::default();
        options.tracker.spare_session = spare_session;
        extract(&video("sports2d_demo.mp4"), &mut model, &options, &mut |_, _| {}).unwrap()
    };
    let (alone, paired) = (run(false), run(true));
    assert_eq!(alone.runs.spare_unused, 0);
    let two_cores = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
    assert_eq!(paired.runs.spare_unused > 0, two_cores, "{:?}", paired.runs);
    let kinds = |e: &understudy_vision::Extraction| [e.runs.tracked, e.runs.nearby, e.runs.search, e.runs.refine];
    assert_eq!(kinds(&alone), kinds(&paired));
    assert_eq!(alone.inferences, paired.inferences);
    assert_eq!(alone.detections.len(), paired.detections.len());
    for (a, b) in alone.detections.iter().zip(&paired.detections) {
        match (a, b) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                assert_eq!(a.roi, b.roi, "frame {}", a.frame);
                assert_eq!(a.presence.to_bits(), b.presence.to_bits(), "frame {}", a.frame);
                let bits = |d: &understudy_vision::tracker::Detection| {
                    d.image.iter().flatten().map(|v| v.to_bits()).collect::<Vec<u64>>()
                };
                assert_eq!(bits(a), bits(b), "frame {}", a.frame);
            }
            _ => panic!("a person on one run's frame and not the other's: {a:?} / {b:?}"),
        }
    }
}

#[test]
fn sports2d_tracking_holds_when_every_crop_changes_a_little() {
    // The same clip decoded at 1280 pixels instead of 1768: every crop the model sees differs
    // slightly. At the old presence threshold the flip's track hung on such differences (217 to
    // 228 of 230 frames over four renderings); the track must not.
    let mut model = PoseModel::load(&lite_model(), 0).unwrap();
    let options = ExtractOptions { max_side: 1280, ..ExtractOptions::default() };
    let extraction = extract(&video("sports2d_demo.mp4"), &mut model, &options, &mut |_, _| {}).unwrap();
    let r = &extraction.report;
    assert!(r.person_fraction >= 0.95, "person on {} of {} frames", r.frames_with_person, r.decoded_frames);
    assert_never_on_the_woman(&extraction, 1280.0 / 1768.0);
}

/// From frame 150 on the woman's hips are at x < 520 px of the 1768-pixel frame and the man's at
/// > 700: the track's hips must stay right of 650 px (× `scale` for a smaller working frame).
fn assert_never_on_the_woman(extraction: &understudy_vision::Extraction, scale: f64) {
    for d in extraction.detections.iter().flatten().filter(|d| d.frame >= 150) {
        let hip_x = 0.5 * (d.image[23][0] + d.image[24][0]);
        assert!(hip_x > 650.0 * scale, "frame {}: the track is at x = {hip_x:.0}, on the woman", d.frame);
    }
}

#[test]
fn sports2d_extraction_retargets_to_the_g1_within_the_quality_limits() {
    retarget_within_limits("sports2d_demo.mp4");
}
