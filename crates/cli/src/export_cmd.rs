//! `understudy export RUN_DIR -o policy.onnx`: the trained policy in BeyondMimic's deployment
//! layout — `obs` and `time_step` in; `actions` and the reference at that step (`joint_pos`,
//! `joint_vel`, `body_pos_w`, `body_quat_w`, `body_lin_vel_w`, `body_ang_vel_w` of the tracked
//! bodies, world frame, quaternions w-first) out; the observation normalizer inside; metadata
//! strings naming joints, gains, default pose, action scales, anchor, bodies and every observation
//! dimension, so a layout mismatch can be caught before it reaches hardware.

use std::path::Path;
use std::sync::Arc;

use understudy_learn::VecEnv;
use understudy_learn::onnx::TimeTable;
use understudy_track::{ActionBase, ObsTerm, ObservationSet, TaskSpec, TrackingEnv, TrackingReference};

use crate::failure::{Failure, Outcome};
use crate::policy_run::{Run, control_fps, load_motion, sha256_file, tracking_env};

fn list<T: std::fmt::Display>(items: impl IntoIterator<Item = T>) -> String {
    items.into_iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")
}

/// Per time step, the action base's offset from the default pose at the frame the step heads to,
/// in action units: what the graph adds so a deployer's `default + scale · a` gives the trained
/// targets. `None` for the default base.
fn action_offset(env: &TrackingEnv, reference: &TrackingReference, spec: &TaskSpec) -> Option<TimeTable> {
    let mut data = Vec::with_capacity(reference.frames() * spec.joint_count);
    for t in 0..reference.frames() {
        let offset = env.action_base_offset(reference.next_frame(t))?;
        data.extend(offset.iter().zip(&spec.action_scale).map(|(o, scale)| (o / scale) as f32));
    }
    Some(TimeTable { name: "action_offset".into(), row_shape: vec![spec.joint_count], data })
}

pub fn run(run_dir: &Path, output: &Path) -> Outcome {
    let run = Run::open(run_dir)?;
    if sha256_file(&run.spec.motion)? != run.spec.motion_sha256 {
        return Err(Failure::new(
            format!("{} changed since {} was trained on it", run.spec.motion.display(), run_dir.display()),
            "the exported graph bakes in the reference motion; restore the original file",
        ));
    }
    let (robot, motion, clips) = load_motion(&run.spec.motion, &run.read_args())?;
    let reference = Arc::new(TrackingReference::new(&robot, &motion, &clips, control_fps(&robot, &run.env_config)?)?);
    let env = tracking_env(&robot, reference.clone(), run.env_config.clone(), 1)?;
    let (trainer, iteration) = run.load_policy(&env)?;

    let spec = env.env.spec();
    let frames = reference.frames();
    let tracked = &spec.tracked;
    let mut tables: Vec<TimeTable> = Vec::new();
    let mut table = |name: &str, row_shape: Vec<usize>, row: &dyn Fn(usize, &mut Vec<f32>)| {
        let mut data = Vec::new();
        for t in 0..frames {
            row(t, &mut data);
        }
        tables.push(TimeTable { name: name.into(), row_shape, data });
    };
    let joints = robot.joints().len();
    table("joint_pos", vec![joints], &|t, d| d.extend(reference.joint_pos(t).iter().map(|&v| v as f32)));
    table("joint_vel", vec![joints], &|t, d| d.extend(reference.joint_vel(t).iter().map(|&v| v as f32)));
    let bodies = tracked.len();
    table("body_pos_w", vec![bodies, 3], &|t, d| {
        let b = reference.bodies(t);
        tracked.iter().for_each(|&i| d.extend(b.pos[i].iter().map(|&v| v as f32)));
    });
    table("body_quat_w", vec![bodies, 4], &|t, d| {
        let b = reference.bodies(t);
        tracked.iter().for_each(|&i| {
            let q = b.quat[i].quaternion();
            d.extend([q.w, q.i, q.j, q.k].map(|v| v as f32));
        });
    });
    table("body_lin_vel_w", vec![bodies, 3], &|t, d| {
        let b = reference.bodies(t);
        tracked.iter().for_each(|&i| d.extend(b.lin_vel[i].iter().map(|&v| v as f32)));
    });
    table("body_ang_vel_w", vec![bodies, 3], &|t, d| {
        let b = reference.bodies(t);
        tracked.iter().for_each(|&i| d.extend(b.ang_vel[i].iter().map(|&v| v as f32)));
    });

    let names = robot.body_names();
    let metadata: Vec<(String, String)> = vec![
        ("joint_names".into(), list(robot.joints().iter().map(|j| j.name.clone()))),
        ("joint_stiffness".into(), list(robot.joints().iter().map(|j| j.stiffness))),
        ("joint_damping".into(), list(robot.joints().iter().map(|j| j.damping))),
        ("default_joint_pos".into(), list(robot.default_joint_pos())),
        ("action_scale".into(), list(robot.joints().iter().map(|j| j.action_scale))),
        ("anchor_body_name".into(), names[spec.anchor].clone()),
        ("body_names".into(), list(tracked.iter().map(|&i| names[i].clone()))),
        ("observation_names".into(), list(env.env.actor_layout().names(spec))),
        (
            "observation_set".into(),
            match run.env_config.observations {
                ObservationSet::Seed => "seed".into(),
                ObservationSet::BeyondMimic => "beyondmimic".into(),
            },
        ),
        ("control_fps".into(), reference.fps().get().to_string()),
        ("robot".into(), run.spec.robot.clone()),
        ("input_fps".into(), run.spec.input_fps.to_string()),
        (crate::onnx_policy::ENV_CONFIG_KEY.into(), run.env_config.to_toml()),
        ("motion_sha256".into(), run.spec.motion_sha256.clone()),
        ("training_iteration".into(), iteration.to_string()),
    ];
    let mut graph = trainer.policy_graph(tables, metadata);
    graph.action_offset = action_offset(&env.env, &reference, spec);
    graph.last_action_at = env.env.actor_layout().start_of(ObsTerm::LastAction, spec);
    let base = match run.env_config.action_base {
        ActionBase::Default => None,
        ActionBase::Reference => Some("reference"),
        ActionBase::Feedforward => Some("feedforward"),
        ActionBase::InverseDynamics => Some("inverse_dynamics"),
    };
    if let Some(base) = base {
        let note = "added inside the graph; feed the previous `actions` output back as the observation's `actions`";
        graph.metadata.push(("action_base".into(), format!("{base} ({note})")));
    }
    graph.write(output)?;
    println!(
        "wrote {}: policy of iteration {iteration}, obs {} → actions {}, reference of {frames} steps at {} fps \
         ({} tracked bodies), normalizer inside",
        output.display(),
        env.actor_dim(),
        env.action_dim(),
        reference.fps(),
        bodies
    );
    Ok(())
}
