//! Training, resuming, exporting and evaluating a tracking policy through the CLI, with the
//! exported ONNX run by ONNX Runtime against the trainer's own policy.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, s, understudy};
use ort::session::Session;
use ort::value::Tensor;
use rand::{Rng, SeedableRng};
use understudy_formats::mjlab_npz::{ExpectedOrder, read_mjlab_npz};
use understudy_learn::{PpoConfig, TchActorCritic, Trainer};
use understudy_robot::Robot;
use understudy_track::{ActionBase, TrackingReference, action_base_offsets};

/// Loads ONNX Runtime once for this test binary (its tests run in parallel).
fn init_onnx_runtime() {
    static INIT: std::sync::Once = std::sync::Once::new();
    INIT.call_once(|| {
        let library = PathBuf::from(env!("UNDERSTUDY_DEPS_DIR")).join("onnxruntime/libonnxruntime.so");
        ort::init_from(library.display().to_string()).commit().unwrap();
    });
}

fn curve_iterations(run: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(run.join("training.csv")).unwrap();
    assert!(text.starts_with("iteration,samples,wall_secs,mean_step_reward"), "{text}");
    text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect()
}

/// The iterations of a run's checkpoint folders, oldest first.
fn kept_checkpoints(run: &Path) -> Vec<u64> {
    let mut kept: Vec<u64> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().strip_prefix("iter_").unwrap().parse().unwrap())
        .collect();
    kept.sort();
    kept
}

/// Width and height from a PNG file's header (after its signature, the IHDR chunk).
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

