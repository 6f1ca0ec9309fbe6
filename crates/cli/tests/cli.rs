//! Whole CLI runs: the commands a user types, their output, their errors, and the files they
//! write checked by independent readers (Python numpy, pickle and mujoco).

mod common;

use std::path::Path;
use std::process::Command;

use common::{ok, s, understudy};
use rand::{Rng, SeedableRng};

/// Runs a command that must fail; returns stderr, which must be `error: …` then `hint: …`.
fn fails(args: &[&str]) -> String {
    let out = understudy(args);
    assert!(!out.status.success(), "understudy {args:?} should have failed");
    let stderr = String::from_utf8(out.stderr).unwrap();
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(lines.len() == 2 && lines[0].starts_with("error: ") && lines[1].starts_with("hint: "), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn python(script: &str, args: &[&str]) -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python").join(script);
    let out = Command::new(understudy_testdata::check_python()).arg(&script).args(args).output().unwrap();
    assert!(out.status.success(), "{script:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// A G1 CSV with a moving, turning root and joints across their ranges (seeded).
fn write_random_csv(path: &Path, frames: usize) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut text = String::new();
    for t in 0..frames {
        let yaw: f64 = 0.02 * t as f64;
        let tilt: f64 = rng.gen_range(-0.1..0.1);
        let q = nalgebra::UnitQuaternion::from_euler_angles(tilt, 0.5 * tilt, yaw);
        let mut row = vec![0.01 * t as f64, -0.005 * t as f64, 0.75 + 0.02 * tilt, q.i, q.j, q.k, q.w];
        row.extend((0..29).map(|_| rng.gen_range(-0.25..0.25)));
        let fields: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
        text.push_str(&fields.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect()
}

#[test]
fn robot_show_json_has_the_g1_sizes() {
    let json: serde_json::Value = serde_json::from_str(&ok(&["robot", "show", "--json"])).unwrap();
    assert_eq!(json["nq"], 36);
    assert_eq!(json["nv"], 35);
    assert_eq!(json["nu"], 29);
    assert_eq!(json["joints"].as_array().unwrap().len(), 29);
    assert_eq!(json["bodies"].as_array().unwrap().len(), 30);
    assert_eq!(json["joints"][3]["name"], "left_knee_joint");
    let kp = json["joints"][3]["kp"].as_f64().unwrap();
    assert!((kp - 99.10).abs() < 0.01, "{kp}");
    let text = ok(&["robot", "show"]);
    assert!(text.contains("nq 36  nv 35  nu 29  bodies 30  mass 33.34 kg"), "{text}");
}

#[test]
fn inspect_json_reports_format_frames_fps() {
    let bvh = understudy_testdata::shared_data().join("mocap/lafan1/fallAndGetUp1_subject1.bvh");
    let json: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&bvh), "--json"])).unwrap();
    assert_eq!(json["format"], "bvh");
    assert_eq!(json["frames"], 5046);
    assert_eq!(json["fps"], 30.0);
    assert!(json["warnings"][0].as_str().unwrap().contains("5047"));
}

