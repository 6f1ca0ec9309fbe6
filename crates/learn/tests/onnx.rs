//! An exported policy, run by ONNX Runtime, acts as the trainer's own policy.

use std::path::PathBuf;

use ort::session::Session;
use ort::value::Tensor;
use understudy_learn::onnx::TimeTable;
use understudy_learn::toy::PointReach;
use understudy_learn::{PpoConfig, TchActorCritic, Trainer, VecEnv};

fn onnx_runtime() -> PathBuf {
    let deps = std::env::var_os("UNDERSTUDY_DEPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("UNDERSTUDY_DEPS_DIR")));
    deps.join("onnxruntime/libonnxruntime.so")
}

#[test]
fn onnx_runtime_reproduces_the_trainers_actions_and_tables() {
    tch::set_num_threads(1);
    let config =
        PpoConfig { steps_per_env: 8, actor_hidden: vec![64, 32], critic_hidden: vec![16], ..PpoConfig::default() };
    let mut env = PointReach::new(64, 5);
    let backend = TchActorCritic::new(env.actor_dim(), env.critic_dim(), env.action_dim(), &config);
    let mut trainer = Trainer::new(config, backend);
    for _ in 0..3 {
        trainer.iterate(&mut env);
    }
    assert!(trainer.state.actor_normalizer.count > 0.0, "the normalizer must be non-trivial for this test");

    // Three frames of a 2 × 3 table and of a flat 4-vector.
    let poses: Vec<f32> = (0..18).map(|i| i as f32 * 0.5).collect();
    let speeds: Vec<f32> = (0..12).map(|i| -(i as f32)).collect();
    let tables = vec![
        TimeTable { name: "body_pos_w".into(), row_shape: vec![2, 3], data: poses.clone() },
        TimeTable { name: "joint_vel".into(), row_shape: vec![4], data: speeds.clone() },
    ];
    let metadata =
        vec![("joint_names".to_owned(), "a,b".to_owned()), ("action_scale".to_owned(), "0.5,0.25".to_owned())];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    trainer.policy_graph(tables, metadata).write(&path).unwrap();

    ort::init_from(onnx_runtime().display().to_string()).commit().unwrap();
    let mut session = Session::builder().unwrap().commit_from_file(&path).unwrap();
    let meta = session.metadata().unwrap();
    assert_eq!(meta.custom("joint_names").unwrap().as_deref(), Some("a,b"));
    assert_eq!(meta.custom("action_scale").unwrap().as_deref(), Some("0.5,0.25"));
    drop(meta);

    let rows = 64;
    let obs: Vec<f32> = env.actor_obs().iter().map(|x| x * 3.0).collect();
    let time: Vec<f32> = (0..rows).map(|i| (i % 6) as f32 - 1.0).collect(); // −1 … 4: clamped to 0 … 2
    let expected = trainer.policy_actions(&obs);
    let outputs = session
        .run(ort::inputs![
            "obs" => Tensor::from_array(([rows, 2], obs)).unwrap(),
            "time_step" => Tensor::from_array(([rows, 1], time.clone())).unwrap(),
        ])
        .unwrap();
    let (shape, actions) = outputs["actions"].try_extract_tensor::<f32>().unwrap();
    assert_eq!(shape.to_vec(), vec![rows as i64, 2]);
    let worst = actions.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "ONNX Runtime's actions differ from the trainer's by {worst}");

    let (shape, body) = outputs["body_pos_w"].try_extract_tensor::<f32>().unwrap();
    assert_eq!(shape.to_vec(), vec![rows as i64, 2, 3]);
    let (_, vel) = outputs["joint_vel"].try_extract_tensor::<f32>().unwrap();
    for (i, t) in time.iter().enumerate() {
        let frame = (*t as i64).clamp(0, 2) as usize;
        assert_eq!(&body[i * 6..i * 6 + 6], &poses[frame * 6..frame * 6 + 6]);
        assert_eq!(&vel[i * 4..i * 4 + 4], &speeds[frame * 4..frame * 4 + 4]);
    }
    drop(outputs);

    // With an action offset per step, the graph's actions are the policy's plus that step's row.
    let offsets: Vec<f32> = vec![0.5, -1.0, 2.0, 0.25, -3.0, 4.0];
    let mut graph = trainer.policy_graph(Vec::new(), Vec::new());
    graph.action_offset = Some(TimeTable { name: "action_offset".into(), row_shape: vec![2], data: offsets.clone() });
    let offset_path = dir.path().join("offset.onnx");
    graph.write(&offset_path).unwrap();
    let mut session = Session::builder().unwrap().commit_from_file(&offset_path).unwrap();
    let obs: Vec<f32> = env.actor_obs().iter().map(|x| x * 3.0).collect();
    let outputs = session
        .run(ort::inputs![
            "obs" => Tensor::from_array(([rows, 2], obs)).unwrap(),
            "time_step" => Tensor::from_array(([rows, 1], time.clone())).unwrap(),
        ])
        .unwrap();
    let (_, actions) = outputs["actions"].try_extract_tensor::<f32>().unwrap();
    for (i, t) in time.iter().enumerate() {
        let frame = (*t as i64).clamp(0, 2) as usize;
        for k in 0..2 {
            let want = expected[i * 2 + k] + offsets[frame * 2 + k];
            assert!((actions[i * 2 + k] - want).abs() <= 1e-5, "row {i}, action {k}: {} ≠ {want}", actions[i * 2 + k]);
        }
    }
    let mut wrong = trainer.policy_graph(Vec::new(), Vec::new());
    wrong.action_offset = Some(TimeTable { name: "action_offset".into(), row_shape: vec![3], data: vec![0.0; 9] });
    let e = wrong.to_bytes().unwrap_err().to_string();
    assert!(e.contains("[3]") && e.contains("2 actions"), "{e}");
}
