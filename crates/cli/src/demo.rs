//! `understudy demo`: the built-in examples, end to end, offline. It authors a G1 clip from
//! keyframes, writes it in every robot format the trainers and retargeters use, reads each file
//! back and checks it against forward kinematics, writes the robot's MJCF; then it writes the
//! human clips the project authors (`examples/human/*.toml`) as BVH and runs `understudy
//! pipeline` on `examples/demo_tasks.toml`: two tasks, five clips (one a tracking glitch the judge
//! must reject), plus a third task from a real video when `cargo xtask setup` has fetched it
//! (extracted with the lite pose model), stitched, trained briefly, evaluated, exported, and the
//! report in `DIR/report.html`.

use std::path::Path;
use std::time::Instant;

use understudy_formats::any::AnyMotion;
use understudy_motion::RobotMotion;
use understudy_robot::{Kinematics, Robot};

use crate::failure::{Failure, Outcome};
use crate::keyframes::KeyframeClip;
use crate::{OutputFormat, ReadArgs, convert, input};

const WAVE: &str = include_str!("../../../examples/g1_wave.toml");
const TASKS: &str = include_str!("../../../examples/demo_tasks.toml");

pub fn run(dir: &Path) -> Outcome {
    let started = Instant::now();
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::new(format!("cannot create {}: {e}", dir.display()), "choose another -o folder"))?;
    write_prompts(dir)?;
    let clip = KeyframeClip::from_toml(WAVE, "examples/g1_wave.toml")?;
    let robot = Robot::from_name(&clip.robot)?;
    println!(
        "robot    {}: nq {} nv {} nu {}, {:.2} kg, {} bodies",
        robot.name(),
        robot.nq(),
        robot.nv(),
        robot.nu(),
        robot.total_mass_kg(),
        robot.body_names().len()
    );
    let motion = clip.sample(&robot)?;
    println!(
        "authored wave: {} frames at {} fps ({:.1} s) from {} keyframes",
        motion.frames(),
        motion.fps(),
        motion.duration_secs(),
        clip.keys.len()
    );
    report_hand_height(&robot, &motion);

    let args = ReadArgs {
        robot: robot.name().to_owned(),
        input_fps: motion.fps().get(),
        bvh_units: crate::BvhUnits::Auto,
        body_model: None,
    };
    let outputs = [
        ("wave.csv", OutputFormat::Csv, None),
        ("wave.npz", OutputFormat::Npz, Some(convert::MJLAB_FPS)),
        ("wave.pkl", OutputFormat::Pkl, None),
        ("wave.umotion", OutputFormat::Native, None),
    ];
    println!();
    println!("  {:<14} {:<12} {:>6} {:>5}  check", "file", "format", "frames", "fps");
    for (name, format, fps) in outputs {
        let path = dir.join(name);
        let written = match fps {
            Some(f) => motion.resample(understudy_motion::Fps::new(f).map_err(|e| Failure::new(e.to_string(), ""))?),
            None => motion.clone(),
        };
        convert::write_robot(&path, format, &written, &robot)?;
        let back = input::read(&path, &args)?;
        let AnyMotion::Robot(read) = &back.loaded.motion else {
            return Err(Failure::new(format!("{name} read back as human motion"), "this is a bug in understudy"));
        };
        let worst_joint =
            read.joint_pos().iter().zip(written.joint_pos()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let check = match &back.loaded.kinematics {
            Some(k) => format!(
                "joints ±{worst_joint:.1e} rad, bodies vs FK ±{:.1e} m",
                input::worst_body_position_error(&robot, read, &k.body_pos)
            ),
            None => format!("joints ±{worst_joint:.1e} rad"),
        };
        println!("  {:<14} {:<12} {:>6} {:>5}  {check}", name, back.loaded.format.name(), read.frames(), read.fps());
    }
    retarget_human_example(dir, &robot)?;

    let scene = dir.join("g1_scene.xml");
    crate::robot_cmd::write_mjcf(&robot, &scene)?;
    println!("  {:<14} MJCF with actuators, floor, options, default keyframe", "g1_scene.xml");
    pipeline_example(dir)?;
    println!();
    println!("done in {:.1} s; outputs in {}", started.elapsed().as_secs_f64(), dir.display());
    Ok(())
}

/// A few PPO iterations on the wave, exported and evaluated: the learning chain end to end, not a
/// trained policy (that takes hours here: `understudy train wave.npz -o run --budget-mins 120`).
/// The generation stage without a generator: the prompts `understudy generate` would send for the
/// demo's task, written out (sending them needs a key or a ComfyUI server).
fn write_prompts(dir: &Path) -> Outcome {
    const TASK: &str = "a person waves with the right hand";
    const VARIATIONS: u32 = 3;
    let prompts = understudy_generate::Prompts::built_in();
    let text: String =
        (1..=VARIATIONS).map(|i| format!("variation {i}:\n{}\n\n", prompts.job_prompts(TASK, i, 0).prompt)).collect();
    let path = dir.join("prompts.txt");
    std::fs::write(&path, text)
        .map_err(|e| Failure::new(format!("cannot write {}: {e}", path.display()), "choose another -o folder"))?;
    println!(
        "prompts  {VARIATIONS} variations of \"{TASK}\" → prompts.txt (`understudy generate` sends them to Veo, Vertex AI or ComfyUI)"
    );
    Ok(())
}