#[test]
fn inspect_says_what_a_get_up_asks_of_the_motors_and_the_floor() {
    let dir = understudy_testdata::scratch_dir("cli_dynamics");
    let (bvh, npz) = (
        understudy_testdata::shared_data().join("mocap/lafan1/CLIP_fallAndGetUp1_subject1_680_800.bvh"),
        dir.join("getup.npz"),
    );
    ok(&["retarget", s(&bvh), "-o", s(&npz)]);
    let json: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&npz), "--json"])).unwrap();
    let dynamics = &json["dynamics"];
    assert_eq!(dynamics["control_fps"], 50.0, "{dynamics}");
    let frames = dynamics["frames"].as_u64().unwrap();
    assert_eq!(frames, json["frames"].as_u64().unwrap(), "a 50 fps motion is its own control-rate reference");
    // Pushing up off the floor, the hands carry weight their 5 N·m wrists cannot hold.
    let over = dynamics["over_effort"].as_array().unwrap();
    let wrist =
        over.iter().find(|o| o["joint"] == "left_wrist_pitch_joint").expect("the left wrist is over its effort");
    assert!(wrist["worst_ratio"].as_f64().unwrap() > 2.0, "{wrist}");
    assert_eq!(wrist["effort_limit_nm"], 5.0);
    assert!(dynamics["peak_effort_ratio"].as_f64().unwrap() >= wrist["worst_ratio"].as_f64().unwrap());
    // The floor carries most of it: lying, kneeling and standing are supported; only quick moments
    // between them are not.
    let unsupported = dynamics["unsupported_frames"].as_u64().unwrap();
    assert!(unsupported > 0 && unsupported < frames / 3, "{unsupported} of {frames} frames unsupported");
    let text = ok(&["inspect", s(&npz)]);
    assert!(text.contains("  motors    left_wrist_pitch_joint needs up to "), "{text}");
    assert!(text.contains(&format!("  support   the floor cannot carry {unsupported} of {frames} frames")), "{text}");

    // Smoothed by 40 ms, the same get-up asks far less of the floor: the retargeter's
    // frame-to-frame chatter was most of what it could not carry.
    let smooth = dir.join("getup_smooth.npz");
    let said = ok(&["convert", s(&npz), "-o", s(&smooth), "--smooth-secs", "0.04"]);
    assert!(said.contains("smoothed by a Gaussian of σ 0.04 s"), "{said}");
    let smoothed: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&smooth), "--json"])).unwrap();
    assert_eq!(smoothed["frames"], json["frames"]);
    assert!(smoothed.get("limit_violations").is_none(), "{smoothed}");
    let (before, after) = (&json["dynamics"], &smoothed["dynamics"]);
    let worst = |d: &serde_json::Value| d["worst_unsupported_force_n"].as_f64().unwrap();
    assert!(worst(after) < 0.5 * worst(before), "worst unsupported force {} N → {} N", worst(before), worst(after));
    assert!(after["unsupported_frames"].as_u64().unwrap() < unsupported, "{after}");
    let moved = |a: &serde_json::Value, b: &serde_json::Value| {
        (a["root_height_range_m"][0].as_f64().unwrap() - b["root_height_range_m"][0].as_f64().unwrap()).abs()
    };
    assert!(moved(&json, &smoothed) < 0.02, "the lowest root height moved by {} m", moved(&json, &smoothed));

    // A part of the smoothed clip is the same frames as the whole clip's, cut out.
    let (whole, part) = (dir.join("whole.csv"), dir.join("part.csv"));
    ok(&["convert", s(&smooth), "-o", s(&whole)]);
    let said = ok(&["convert", s(&smooth), "-o", s(&part), "--from", "1", "--until", "3.004"]);
    assert!(said.contains("101 frames at 50 fps") && said.contains("1 … 3.004 s of the input"), "{said}");
    let lines = |p: &Path| std::fs::read_to_string(p).unwrap().lines().map(str::to_owned).collect::<Vec<_>>();
    assert_eq!(lines(&part), lines(&whole)[50..=150]);
    let said = ok(&["convert", s(&bvh), "-o", s(&dir.join("part.bvh")), "--until", "1"]);
    assert!(said.contains("wrote") && said.contains("(31 frames at 30 fps, 27 joints)"), "{said}");
    for window in [["--from", "3", "--until", "2"], ["--from", "0", "--until", "99"]] {
        let stderr =
            fails(&["convert", s(&smooth), "-o", s(&dir.join("no.npz")), window[0], window[1], window[2], window[3]]);
        assert!(
            stderr.contains("is not a part of the clip, which lasts 0 … 4.000 s") && stderr.contains("hint:"),
            "{stderr}"
        );
    }
    let stderr = fails(&["convert", s(&npz), "-o", s(&dir.join("no.npz")), "--smooth-secs=-1"]);
    assert!(stderr.contains("--smooth-secs -1 is not a duration") && stderr.contains("hint:"), "{stderr}");
    let stderr = fails(&["convert", s(&bvh), "-o", s(&dir.join("no.bvh")), "--smooth-secs", "0.04"]);
    assert!(stderr.contains("holds human motion") && stderr.contains("retarget it first"), "{stderr}");
    assert!(!dir.join("no.npz").exists() && !dir.join("no.bvh").exists());
}