/// Rows logged per entity, as `rerun rrd print -v` lists them.
#[cfg(feature = "view")]
fn recording_rows(path: &Path, entity: &str) -> usize {
    let rerun = understudy_testdata::check_python().with_file_name("rerun");
    let out = std::process::Command::new(&rerun).args(["rrd", "print", "-v"]).arg(path).output().unwrap();
    assert!(out.status.success(), "rerun rrd print: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.contains(&format!(" - {entity} - data columns")))
        .filter_map(|l| l.split(" with ").nth(1)?.split(' ').next()?.parse::<usize>().ok())
        .sum()
}

/// The trainer's own policy from a run's checkpoint (actor and critic widths given), on `rows`
/// random raw observations, each passed through `prepare(row, obs)` first: the observations and
/// its actions.
fn policy_on_random_observations(
    run: &Path,
    iteration: u32,
    (actor_dim, critic_dim): (usize, usize),
    rows: usize,
    seed: u64,
    prepare: impl Fn(usize, &mut [f32]),
) -> (Vec<f32>, Vec<f32>) {
    let config = PpoConfig::from_toml(&std::fs::read_to_string(run.join("ppo.toml")).unwrap(), "ppo.toml").unwrap();
    let mut trainer = Trainer::new(config.clone(), TchActorCritic::new(actor_dim, critic_dim, 29, &config));
    trainer.resume(&run.join(format!("checkpoints/iter_{iteration:06}"))).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut obs: Vec<f32> = (0..rows * actor_dim).map(|_| rng.gen_range(-2.0..2.0)).collect();
    obs.chunks_exact_mut(actor_dim).enumerate().for_each(|(row, o)| prepare(row, o));
    let actions = trainer.policy_actions(&obs);
    (obs, actions)
}

/// The exported policy run by ONNX Runtime on `obs` (rows of `obs_dim`) at `time` steps: each
/// named output's shape and values.
fn run_exported(
    session: &mut Session,
    obs_dim: usize,
    obs: Vec<f32>,
    time: &[f32],
    names: &[&str],
) -> Vec<(Vec<i64>, Vec<f32>)> {
    let rows = time.len();
    let outputs = session
        .run(ort::inputs![
            "obs" => Tensor::from_array(([rows, obs_dim], obs)).unwrap(),
            "time_step" => Tensor::from_array(([rows, 1], time.to_vec())).unwrap(),
        ])
        .unwrap();
    names
        .iter()
        .map(|name| {
            let (shape, values) = outputs[*name].try_extract_tensor::<f32>().unwrap();
            (shape.to_vec(), values.to_vec())
        })
        .collect()
}

#[test]
fn train_resume_export_and_eval_a_tracking_policy() {
    let dir = tempfile::tempdir().unwrap();
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let motion = dir.path().join("wave.npz");
    ok(&["convert", s(&examples.join("g1_wave.toml")), "-o", s(&motion)]);
    let other = dir.path().join("human_wave_g1.npz");
    ok(&["retarget", s(&examples.join("human/wave_a.toml")), "-o", s(&other)]);
    let ppo = dir.path().join("ppo.toml");
    std::fs::write(&ppo, "steps_per_env = 4\nepochs = 1\nminibatches = 2\nactor_hidden = [32]\ncritic_hidden = [32]\n")
        .unwrap();
    let run = dir.path().join("run");
    let common = ["--envs", "4", "--threads", "1", "--checkpoint-every", "1", "--ppo-config", s(&ppo)];

    let mut args = vec!["train", s(&motion), "-o", s(&run), "--iterations", "2"];
    args.extend(common);
    let out = ok(&args);
    assert!(out.contains("4 instances × 4 steps") && out.contains("actor 599 / critic 780"), "{out}");
    assert_eq!(curve_iterations(&run), vec![1, 2]);
    assert!(run.join("checkpoints/iter_000002/policy.safetensors").is_file());

    // The same command with a higher target resumes; the older checkpoints are pruned to two.
    let mut args = vec!["train", s(&motion), "-o", s(&run), "--iterations", "3"];
    args.extend(common);
    let out = ok(&args);
    assert!(out.contains("resuming from iteration 2"), "{out}");
    assert_eq!(curve_iterations(&run), vec![1, 2, 3]);
    // The curves drawn: four panels (reward, length, body and joint error) in two columns.
    assert_eq!(png_size(&run.join("training.png")), (1520, 1056));
    // The recording has one point per iteration that measured the curve (an iteration in which
    // no episode ended has no episode length).
    #[cfg(feature = "view")]
    {
        let csv = std::fs::read_to_string(run.join("training.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        for curve in ["mean_step_reward", "episode_length", "body_pos_error_m", "joint_pos_error_rad"] {
            let column = header.iter().position(|h| *h == curve).unwrap();
            let measured = csv.lines().skip(1).filter(|l| !l.split(',').nth(column).unwrap().is_empty()).count();
            assert_eq!(recording_rows(&run.join("training.rrd"), &format!("/curves/{curve}")), measured, "{curve}");
        }
        assert_eq!(recording_rows(&run.join("training.rrd"), "/curves/mean_step_reward"), 3);
    }
    assert!(!run.join("checkpoints/iter_000001").exists() && run.join("checkpoints/iter_000003").is_dir());

    // With `--keep-every`, the checkpoint a run stopped on outlives a resume's pruning (here
    // iteration 2 of 5, on no multiple of 10); those between are pruned as before.
    let ended = dir.path().join("ended");
    for iterations in ["2", "5"] {
        let mut args = vec!["train", s(&motion), "-o", s(&ended), "--iterations", iterations, "--keep-every", "10"];
        args.extend(common);
        ok(&args);
    }
    assert_eq!(kept_checkpoints(&ended), vec![2, 4, 5]);
    let why = std::fs::read_to_string(ended.join("checkpoints/iter_000002/stopped.txt")).unwrap();
    assert!(why.contains("reached --iterations"), "{why}");
    assert!(!ended.join("checkpoints/iter_000004/stopped.txt").exists());

    // Resuming continues the environments' episodes too: the same policy and curve, bit for bit,
    // as three iterations in one go.
    // (`--keep-every 1` keeps the checkpoint the other run pruned.)
    let straight = dir.path().join("straight");
    let mut args = vec!["train", s(&motion), "-o", s(&straight), "--iterations", "3", "--keep-every", "1"];
    args.extend(common);
    ok(&args);
    assert!(straight.join("checkpoints/iter_000001/trainer.json").is_file());
    // Every kept checkpoint, oldest first, each on the same trials as when evaluated alone.
    let json = |args: &[&str]| -> serde_json::Value { serde_json::from_str(&ok(args)).unwrap() };
    let sweep = json(&["eval", s(&straight), "--checkpoints", "--episodes", "2", "--json"]);
    let column =
        |key: &str| -> Vec<u64> { sweep.as_array().unwrap().iter().map(|r| r[key].as_u64().unwrap()).collect() };
    assert_eq!(column("iteration"), vec![1, 2, 3]);
    assert_eq!(column("samples"), vec![16, 32, 48]);
    let second = straight.join("checkpoints/iter_000002");
    let alone = json(&["eval", s(&second), "--episodes", "2", "--json"]);
    assert_eq!(sweep[1]["errors"], alone["errors"]);
    assert_eq!(sweep[1]["success_rate"], alone["success_rate"]);
    // The run's own seed draws the same trials; another seed draws others.
    let args = |seed| ["eval", s(&second), "--episodes", "2", "--json", "--seed", seed];
    let (same, reseeded) = (json(&args("0")), json(&args("7")));
    assert_eq!((alone["seed"].as_u64(), same["seed"].as_u64(), reseeded["seed"].as_u64()), (Some(0), Some(0), Some(7)));
    assert_eq!(same["per_episode"], alone["per_episode"]);
    assert_ne!(reseeded["per_episode"], alone["per_episode"], "another seed, other start noise");
    // One thread (beside a training run) gives the same trials as one per core.
    let one_thread = json(&["eval", s(&second), "--episodes", "2", "--json", "--threads", "1"]);
    assert_eq!(one_thread["per_episode"], alone["per_episode"]);
    let out = understudy(&["eval", s(&second), "--episodes", "1", "--threads", "0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--threads must be at least 1"), "{stderr}");
    let out = understudy(&["eval", s(&second), "--episodes", "1", "--payload-kg=-0.5"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--payload-kg -0.5 is not a mass"), "{stderr}");
    // A checkpoint named without the folder's zero padding is the same one; one not kept is an
    // error that lists the kept ones.
    let unpadded = json(&["eval", s(&straight.join("checkpoints/iter_2")), "--episodes", "2", "--json"]);
    assert_eq!(unpadded["errors"], alone["errors"]);
    let out = understudy(&["eval", s(&straight.join("checkpoints/iter_9")), "--episodes", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("no checkpoint of iteration 9") && stderr.contains("1, 2, 3"),
        "{stderr}"
    );
    assert_ne!(sweep[0]["errors"], sweep[2]["errors"], "each checkpoint's own policy");
    let text = ok(&["eval", s(&straight), "--checkpoints", "--episodes", "1"]);
    assert!(text.contains("3 checkpoints of") && text.contains("best: iteration"), "{text}");
    for (args, expected) in [
        (vec![s(&second)], "is one policy"),
        (vec![s(&straight), "--plots", s(dir.path())], "--plots draws one policy's episode"),
    ] {
        let mut args = [vec!["eval", "--checkpoints"], args].concat();
        args.extend(["--episodes", "1"]);
        let out = understudy(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(expected) && stderr.contains("hint:"), "{stderr}");
    }
    let weights = |run: &Path| std::fs::read(run.join("checkpoints/iter_000003/policy.safetensors")).unwrap();
    assert!(weights(&run) == weights(&straight), "a resumed run's policy differs from an uninterrupted one's");
    let learning = |run: &Path| -> Vec<String> {
        // Everything but the wall-clock columns (wall_secs and the timings at the end).
        let text = std::fs::read_to_string(run.join("training.csv")).unwrap();
        text.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 2 && *i < 16)
                    .map(|(_, v)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(learning(&run), learning(&straight));

    // Another motion into the same run folder is refused.
    let out = understudy(&["train", s(&other), "-o", s(&run)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("not on this motion") && stderr.contains("hint:"), "{stderr}");

    // A branch: a new run from this one's newest checkpoint, under another PPO config.
    let branch_ppo = dir.path().join("branch_ppo.toml");
    std::fs::write(
        &branch_ppo,
        "steps_per_env = 4\nepochs = 2\nminibatches = 2\nactor_hidden = [32]\ncritic_hidden = [32]\ndesired_kl = 0.02\n",
    )
    .unwrap();
    let branch = dir.path().join("branch");
    let branch_args = |init_from: &Path, ppo: &Path, until: &'static str| {
        let mut args = vec!["train", s(&motion), "-o", s(&branch), "--iterations", until, "--init-from"];
        args.extend([s(init_from), "--envs", "4", "--threads", "1", "--ppo-config", s(ppo)]);
        args.iter().map(|a| a.to_string()).collect::<Vec<String>>()
    };
    fn as_strs(args: &[String]) -> Vec<&str> {
        args.iter().map(String::as_str).collect()
    }
    let args = branch_args(&run, &branch_ppo, "5");
    let out = ok(&as_strs(&args));
    assert!(out.contains("starting from") && out.contains("iteration 3, 48 samples"), "{out}");
    // Its curves begin with the source's three rows; its counts go on from there.
    assert_eq!(curve_iterations(&branch), vec![1, 2, 3, 4, 5]);
    let first_rows = |run: &Path| -> Vec<String> {
        std::fs::read_to_string(run.join("training.csv")).unwrap().lines().take(4).map(str::to_owned).collect()
    };
    assert_eq!(first_rows(&branch), first_rows(&run));
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(branch.join("run.json")).unwrap()).unwrap();
    assert_eq!(spec["init_from"]["iteration"], 3);
    assert!(spec["init_from"]["checkpoint"].as_str().unwrap().ends_with("iter_000003"), "{spec}");
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(branch.join("checkpoints/iter_000005/trainer.json")).unwrap())
            .unwrap();
    assert_eq!((state["config"]["desired_kl"].as_f64(), state["config"]["epochs"].as_u64()), (Some(0.02), Some(2)));
    assert_eq!(state["samples"], 5 * 16);
    // Re-running resumes the branch from its own checkpoint, not from the source again.
    let out = ok(&as_strs(&branch_args(&run, &branch_ppo, "6")));
    assert!(out.contains("resuming from iteration 5") && !out.contains("starting from"), "{out}");

    // A source without a checkpoint, and one whose networks differ, are refused before any run
    // folder is written.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let wide_ppo = dir.path().join("wide_ppo.toml");
    std::fs::write(&wide_ppo, "steps_per_env = 4\nactor_hidden = [16]\ncritic_hidden = [16]\n").unwrap();
    for (source, ppo, expected) in [(&empty, &branch_ppo, "run.json"), (&run, &wide_ppo, "[16]")] {
        let _ = std::fs::remove_dir_all(&branch);
        let out = understudy(&as_strs(&branch_args(source, ppo, "5")));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(expected) && stderr.contains("hint:"), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!branch.exists(), "a refused branch leaves no run folder");
    }

    let onnx = dir.path().join("policy.onnx");
    let out = ok(&["export", s(&run), "-o", s(&onnx)]);
    assert!(out.contains("iteration 3") && out.contains("obs 599 → actions 29"), "{out}");

    init_onnx_runtime();
    let mut session = Session::builder().unwrap().commit_from_file(&onnx).unwrap();
    let meta = session.metadata().unwrap();
    let field = |key: &str| meta.custom(key).unwrap().unwrap_or_else(|| panic!("no metadata `{key}`"));
    let robot = Robot::from_name("g1").unwrap();
    assert_eq!(
        field("joint_names").split(',').collect::<Vec<_>>(),
        robot.joint_names().iter().map(String::as_str).collect::<Vec<_>>()
    );
    assert_eq!(field("observation_names").split(',').count(), 599);
    assert_eq!(field("body_names").split(',').count(), 14);
    assert_eq!(field("anchor_body_name"), "torso_link");
    for key in ["joint_stiffness", "joint_damping", "default_joint_pos", "action_scale"] {
        let values: Vec<f64> = field(key).split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(values.len(), 29, "{key}");
    }
    assert_eq!(
        field("default_joint_pos").split(',').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<_>>(),
        robot.default_joint_pos()
    );
    drop(meta);

    // The trainer's own policy from the newest checkpoint, on the same (raw) observations.
    let rows = 5;
    let (obs, expected) = policy_on_random_observations(&run, 3, (599, 780), rows, 11, |_, _| {});
    let reference =
        read_mjlab_npz(&motion, ExpectedOrder { joints: robot.joint_names(), bodies: robot.body_names() }).unwrap();
    let frames = reference.motion.frames();
    let time: Vec<f32> = vec![0.0, 1.0, 17.0, (frames - 1) as f32, 1e6];
    let [(_, actions), (shape, joint_pos), (quat_shape, _)]: [_; 3] =
        run_exported(&mut session, 599, obs, &time, &["actions", "joint_pos", "body_quat_w"]).try_into().unwrap();
    let worst = actions.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "ONNX Runtime's actions differ from the trainer's by {worst}");
    assert_eq!(shape, vec![rows as i64, 29]);
    for (row, &t) in time.iter().enumerate() {
        let frame = (t as usize).min(frames - 1);
        for (j, &q) in reference.motion.joint_pos_at(frame).iter().enumerate() {
            assert!((f64::from(joint_pos[row * 29 + j]) - q).abs() < 1e-6, "joint_pos at step {t}, joint {j}");
        }
    }
    assert_eq!(quat_shape, vec![rows as i64, 14, 4]);

    let report: serde_json::Value =
        serde_json::from_str(&ok(&["eval", s(&run), "--episodes", "2", "--payload-kg", "0.5", "--json"])).unwrap();
    assert_eq!(report["episodes"], 2);
    assert_eq!(report["payload_kg"], 0.5);
    let success = report["success_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&success));
    for key in [
        "body_pos_m",
        "upper_body_pos_m",
        "lower_body_pos_m",
        "joint_pos_rad",
        "end_effector_pos_m",
        "anchored_body_pos_m",
        "anchored_upper_body_pos_m",
        "anchored_lower_body_pos_m",
    ] {
        let value = report["errors"][key].as_f64().unwrap();
        assert!(value.is_finite() && value > 0.0 && value < 2.0, "{key} = {value}");
    }

    // Where the error sits: per body (their mean is the anchored error), and frame by frame (the
    // trials' steps, each counted once).
    let per_body = report["anchored_per_body"].as_array().unwrap();
    assert!(per_body.len() > 20, "{per_body:?}");
    let body_mean = per_body.iter().map(|b| b["anchored_m"].as_f64().unwrap()).sum::<f64>() / per_body.len() as f64;
    let anchored = report["errors"]["anchored_body_pos_m"].as_f64().unwrap();
    assert!((body_mean - anchored).abs() < 1e-9, "{body_mean} against {anchored}");
    let over_time = &report["over_time"];
    let trials: Vec<u64> = over_time["trials"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    let steps: u64 = report["per_episode"].as_array().unwrap().iter().map(|e| e["steps"].as_u64().unwrap() - 1).sum();
    assert_eq!(trials.iter().sum::<u64>(), steps);
    assert!(trials.windows(2).all(|w| w[0] >= w[1]) && trials[0] <= 2, "{trials:?}");
    assert_eq!(over_time["anchored_lower_body_pos_m"].as_array().unwrap().len(), trials.len());
    let text = ok(&["eval", s(&run), "--episodes", "2"]);
    assert!(text.lines().any(|l| l.trim().starts_with("largest") && l.matches(" m").count() == 3), "{text}");

    // Each trial's ending, and in the text a tally of them that covers every trial.
    for episode in report["per_episode"].as_array().unwrap() {
        let end = episode["end"].as_str().unwrap();
        let failed = ["anchor_height", "anchor_tilt", "end_effector_height", "diverged"].contains(&end);
        assert!(failed || ["end_of_reference", "time_limit"].contains(&end), "{episode}");
        assert_eq!(episode["success"].as_bool().unwrap(), !failed, "{episode}");
    }
    let text = ok(&["eval", s(&run), "--episodes", "3"]);
    let tally = text.lines().find_map(|l| l.trim().strip_prefix("ended")).unwrap_or_else(|| panic!("{text}"));
    let counted: usize =
        tally.split(", ").map(|kind| kind.trim().split(" × ").next().unwrap().parse::<usize>().unwrap()).sum();
    assert_eq!(counted, 3, "{tally}");

    // A checkpoint folder in place of the run evaluates that checkpoint, not the newest.
    let older = run.join("checkpoints/iter_000002");
    let pinned: serde_json::Value =
        serde_json::from_str(&ok(&["eval", s(&older), "--episodes", "1", "--clean", "--json"])).unwrap();
    assert_eq!(pinned["iteration"], 2);
    assert_eq!(report["iteration"], 3);
    let older_onnx = dir.path().join("older.onnx");
    assert!(ok(&["export", s(&older), "-o", s(&older_onnx)]).contains("iteration 2"));
    // Training into a checkpoint folder is refused, naming the run to resume instead.
    let out = understudy(&["train", s(&motion), "-o", s(&older)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("checkpoint") && stderr.contains(s(&run)), "{stderr}");

    // The seed's figures, and the torques against the same episode without the payload.
    let plots = dir.path().join("plots");
    let out = understudy(&["eval", s(&run), "--episodes", "2", "--payload-kg", "0.5", "--plots", s(&plots)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let steps = report["per_episode"][0]["steps"].as_u64().unwrap();
    assert!(steps > 1, "the first episode lasted {steps} steps");
    // Six joints in three columns; four hands and feet in two; the error bars one chart.
    assert_eq!(png_size(&plots.join("joints_upper.png")), (2240, 1056));
    assert_eq!(png_size(&plots.join("joints_lower.png")), (2240, 1056));
    assert_eq!(png_size(&plots.join("torques.png")), (2240, 1056));
    assert_eq!(png_size(&plots.join("hands_feet_height.png")), (1520, 1056));
    assert_eq!(png_size(&plots.join("errors.png")), (1440, 640));
    assert_eq!(png_size(&plots.join("errors_over_time.png")), (2240, 576));

    let recording = dir.path().join("eval.rrd");
    let out = understudy(&["eval", s(&run), "--episodes", "1", "--recording", s(&recording)]);
    #[cfg(feature = "view")]
    {
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let frames = reference.motion.frames();
        assert_eq!(recording_rows(&recording, "/world/reference/pelvis"), frames);
        let executed = recording_rows(&recording, "/world/policy/pelvis");
        assert!(executed >= 1 && executed < frames, "{executed} executed steps of {frames}");
    }
    #[cfg(not(feature = "view"))]
    {
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains("--features view"), "{stderr}");
        assert!(!recording.exists());
    }
}

#[test]
fn a_stitched_sequence_trains_with_its_clips_as_start_bins() {
    let dir = tempfile::tempdir().unwrap();
    // The keyframed wave is read as it is: any motion file will do, authored keyframes included.
    let wave = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/g1_wave.toml");
    let sequence = dir.path().join("twice.npz");
    ok(&["stitch", s(&wave), s(&wave), "-o", s(&sequence)]);
    let run = dir.path().join("run");
    let out = ok(&["train", s(&sequence), "-o", s(&run), "--envs", "2", "--iterations", "1", "--threads", "1"]);
    // Two clips and the transition between them.
    assert!(out.contains("3 clips") && out.contains("1 thread,"), "{out}");

    // Evaluated, each segment also runs from its own first frame: the three cover the sequence.
    let json: serde_json::Value = serde_json::from_str(&ok(&["eval", s(&run), "--episodes", "3", "--json"])).unwrap();
    let segments = json["per_segment"].as_array().unwrap();
    let names: Vec<&str> = segments.iter().map(|g| g["name"].as_str().unwrap()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert_eq!(names[0], names[2], "the wave twice: {names:?}");
    let frame = |g: &serde_json::Value, key: &str| g[key].as_u64().unwrap();
    assert_eq!(frame(&segments[0], "start_frame"), 0);
    for pair in segments.windows(2) {
        assert_eq!(frame(&pair[0], "end_frame"), frame(&pair[1], "start_frame"), "{segments:?}");
    }
    assert_eq!(frame(&segments[2], "end_frame"), json["reference_steps"].as_u64().unwrap() + 1);
    for g in segments {
        let length = (frame(g, "end_frame") - frame(g, "start_frame")) as f64;
        let (rate, steps) = (g["success_rate"].as_f64().unwrap(), g["mean_steps"].as_f64().unwrap());
        assert!((0.0..=1.0).contains(&rate) && steps >= 1.0 && steps <= length + 1.0, "{g}");
        assert!(g["errors"]["body_pos_m"].as_f64().unwrap() > 0.0, "{g}");
        let spread = g["body_pos_std_m"].as_f64().unwrap();
        assert!((0.0..g["errors"]["body_pos_m"].as_f64().unwrap() * 3.0).contains(&spread), "{g}");
    }
}

#[test]
fn a_policy_acting_relative_to_the_reference_exports_actions_a_deployer_applies_to_the_default_pose_and_feeds_back() {
    for (base, action_base) in [
        ("reference", ActionBase::Reference),
        ("feedforward", ActionBase::Feedforward),
        ("inverse_dynamics", ActionBase::InverseDynamics),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let motion = dir.path().join("wave.npz");
        ok(&[
            "convert",
            s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/g1_wave.toml")),
            "-o",
            s(&motion),
        ]);
        let env_config = dir.path().join("env.toml");
        std::fs::write(&env_config, format!("observations = \"beyondmimic\"\naction_base = \"{base}\"\n")).unwrap();
        let ppo = dir.path().join("ppo.toml");
        std::fs::write(
            &ppo,
            "steps_per_env = 4\nepochs = 1\nminibatches = 2\nactor_hidden = [32]\ncritic_hidden = [32]\n",
        )
        .unwrap();
        let run = dir.path().join("run");
        ok(&[
            "train",
            s(&motion),
            "-o",
            s(&run),
            "--envs",
            "2",
            "--iterations",
            "1",
            "--threads",
            "1",
            "--env-config",
            s(&env_config),
            "--ppo-config",
            s(&ppo),
        ]);
        let onnx = dir.path().join("policy.onnx");
        ok(&["export", s(&run), "-o", s(&onnx)]);

        // In closed loop, the exported policy through ONNX Runtime, its actions applied to the
        // default pose and fed back, tracks as the checkpoint does in training's own terms.
        let eval = |source: &Path| -> serde_json::Value {
            let args = ["eval", s(source), s(&motion), "--clean", "--episodes", "1", "--json"];
            serde_json::from_str(&ok(&args)).unwrap()
        };
        let (trained, exported) = (eval(&run), eval(&onnx));
        let trained_steps = trained["per_episode"][0]["steps"].as_i64().unwrap();
        let exported_steps = exported["per_episode"][0]["steps"].as_i64().unwrap();
        assert!(trained_steps > 10 && (trained_steps - exported_steps).abs() <= 1, "{trained} against {exported}");
        for key in ["body_pos_m", "joint_pos_rad"] {
            let (a, b) = (trained["errors"][key].as_f64().unwrap(), exported["errors"][key].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-3 * a.max(0.01), "{base}: {key} {a} against {b} exported");
        }

        init_onnx_runtime();
        let mut session = Session::builder().unwrap().commit_from_file(&onnx).unwrap();
        let meta = session.metadata().unwrap();
        assert!(meta.custom("action_base").unwrap().unwrap().starts_with(base));
        let names = meta.custom("observation_names").unwrap().unwrap();
        drop(meta);
        // The previous action, where the metadata names it.
        let at = names.split(',').position(|n| n == "actions[0]").unwrap();
        let robot = Robot::from_name("g1").unwrap();
        let reference =
            read_mjlab_npz(&motion, ExpectedOrder { joints: robot.joint_names(), bodies: robot.body_names() }).unwrap();
        let frames = reference.motion.frames();
        let tracking = TrackingReference::new(&robot, &reference.motion, &[], reference.motion.fps()).unwrap();
        let offsets = action_base_offsets(&robot, &tracking, action_base).unwrap();
        // The offset at step t, in action units: the action base at the frame the step heads to.
        let offset = |t: usize, j: usize| {
            let next = (t + 1).min(frames - 1);
            offsets[next * 29 + j] / robot.joints()[j].action_scale
        };
        let time: Vec<f32> = vec![0.0, 1.0, 10.0, (frames - 2) as f32, (frames - 1) as f32];
        // Both sides start an episode from zero previous actions.
        let (obs, policy) = policy_on_random_observations(&run, 1, (160, 286), time.len(), 3, |row, o| {
            if row == 0 {
                o[at..at + 29].fill(0.0);
            }
        });
        // A deployer feeds back its previous `actions` output: the policy's own previous action
        // plus the offset of the step before.
        let mut deployed_obs = obs.clone();
        for (row, &t) in time.iter().enumerate().skip(1) {
            for j in 0..29 {
                deployed_obs[row * 160 + at + j] += offset(t as usize - 1, j) as f32;
            }
        }
        let [(_, actions)]: [_; 1] =
            run_exported(&mut session, 160, deployed_obs, &time, &["actions"]).try_into().unwrap();
        // A deployer's target, default + scale · action, is the environment's: the action base at
        // the step the policy steers to (the reference pose, plus the feed-forward or the inverse
        // dynamics), plus scale times the network's output.
        for (row, &t) in time.iter().enumerate() {
            let next = (t as usize + 1).min(frames - 1);
            let pose = reference.motion.joint_pos_at(next);
            for (j, joint) in robot.joints().iter().enumerate() {
                let offset = offsets[next * 29 + j];
                if action_base == ActionBase::Reference {
                    assert!((joint.default_rad + offset - pose[j]).abs() < 1e-12);
                }
                let deployed = joint.default_rad + joint.action_scale * f64::from(actions[row * 29 + j]);
                let trained = joint.default_rad + offset + joint.action_scale * f64::from(policy[row * 29 + j]);
                assert!((deployed - trained).abs() < 1e-5, "{base}, step {t}, joint {j}: {deployed} ≠ {trained}");
            }
        }
    }
}

#[test]
fn eval_and_export_name_a_folder_that_is_not_a_run() {
    let dir = tempfile::tempdir().unwrap();
    for args in [vec!["eval", s(dir.path())], vec!["export", s(dir.path()), "-o", "x.onnx"]] {
        let out = understudy(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains("run.json") && stderr.contains("hint: "), "{stderr}");
        assert!(!stderr.contains("panicked"));
    }
    // An ONNX file that is not an exported policy (the pose model), and one without its motion.
    let pose_model = understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx");
    let motion = dir.path().join("wave.npz");
    ok(&["convert", s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/g1_wave.toml")), "-o", s(&motion)]);
    for (args, expected) in [
        (vec!["eval", s(&pose_model), s(&motion)], "no input `obs`"),
        (vec!["eval", s(&pose_model)], "no motion was given"),
    ] {
        let out = understudy(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(expected) && stderr.contains("hint: "), "{stderr}");
        assert!(!stderr.contains("panicked"));
    }
}

#[test]
fn a_run_that_cannot_start_leaves_nothing_to_resume() {
    let dir = tempfile::tempdir().unwrap();
    let truncated = dir.path().join("truncated.npz");
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let motion = dir.path().join("wave.npz");
    ok(&["convert", s(&examples.join("g1_wave.toml")), "-o", s(&motion)]);
    std::fs::write(&truncated, &std::fs::read(&motion).unwrap()[..1000]).unwrap();
    let human = examples.join("human/wave_a.toml");
    let made = dir.path().join("made");
    std::fs::create_dir(&made).unwrap();
    // A motion that is not an npz, and a human motion where a robot's is needed; into a new
    // folder and into one the user made.
    for (bad, expected) in [(&truncated, "not an npz archive"), (&human, "robot")] {
        for (run, folder_existed) in [(dir.path().join("new"), false), (made.clone(), true)] {
            let out =
                understudy(&["train", s(bad), "-o", s(&run), "--envs", "2", "--iterations", "1", "--threads", "1"]);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success() && stderr.contains(expected) && stderr.contains("hint:"), "{stderr}");
            assert!(!stderr.contains("panicked"), "{stderr}");
            assert_eq!(run.exists(), folder_existed, "{}", run.display());
            if folder_existed {
                assert_eq!(std::fs::read_dir(&run).unwrap().count(), 0, "nothing written into {}", run.display());
            }
        }
    }
    // No threads at all is refused before anything is written.
    let out = understudy(&["train", s(&motion), "-o", s(&made), "--envs", "2", "--iterations", "1", "--threads", "0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--threads must be at least 1"), "{stderr}");
    assert_eq!(std::fs::read_dir(&made).unwrap().count(), 0, "nothing written into {}", made.display());
    // So the same folder then takes the right motion as a new run, not as a resume of the wrong one.
    let out = ok(&["train", s(&motion), "-o", s(&made), "--envs", "2", "--iterations", "1", "--threads", "1"]);
    assert!(out.contains("training g1") && !out.contains("resuming"), "{out}");
    assert_eq!(curve_iterations(&made), vec![1]);
}