/// The pipeline on the authored human clips: `DIR/inputs/*.bvh`, `DIR/tasks.toml`, and the run
/// (its store, `tasks/`, `batch.csv` and `report.html`) in `DIR` itself.
fn pipeline_example(dir: &Path) -> Outcome {
    println!();
    println!("pipeline (examples/demo_tasks.toml; a short training, see docs/RESULTS.md for real ones):");
    let inputs = dir.join("inputs");
    std::fs::create_dir_all(&inputs)
        .map_err(|e| Failure::new(format!("cannot create {}: {e}", inputs.display()), "choose another -o folder"))?;
    for (name, text) in crate::human_example::BUILT_IN {
        let motion =
            crate::human_example::HumanKeyframes::from_toml(text, &format!("examples/human/{name}"))?.sample()?;
        let bvh = inputs.join(Path::new(name).with_extension("bvh"));
        understudy_formats::bvh::write_bvh(&bvh, &motion)?;
    }
    let tasks = dir.join("tasks.toml");
    let mut text = TASKS.to_owned();
    match demo_video() {
        Ok(video) => text.push_str(&video_task(&video)),
        Err(why) => println!("  (no video task: {why})"),
    }
    std::fs::write(&tasks, text)
        .map_err(|e| Failure::new(format!("cannot write {}: {e}", tasks.display()), "choose another -o folder"))?;
    crate::pipeline::run(&crate::pipeline::PipelineArgs {
        tasks: &tasks,
        output: dir,
        shard: None,
        overrides: crate::pipeline::Overrides::default(),
        command: format!("understudy pipeline {} -o {}", tasks.display(), dir.display()),
    })
}

/// The demo's video (Pose2Sim's, fetched by `cargo xtask setup`), when it and the lite pose model
/// are there.
fn demo_video() -> Result<std::path::PathBuf, String> {
    let video = understudy_vision::model::deps_dir()
        .map(|d| d.join("demo/pose2sim_cam01.mp4"))
        .filter(|p| p.is_file())
        .ok_or("the demo's video is missing; `cargo xtask setup` fetches it into .deps/demo")?;
    understudy_vision::model::resolve_model("lite").map_err(|e| format!("{e}; `cargo xtask setup` makes it"))?;
    Ok(video)
}

/// A third task from a real video: extracted with the lite model, then like the others.
fn video_task(video: &Path) -> String {
    let path = toml::Value::String(video.display().to_string());
    format!(
        "\n# Added by `understudy demo`: a task from a real video (Pose2Sim's demo, BSD-3-Clause), extracted\n\
         # with the lite pose model.\n\
         [extract]\nmodel = \"lite\"\n\n\
         [[task]]\nname = \"step\"\nprompt = \"a person steps across a force plate\"\nvideos = [{path}]\n"
    )
}

/// The authored human wave: BVH out and back in, retargeted, written as an mjlab npz.
fn retarget_human_example(dir: &Path, robot: &Robot) -> Outcome {
    let human = crate::human_example::wave()?;
    let bvh = dir.join("human_wave.bvh");
    understudy_formats::bvh::write_bvh(&bvh, &human)?;
    let read = understudy_formats::bvh::read_bvh(&bvh, understudy_formats::bvh::BvhOptions::default())?.motion;
    let preset =
        understudy_retarget::detect_preset(read.skeleton()).map_err(|e| Failure::new(e.to_string(), e.hint()))?;
    let map = understudy_retarget::RetargetMap::resolve(robot.name(), robot).map_err(|e| Failure::new(e, ""))?;
    let result = understudy_retarget::retarget(robot, &map, &preset, &read)
        .map_err(|e| Failure::new(e.to_string(), e.hint()))?;
    let npz = dir.join("human_wave_g1.npz");
    convert::write_mjlab_npz(&npz, &result.motion, robot)?;
    let q = &result.report;
    println!();
    println!(
        "  {:<18} authored human wave, {} frames, read back as `{}`",
        "human_wave.bvh",
        read.frames(),
        preset.family
    );
    println!(
        "  {:<18} retargeted: keypoint error {:.3} m mean, joint margin {:.3} rad, speed ≤ {:.0} % of limits, foot slide {:.3} m/s, {} self-collisions",
        "human_wave_g1.npz",
        q.keypoint_error_mean_m,
        q.joints.joint_limit_margin_rad,
        100.0 * q.joints.max_speed_to_limit,
        q.feet.foot_slide_median_m_per_sec,
        q.self_collisions.len()
    );
    Ok(())
}

fn report_hand_height(robot: &Robot, motion: &RobotMotion) {
    let (Some(right), Some(head)) = (robot.end_effector("right_hand"), robot.body_index("torso_link")) else { return };
    let mut kin = Kinematics::new(robot);
    let mut peak = f64::NEG_INFINITY;
    let mut torso = 0.0;
    for t in 0..motion.frames() {
        kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
        kin.forward();
        peak = peak.max(kin.body_pos(right).z);
        torso = kin.body_pos(head).z;
    }
    println!("right hand peaks at {peak:.2} m (torso frame at {torso:.2} m)");
}