#[test]
fn csv_to_npz_to_csv_is_exact_to_float32() {
    let dir = understudy_testdata::scratch_dir("cli_csv_npz_csv");
    let (csv, npz, back) = (dir.join("in.csv"), dir.join("mid.npz"), dir.join("back.csv"));
    write_random_csv(&csv, 90);
    ok(&["convert", s(&csv), "-o", s(&npz), "--fps", "30"]);
    ok(&["convert", s(&npz), "-o", s(&back)]);
    let (original, returned) = (read_csv(&csv), read_csv(&back));
    assert_eq!(original.len(), returned.len());
    for (row, (a, b)) in original.iter().zip(&returned).enumerate() {
        assert_eq!(a.len(), 36);
        for (col, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(*x as f32, *y as f32, "row {row} column {col}: {x} became {y}");
        }
    }
}

#[test]
fn npz_loads_in_python_with_the_beyondmimic_layout_and_fk() {
    let dir = understudy_testdata::scratch_dir("cli_npz_python");
    let (csv, npz) = (dir.join("in.csv"), dir.join("out.npz"));
    write_random_csv(&csv, 60);
    ok(&["convert", s(&csv), "-o", s(&npz)]);
    let scene = understudy_testdata::shared_data().join("robots/unitree_g1/scene.xml");
    let line = python("check_mjlab_npz.py", &[s(&npz), s(&scene)]);
    let worst: f64 = line.trim().strip_prefix("ok ").unwrap().parse().unwrap();
    // float32 storage of positions within a few metres: error ≲ 1e-6 m.
    assert!(worst < 2e-6, "body_pos_w differs from Python FK by {worst} m");
}

#[test]
fn gmr_pickles_interoperate_with_python() {
    let dir = understudy_testdata::scratch_dir("cli_gmr_pickle");
    for protocol in ["2", "4", "5"] {
        let theirs = dir.join(format!("gmr_p{protocol}.pkl"));
        python("gmr_pickle.py", &["write", s(&theirs), protocol]);
        let json: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&theirs), "--json"])).unwrap();
        assert_eq!(
            (json["format"].as_str(), json["frames"].as_u64()),
            (Some("gmr-pkl"), Some(5)),
            "protocol {protocol}"
        );
        let ours = dir.join(format!("ours_p{protocol}.pkl"));
        ok(&["convert", s(&theirs), "-o", s(&ours)]);
        let summary = python("gmr_pickle.py", &["check", s(&ours)]);
        // fps, shapes, Σ w of the quaternions = 5 cos(0.25), Σ dof_pos = 0 (antisymmetric columns).
        let fields: Vec<&str> = summary.split_whitespace().collect();
        assert_eq!(fields[0], "30");
        let w_sum: f64 = fields[fields.len() - 2].parse().unwrap();
        assert!((w_sum - 5.0 * 0.25f64.cos()).abs() < 1e-15, "{summary}");
    }
}

#[test]
fn inspect_reports_joints_outside_their_range() {
    let dir = understudy_testdata::scratch_dir("cli_limits");
    let csv = dir.join("bent.csv");
    // Frame 1 bends the left knee (joint 3, range −0.087…2.88) backwards to −0.3 rad.
    let mut rows = Vec::new();
    for knee in [0.5, -0.3, -0.2] {
        let mut row = vec!["0".to_owned(), "0".into(), "0.75".into(), "0".into(), "0".into(), "0".into(), "1".into()];
        row.extend((0..29).map(|j| if j == 3 { format!("{knee}") } else { "0".to_owned() }));
        rows.push(row.join(","));
    }
    std::fs::write(&csv, rows.join("\n")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&csv), "--json"])).unwrap();
    let violations = json["limit_violations"].as_array().unwrap();
    assert_eq!(violations.len(), 1, "{json}");
    assert_eq!(violations[0]["joint"], "left_knee_joint");
    assert_eq!(violations[0]["frames"], 2);
    assert!((violations[0]["worst_excess_rad"].as_f64().unwrap() - 0.212733).abs() < 1e-9);
}

#[test]
fn an_npz_in_another_body_order_is_refused() {
    let dir = understudy_testdata::scratch_dir("cli_npz_order");
    let (csv, npz, isaac) = (dir.join("in.csv"), dir.join("ours.npz"), dir.join("isaac.npz"));
    write_random_csv(&csv, 20);
    ok(&["convert", s(&csv), "-o", s(&npz)]);
    python("permute_npz.py", &[s(&npz), s(&isaac)]);
    let stderr = fails(&["inspect", s(&isaac)]);
    assert!(stderr.contains("body order"), "{stderr}");
}

#[test]
fn errors_name_the_file_and_line_and_give_a_hint() {
    let dir = understudy_testdata::scratch_dir("cli_errors");
    let bad_csv = dir.join("bad.csv");
    std::fs::write(&bad_csv, "0,0,0.75,0,0,0,1\n").unwrap();
    let stderr = fails(&["inspect", s(&bad_csv)]);
    assert!(stderr.contains("bad.csv, line 1: row has 7 columns, expected 36"), "{stderr}");
    let stderr = fails(&["inspect", s(&dir.join("missing.bvh"))]);
    assert!(stderr.contains("missing.bvh"), "{stderr}");
    // A file that is not there is said to be missing, whatever its format would have been.
    for missing in ["missing.npz", "missing.umotion", "missing.csv", "missing.pkl"] {
        let stderr = fails(&["inspect", s(&dir.join(missing))]);
        assert!(
            stderr.contains(&format!("{missing}: No such file")) && stderr.contains("hint: check the path"),
            "{stderr}"
        );
    }
    let stderr = fails(&["export", s(&dir.join("no_run")), "-o", s(&dir.join("p.onnx"))]);
    assert!(
        stderr.contains("no_run: no such run folder or file") && stderr.contains("hint: check the path"),
        "{stderr}"
    );
    let stderr = fails(&["eval", s(&dir.join("missing.onnx")), s(&bad_csv)]);
    assert!(stderr.contains("missing.onnx: no such run folder or file"), "{stderr}");
    let stderr = fails(&["inspect", s(&dir)]);
    assert!(stderr.contains("a folder, not a motion file"), "{stderr}");
    let stderr = fails(&["stitch", s(&bad_csv), s(&bad_csv), "-o", s(&dir.join("s.npz")), "--mirror", "3"]);
    assert!(stderr.contains("--mirror 3 names no clip: there are 2"), "{stderr}");
    let stderr = fails(&["robot", "show", "--robot", "h1"]);
    assert!(stderr.contains("unknown robot `h1`") && stderr.contains("g1"), "{stderr}");
    let human = understudy_testdata::shared_data().join("mocap/cmu/002_01.bvh");
    let stderr = fails(&["convert", s(&human), "-o", s(&dir.join("x.npz"))]);
    assert!(stderr.contains("retargeting"), "{stderr}");
    let stderr = fails(&["retarget", s(&human), "-o", s(&dir.join("x.xyz"))]);
    assert!(stderr.contains("cannot tell the output format of") && !dir.join("x.xyz").exists(), "{stderr}");
    let amass = dir.join("amass.npz");
    python_write_amass(&amass);
    let stderr = fails(&["inspect", s(&amass)]);
    assert!(stderr.contains("--body-model"), "{stderr}");
}

fn python_write_amass(path: &Path) {
    let code = "import numpy as np, sys; np.savez(sys.argv[1], poses=np.zeros((3,165)), trans=np.zeros((3,3)), betas=np.zeros(16), mocap_framerate=120.0)";
    let out = Command::new(understudy_testdata::check_python()).args(["-c", code, s(path)]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bvh_converts_to_native_and_back_losslessly() {
    let dir = understudy_testdata::scratch_dir("cli_bvh_native");
    let bvh = understudy_testdata::shared_data().join("mocap/bandai/dataset-1_byebye_normal_001.bvh");
    let native = dir.join("wave.umotion");
    ok(&["convert", s(&bvh), "-o", s(&native)]);
    let a: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&bvh), "--json"])).unwrap();
    let b: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&native), "--json"])).unwrap();
    assert_eq!(a["frames"], b["frames"]);
    assert_eq!(a["joints"], b["joints"]);
    assert_eq!(a["height_m"], b["height_m"], "native must keep every bit");
    let written = dir.join("again.bvh");
    ok(&["convert", s(&native), "-o", s(&written)]);
    let c: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&written), "--json"])).unwrap();
    let (ha, hc) = (a["height_m"].as_f64().unwrap(), c["height_m"].as_f64().unwrap());
    assert!((ha - hc).abs() < 1e-6, "{ha} vs {hc}");
}

/// The G1 and an mjlab npz of it, read back.
fn g1_npz(path: &std::path::Path) -> (understudy_robot::Robot, understudy_formats::mjlab_npz::MjlabMotion) {
    let robot = understudy_robot::Robot::from_name("g1").unwrap();
    let order =
        understudy_formats::mjlab_npz::ExpectedOrder { joints: robot.joint_names(), bodies: robot.body_names() };
    let read = understudy_formats::mjlab_npz::read_mjlab_npz(path, order).unwrap();
    (robot, read)
}

#[test]
fn the_demo_writes_every_format() {
    let dir = understudy_testdata::scratch_dir("cli_demo");
    let text = ok(&["demo", "-o", s(&dir)]);
    for file in ["wave.csv", "wave.npz", "wave.pkl", "wave.umotion", "g1_scene.xml", "report.html", "batch.csv"] {
        assert!(dir.join(file).is_file(), "{file} missing\n{text}");
    }
    let prompts = std::fs::read_to_string(dir.join("prompts.txt")).unwrap();
    let variations: Vec<&str> = prompts.lines().filter(|l| l.starts_with("A single continuous shot")).collect();
    assert_eq!(variations.len(), 3, "{prompts}");
    assert!(variations.iter().all(|v| v.contains("A person waves with the right hand.")));
    assert!(variations[0] != variations[1] && variations[1] != variations[2]);
    // The pipeline on the authored human clips and on the setup's video: the glitch is rejected,
    // each task trained.
    for task in ["wave", "squat", "step"] {
        for file in ["sequence.npz", "policy.onnx", "eval.json"] {
            assert!(dir.join("tasks").join(task).join(file).is_file(), "{task}/{file} missing\n{text}");
        }
        let curves = std::fs::read_to_string(dir.join("tasks").join(task).join("training.csv")).unwrap();
        assert_eq!(curves.lines().count(), 1 + 20, "a header and twenty iterations:\n{curves}");
    }
    assert!(text.contains("[wave] judge wave_glitch            rejected: pelvis moves 24.0 m/s at frame 60"), "{text}");
    let batch = std::fs::read_to_string(dir.join("batch.csv")).unwrap();
    assert!(batch.contains("wave,a person waves with the right hand,3,2,0.667,"), "{batch}");
    assert!(batch.contains("squat,a person does a bodyweight squat,2,2,1.000,"), "{batch}");
    // The video task: Pose2Sim's camera 1, the person on every frame, kept by the judge.
    assert!(text.contains("[step] extract pose2sim_cam01       person on 100 % of frames"), "{text}");
    assert!(batch.contains("step,a person steps across a force plate,1,1,1.000,"), "{batch}");
    let json: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&dir.join("wave.npz")), "--json"])).unwrap();
    assert_eq!((json["frames"].as_u64(), json["fps"].as_f64()), (Some(221), Some(50.0)));

    // The authored human raises the right arm and waves: so must the retargeted robot.
    let (robot, read) = g1_npz(&dir.join("human_wave_g1.npz"));
    let bodies = robot.body_names().len();
    let highest = |body: &str| {
        let b = robot.body_index(body).unwrap();
        read.kinematics.body_pos.iter().skip(b).step_by(bodies).map(|p| p.z).fold(f64::NEG_INFINITY, f64::max)
    };
    let shoulder = highest("right_shoulder_pitch_link");
    assert!(highest("right_wrist_yaw_link") > shoulder + 0.1, "the right hand must rise above the shoulder");
    assert!(highest("left_wrist_yaw_link") < shoulder - 0.2, "the left hand stays down");

    // Stitch the keyframed wave and the mirrored retargeted one into a sequence.
    let sequence = dir.join("sequence.npz");
    let json: serde_json::Value = serde_json::from_str(&ok(&[
        "stitch",
        s(&dir.join("wave.npz")),
        s(&dir.join("human_wave_g1.npz")),
        "--mirror",
        "2",
        "-o",
        s(&sequence),
        "--json",
    ]))
    .unwrap();
    let segments = json["segments"].as_array().unwrap();
    assert_eq!(segments.len(), 3);
    assert_eq!(segments[1]["kind"], "transition");
    let seam = &json["seams"][0];
    assert_eq!(seam["limits_respected"], true);
    assert_eq!(seam["self_collision_frames"], 0);
    assert!(seam["root_position_gap_m"].as_f64().unwrap() < 1e-3);
    assert!(seam["heading_gap_deg"].as_f64().unwrap() < 0.1);
    assert!(dir.join("sequence.segments.json").is_file());
    let written: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&sequence), "--json"])).unwrap();
    assert_eq!(written["frames"], json["frames"]);

    // The same sequence smoothed: as many frames, joints no faster to change.
    let smooth = dir.join("sequence_smooth.npz");
    let (wave, human) = (dir.join("wave.npz"), dir.join("human_wave_g1.npz"));
    let (wave, human) = (s(&wave), s(&human));
    ok(&["stitch", wave, human, "--mirror", "2", "-o", s(&smooth), "--smooth-secs", "0.04"]);
    let smoothed: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&smooth), "--json"])).unwrap();
    assert_eq!(smoothed["frames"], json["frames"]);
    let acc = |v: &serde_json::Value| v["plausibility"]["p99_joint_acc_rad_per_sec2"].as_f64().unwrap();
    assert!(acc(&smoothed) < 0.8 * acc(&written), "p99 joint acceleration {} → {}", acc(&written), acc(&smoothed));
    let stderr = fails(&["stitch", wave, human, "-o", s(&dir.join("no.npz")), "--smooth-secs=-0.1"]);
    assert!(stderr.contains("is not a duration"), "{stderr}");
    assert!(!dir.join("no.npz").exists());
}

#[test]
fn stitch_warns_when_a_transition_drags_the_feet_over_the_floor() {
    let dir = understudy_testdata::scratch_dir("cli_stitch_slide");
    // Two clips of the G1 standing, the second with its legs spread 0.15 rad at the hips (the
    // ankles turned back so the feet stay flat): each foot about 10 cm farther out.
    let clip = |joints: &str| {
        format!(
            "robot = \"g1\"\nfps = 50.0\n\n[[keys]]\ntime_secs = 0.0\n{joints}\n[[keys]]\ntime_secs = 1.0\n{joints}"
        )
    };
    let spread = "joints = { left_hip_roll_joint = 0.15, left_ankle_roll_joint = -0.15, right_hip_roll_joint = -0.15, right_ankle_roll_joint = 0.15 }";
    std::fs::write(dir.join("narrow.toml"), clip("")).unwrap();
    std::fs::write(dir.join("wide.toml"), clip(spread)).unwrap();
    let (narrow, wide) = (dir.join("narrow.toml"), dir.join("wide.toml"));
    let out = understudy(&["stitch", s(&narrow), s(&wide), "-o", s(&dir.join("seq.npz")), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let transition = &json["segments"][1];
    assert_eq!(transition["kind"], "transition");
    let (start, end) = (transition["start_frame"].as_u64().unwrap(), transition["end_frame"].as_u64().unwrap());
    // Each foot slides the whole way from one stance to the other, as far as its ankle moves
    // between the last frame of the first clip and the first of the second.
    let (robot, read) = g1_npz(&dir.join("seq.npz"));
    let bodies = robot.body_names().len();
    let ankle_moves = |foot: &str| {
        let b = robot.body_index(&format!("{foot}_ankle_roll_link")).unwrap();
        let at = |t: u64| read.kinematics.body_pos[t as usize * bodies + b];
        (at(end) - at(start - 1)).xy().norm()
    };
    let slides = json["foot_slides"].as_array().unwrap();
    assert_eq!(slides.len(), 2, "{json}");
    for slide in slides {
        assert_eq!(slide["transition"], "narrow → wide");
        let moved = ankle_moves(slide["foot"].as_str().unwrap());
        let distance = slide["distance_m"].as_f64().unwrap();
        assert!(moved > 0.05 && (distance - moved).abs() < 0.005, "{slide}: the ankle moves {moved} m");
        let (from, to) = (slide["from_frame"].as_u64().unwrap(), slide["to_frame"].as_u64().unwrap());
        assert!(start <= from + 1 && to <= end && from < to, "{slide} outside the transition {start}..{end}");
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("warning: the transition narrow → wide: the left foot slides"), "{stderr}");
    assert_eq!(stderr.matches("hint:").count(), 1, "{stderr}");
    let text = ok(&["inspect", s(&dir.join("seq.npz"))]);
    assert_eq!(text.matches("  slide     the ").count(), 2, "{text}");
    // Clips that stand alike need no slide.
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["stitch", s(&narrow), s(&narrow), "-o", s(&dir.join("same.npz")), "--json"]))
            .unwrap();
    assert_eq!(json["foot_slides"], serde_json::json!([]));
}

#[test]
fn retarget_a_folder_reports_failures_and_writes_the_rest() {
    let dir = understudy_testdata::scratch_dir("cli_retarget_folder");
    let inputs = dir.join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    for clip in ["mass/walk.bvh", "bandai/dataset-1_byebye_normal_001.bvh"] {
        let source = understudy_testdata::shared_data().join("mocap").join(clip);
        std::fs::copy(&source, inputs.join(source.file_name().unwrap())).unwrap();
    }
    std::fs::write(inputs.join("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let out = dir.join("out");
    let result = understudy(&["retarget", s(&inputs), "-o", s(&out), "--json"]);
    assert!(!result.status.success(), "a failed clip must fail the command");
    let json: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let clips = json.as_array().unwrap();
    assert_eq!(clips.len(), 3);
    let broken = clips.iter().find(|c| c["input"].as_str().unwrap().ends_with("broken.bvh")).unwrap();
    assert!(broken["error"].as_str().unwrap().contains("broken.bvh, line 3"), "{broken}");
    for name in ["walk.npz", "dataset-1_byebye_normal_001.npz"] {
        let written: serde_json::Value = serde_json::from_str(&ok(&["inspect", s(&out.join(name)), "--json"])).unwrap();
        assert_eq!(written["fps"], 50.0);
        assert!(written.get("limit_violations").is_none(), "{written}");
    }
    let walk = clips.iter().find(|c| c["input"].as_str().unwrap().ends_with("walk.bvh")).unwrap();
    assert_eq!(walk["report"]["preset"], "motionbuilder");
    assert!(walk["report"]["max_speed_to_limit"].as_f64().unwrap() <= 1.0 + 1e-9);
}

#[test]
fn bench_env_reports_env_and_raw_physics_throughput() {
    let out = ok(&["bench", "env", "--envs", "4", "--steps", "20", "--threads", "1", "--json"]);
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in ["env_steps_per_sec", "raw_physics_steps_per_sec", "decimation", "ratio"] {
        assert!(report[key].as_f64().is_some_and(|x| x > 0.0), "{key} missing in {out}");
    }
    assert_eq!(report["decimation"], 4);
    let ratio = report["ratio"].as_f64().unwrap();
    let expected =
        report["env_steps_per_sec"].as_f64().unwrap() / (report["raw_physics_steps_per_sec"].as_f64().unwrap() / 4.0);
    assert!((ratio - expected).abs() < 1e-9);
    let bad = fails(&["bench", "env", "--envs", "0"]);
    assert!(bad.contains("--envs") && bad.contains("hint:"), "{bad}");
}

/// `--blend-in` starts the clip from the default standing pose: the written motion begins there,
/// reaches the clip's first frame within the velocity limits and above the floor, and then is the
/// clip exactly. The blend is a joint-space transition: on this walk a hand brushes a hip (7 mm),
/// which the command warns of.
#[test]
fn retarget_blend_in_starts_standing_and_joins_the_clip() {
    let dir = understudy_testdata::scratch_dir("cli_retarget_blend_in");
    let clip = understudy_testdata::shared_data().join("mocap/bandai/dataset-1_walk_normal_001.bvh");
    let (plain, blended) = (dir.join("plain.csv"), dir.join("blended.csv"));
    ok(&["retarget", s(&clip), "-o", s(&plain)]);
    let run = understudy(&["retarget", s(&clip), "-o", s(&blended), "--blend-in"]);
    assert!(run.status.success());
    let warning = String::from_utf8(run.stderr).unwrap();
    let robot = understudy_robot::Robot::from_name("g1").unwrap();
    let fps = understudy_motion::Fps::new(30.0).unwrap();
    let read =
        |path: &Path| understudy_formats::robot_csv::read_robot_csv(path, robot.joint_names().clone(), fps).unwrap();
    let (plain, blended) = (read(&plain), read(&blended));
    let lead = blended.frames() - plain.frames();
    assert!(lead >= 3, "a blend of {lead} frames");
    assert!((blended.root_pos()[0].z - robot.default_root_pos().z).abs() < 1e-6);
    for (q, d) in blended.joint_pos_at(0).iter().zip(robot.default_joint_pos()) {
        assert!((q - d).abs() < 1e-6, "first frame is not the default pose");
    }
    for t in 0..plain.frames() {
        for (a, b) in blended.joint_pos_at(lead + t).iter().zip(plain.joint_pos_at(t)) {
            assert!((a - b).abs() < 1e-6, "frame {t} of the clip changed");
        }
    }
    let mut kin = understudy_robot::Kinematics::new(&robot);
    for t in 0..=lead {
        kin.set_configuration(&blended.root_pos()[t], &blended.root_quat()[t], blended.joint_pos_at(t));
        kin.forward();
        assert!(kin.lowest_collision_point() > -1e-6, "blend frame {t} is in the floor");
        let deepest = kin.self_collisions().iter().map(|(_, _, d)| *d).fold(0.0, f64::max);
        assert!(deepest < 0.02, "blend frame {t} of {lead} is {deepest} m into itself");
        if deepest > 0.0 {
            assert!(warning.contains("blend-in frames touch the robot itself"), "no warning: {warning}");
        }
        if t > 0 {
            for (j, joint) in robot.joints().iter().enumerate() {
                let v = (blended.joint_pos_at(t)[j] - blended.joint_pos_at(t - 1)[j]).abs() * 30.0;
                assert!(v <= joint.velocity_limit_rad_per_sec + 1e-6, "{} at {v} rad/s in frame {t}", joint.name);
            }
        }
    }
}
