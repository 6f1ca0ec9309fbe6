//! The tracking environment on the G1: dimensions, hand-computed rewards on known states, episodes,
//! randomization, robustness and determinism.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use understudy_motion::{Fps, Quat, Vec3};
use understudy_robot::Robot;
use understudy_track::{
    ActionBase, Done, EnvConfig, Failure, Payload, Randomization, TrackingEnv, TrackingReference, Truncation,
    action_base_offsets,
};

fn g1() -> Robot {
    Robot::from_name("g1").unwrap_or_else(|e| panic!("{e}\nhint: {}", e.hint()))
}

fn standing(robot: &Robot, secs: f64) -> Arc<TrackingReference> {
    Arc::new(TrackingReference::standing(robot, secs, Fps::new(50.0).unwrap()).unwrap())
}

fn quiet(config: EnvConfig) -> EnvConfig {
    EnvConfig {
        sampling: understudy_track::Sampling { from_start: true, ..Default::default() },
        ..config.without_noise()
    }
}

#[test]
fn observation_dimensions_of_both_sets() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let seed = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::default()), 2).unwrap();
    // 30 links × (3 + 4 + 3 + 3 + 3 + 3) + 29; critic 30 × (3 + 4 + 3 + 3 + 3 + 4 + 3 + 3).
    assert_eq!((seed.actor_dim(), seed.critic_dim(), seed.action_dim()), (599, 780, 29));
    assert_eq!(seed.actor_obs().len(), 2 * 599);
    let bm = TrackingEnv::new(&robot, reference, quiet(EnvConfig::beyond_mimic()), 2).unwrap();
    assert_eq!((bm.actor_dim(), bm.critic_dim()), (160, 286));
    let names = bm.actor_layout().names(bm.spec());
    assert_eq!(names.len(), 160);
    assert_eq!(names[0], "command[0]");
    assert_eq!(names[58], "motion_anchor_pos_b[0]");
}

#[test]
fn matching_the_reference_gives_zero_errors_and_the_maximal_reward() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let mut env = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::default()), 1).unwrap();
    let obs = env.actor_obs().to_vec();
    let n = 30;
    // body_pos_error and body_ori_error follow pos, quat, lin vel, ang vel.
    let errors = &obs[n * 13..n * 19];
    assert!(errors.iter().all(|e| e.abs() < 1e-6), "max error {}", errors.iter().fold(0f32, |m, e| m.max(e.abs())));
    let terms = env.evaluate(0);
    for (name, v) in ["pose", "velocity", "end_effector", "com"].iter().zip(&terms.values) {
        assert!((v - 1.0).abs() < 1e-9, "{name} = {v}");
    }
    assert!((terms.total - 1.0).abs() < 1e-9, "seed reward {} of a maximum of 1", terms.total);

    let mut bm = TrackingEnv::new(&robot, reference, quiet(EnvConfig::beyond_mimic()), 1).unwrap();
    let terms = bm.evaluate(0);
    assert!((terms.total - 5.0 * 0.02).abs() < 1e-9, "BeyondMimic reward {} (max 5 · dt)", terms.total);
    let anchor = &bm.actor_obs()[58..67];
    let expected = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    for (a, e) in anchor.iter().zip(expected) {
        assert!((a - e).abs() < 1e-6, "anchor terms {anchor:?}");
    }
}

/// The reference's first frame as MuJoCo state.
fn reference_state(robot: &Robot, reference: &TrackingReference) -> (Vec<f64>, Vec<f64>) {
    let mut qpos = vec![0.0; robot.nq()];
    robot.write_qpos(&mut qpos, &reference.root_pos(0), &reference.root_quat(0), reference.joint_pos(0));
    (qpos, vec![0.0; robot.nv()])
}

#[test]
fn known_perturbations_give_the_hand_computed_rewards() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let (qpos0, qvel0) = reference_state(&robot, &reference);
    let mut seed = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::default()), 1).unwrap();
    let mut bm = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::beyond_mimic()), 1).unwrap();
    let dt = 0.02;
    let bm_total = |anchor_pos: f64, anchor_ori: f64, body_lin_vel: f64| {
        dt * (0.5 * anchor_pos + 0.5 * anchor_ori + 1.0 + 1.0 + body_lin_vel + 1.0)
    };

    // 1. The whole robot 0.1 m to the side: root-relative terms unchanged; BeyondMimic's anchor
    //    position error is 0.1 m, its re-anchored body terms are unchanged.
    let mut qpos = qpos0.clone();
    qpos[1] += 0.1;
    seed.set_state(0, &qpos, &qvel0);
    assert!((seed.evaluate(0).total - 1.0).abs() < 1e-9);
    bm.set_state(0, &qpos, &qvel0);
    let expected = bm_total((-0.01f64 / 0.09).exp(), 1.0, 1.0);
    assert!((bm.evaluate(0).total - expected).abs() < 1e-9, "{} vs {expected}", bm.evaluate(0).total);

    // 2. A joint 0.1 rad past its upper limit: the seed's limit penalty is 0.1² · w_limit.
    let knee = robot.joints().iter().position(|j| j.name == "left_knee_joint").unwrap();
    let mut qpos = qpos0.clone();
    qpos[robot.joints()[knee].qpos_index] = robot.joints()[knee].range_rad[1] + 0.1;
    seed.set_state(0, &qpos, &qvel0);
    let terms = seed.evaluate(0);
    assert!((terms.values[4] - 0.01).abs() < 1e-9, "limit penalty {}", terms.values[4]);

    // 3. The whole robot moving at 0.5 m/s: angular velocities unchanged (seed 1.0); BeyondMimic's
    //    linear-velocity term is exp(−0.25 / 1²).
    let mut qvel = qvel0.clone();
    qvel[0] = 0.3;
    qvel[1] = 0.4;
    seed.set_state(0, &qpos0, &qvel);
    assert!((seed.evaluate(0).total - 1.0).abs() < 1e-9);
    bm.set_state(0, &qpos0, &qvel);
    let terms = bm.evaluate(0);
    assert!((terms.values[4] - (-0.25f64).exp()).abs() < 1e-9, "lin vel term {}", terms.values[4]);
    assert!((terms.total - bm_total(1.0, 1.0, (-0.25f64).exp())).abs() < 1e-9);

    // 4. The whole robot pitched by φ about its pelvis: each of the 30 link orientations is off by
    //    φ in the heading frame, so r_p = exp(−α_p · 30 φ²); BeyondMimic's anchor orientation error
    //    is φ.
    let phi: f64 = 0.05;
    let tilt = Quat::from_axis_angle(&Vec3::y_axis(), phi);
    let mut qpos = qpos0.clone();
    let root = tilt * reference.root_quat(0);
    let q = root.into_inner();
    qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
    seed.set_state(0, &qpos, &qvel0);
    let pose = seed.evaluate(0).values[0];
    assert!((pose - (-2.0 * 30.0 * phi * phi).exp()).abs() < 1e-9, "pose term {pose}");
    bm.set_state(0, &qpos, &qvel0);
    let ori = bm.evaluate(0).values[1];
    assert!((ori - (-phi * phi / 0.16).exp()).abs() < 1e-9, "anchor ori term {ori}");
}

#[test]
fn the_narrower_body_position_term_is_the_same_error_under_its_own_kernel() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let (mut qpos, qvel) = reference_state(&robot, &reference);
    // A bent knee moves the shin, ankle and foot off the reference, relative to the anchor too.
    let knee = robot.joints().iter().position(|j| j.name == "left_knee_joint").unwrap();
    qpos[robot.joints()[knee].qpos_index] += 0.4;
    let evaluate = |config: EnvConfig| {
        let mut env = TrackingEnv::new(&robot, reference.clone(), quiet(config), 1).unwrap();
        env.set_state(0, &qpos, &qvel);
        env.evaluate(0)
    };
    let off = evaluate(EnvConfig::beyond_mimic());
    let body_pos = off.values[2];
    assert!(body_pos < 0.999, "the bent knee should cost body position: {body_pos}");
    // Weight 0 by default: the total is BeyondMimic's nine terms alone.
    assert_eq!(off.values.len(), 10);
    let mut config = EnvConfig::beyond_mimic();
    config.beyond_mimic_reward.w_body_pos_fine = 2.0;
    config.beyond_mimic_reward.sigma_body_pos_fine_m = config.beyond_mimic_reward.sigma_body_pos_m / 2.0;
    let on = evaluate(config);
    // exp(−e / (σ/2)²) = exp(−e / σ²)⁴, and the total gains the weight times it times the step.
    assert!((on.values[9] - body_pos.powi(4)).abs() < 1e-12, "{} vs {}", on.values[9], body_pos.powi(4));
    assert_eq!(off.values[..9], on.values[..9]);
    assert!((on.total - off.total - 0.02 * 2.0 * body_pos.powi(4)).abs() < 1e-12);
}

#[test]
fn the_narrower_term_pays_only_from_its_start_into_the_episode() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let env = |config: &EnvConfig| TrackingEnv::new(&robot, reference.clone(), config.clone(), 1).unwrap();
    let mut config = quiet(EnvConfig::beyond_mimic());
    let mut baseline = env(&config);
    config.beyond_mimic_reward.w_body_pos_fine = 2.0;
    let mut always = env(&config);
    // 0.09 s: the first four control steps (0.02 s each) earn nothing from it, the fifth on do.
    config.beyond_mimic_reward.fine_from_s = 0.09;
    let mut gated = env(&config);
    for step in 1..=8 {
        for env in [&mut baseline, &mut always, &mut gated] {
            env.step(&[0.0; 29]);
        }
        // The reward moves no physics: the three see the same states, and report the same terms.
        assert_eq!(gated.reward_terms(), baseline.reward_terms(), "step {step}");
        assert_eq!(always.reward_terms(), baseline.reward_terms(), "step {step}");
        let fine = f64::from(gated.reward_terms()[9]);
        assert!(fine > 0.5, "standing still tracks closely: {fine}");
        let paid = 0.02 * 2.0 * fine;
        let base = f64::from(baseline.rewards()[0]);
        assert!((f64::from(always.rewards()[0]) - base - paid).abs() < 1e-6, "step {step}");
        let expected = if step < 5 { 0.0 } else { paid };
        let r = f64::from(gated.rewards()[0]);
        assert!((r - base - expected).abs() < 1e-6, "step {step}: {r} − {base} ≠ {expected}");
    }
}

#[test]
fn observation_noise_touches_the_actor_only_and_stays_within_its_width() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let clean = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::beyond_mimic()), 1).unwrap();
    let mut noisy_config = quiet(EnvConfig::beyond_mimic());
    noisy_config.noise.enabled = true;
    let noisy = TrackingEnv::new(&robot, reference, noisy_config, 1).unwrap();
    assert_eq!(clean.critic_obs(), noisy.critic_obs());
    let widths: Vec<(usize, f64)> = noisy
        .actor_layout()
        .terms
        .iter()
        .zip(&noisy.actor_layout().noise)
        .map(|(t, n)| (t.dim(noisy.spec()), *n))
        .collect();
    let mut at = 0;
    let mut moved = 0;
    for (dim, width) in widths {
        for k in at..at + dim {
            let d = (noisy.actor_obs()[k] - clean.actor_obs()[k]).abs() as f64;
            assert!(d <= width + 1e-6, "dimension {k}: noise {d} > {width}");
            moved += usize::from(d > 0.0);
        }
        at += dim;
    }
    assert!(moved > 60, "only {moved} dimensions had noise");
}

#[test]
fn zero_action_standing_holds_the_default_pose_until_the_ankles_give() {
    let robot = g1();
    let reference = standing(&robot, 12.0);
    let mut env = TrackingEnv::new(&robot, reference, quiet(EnvConfig::default()), 1).unwrap();
    let actions = vec![0.0f32; 29];
    let mut steps = 0;
    let mut max_joint_error = 0.0f64;
    while !env.dones()[0].is_done() && steps < 600 {
        env.step(&actions);
        steps += 1;
        if steps <= 25 {
            max_joint_error = max_joint_error.max(env.metrics()[1] as f64);
        }
    }
    eprintln!("zero-action standing: {steps} steps ({:.2} s), end {:?}", steps as f64 * 0.02, env.dones()[0]);
    assert!(max_joint_error < 0.1, "mean joint error {max_joint_error} rad in the first 0.5 s");
    assert!(steps >= 40, "fell after {steps} steps");
}

#[test]
fn random_actions_terminate_and_reset_cleanly() {
    let robot = g1();
    let reference = standing(&robot, 10.0);
    let mut env = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::default()), 4).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (qpos0, _) = reference_state(&robot, &reference);
    let mut terminated = 0;
    for _ in 0..300 {
        let actions: Vec<f32> = (0..4 * 29).map(|_| rng.gen_range(-3.0..3.0)).collect();
        env.step(&actions);
        for i in 0..4 {
            if let Done::Terminated(failure) = env.dones()[i] {
                assert_ne!(failure, Failure::Diverged);
                terminated += 1;
                // Reset to the reference's first frame, exactly (no start noise in this config).
                assert_eq!(env.frame(i), 0);
                for (a, b) in env.qpos(i).iter().zip(&qpos0) {
                    assert!((a - b).abs() < 1e-12);
                }
                assert!(env.actor_obs()[i * 599..(i + 1) * 599].iter().all(|x| x.is_finite()));
            }
        }
    }
    let episodes = env.take_finished_episodes();
    assert!(terminated >= 4, "{terminated} terminations");
    assert_eq!(episodes.iter().filter(|e| matches!(e.end, Done::Terminated(_))).count(), terminated);
    assert!(episodes.iter().all(|e| e.length > 0 && e.length < 300));
    assert_eq!(env.divergences(), 0);
}

#[test]
fn an_end_effector_termination_names_the_hand_that_left_its_height() {
    let robot = g1();
    let reference = standing(&robot, 4.0);
    let mut config = quiet(EnvConfig::default());
    config.termination.anchor_height_m = None;
    config.termination.anchor_tilt = None;
    let mut env = TrackingEnv::new(&robot, reference, config, 2).unwrap();
    let hands = [&env.spec().end_effectors[0], &env.spec().end_effectors[1]].map(|&b| robot.body_names()[b].clone());
    assert_eq!(hands, ["left_wrist_yaw_link", "right_wrist_yaw_link"]);
    // Instance 0 swings its left arm up, instance 1 its right.
    let shoulder = |name: &str| robot.joint_names().iter().position(|j| j == name).unwrap();
    let mut actions = vec![0.0f32; 2 * 29];
    actions[shoulder("left_shoulder_pitch_joint")] = -12.0;
    actions[29 + shoulder("right_shoulder_pitch_joint")] = -12.0;
    let mut ended = [None, None];
    for _ in 0..100 {
        env.step(&actions);
        for (i, end) in ended.iter_mut().enumerate() {
            if end.is_none() && env.dones()[i].is_done() {
                *end = Some((env.dones()[i], env.failed_end_effector(i).map(|b| robot.body_names()[b].clone())));
            }
        }
    }
    for (i, hand) in hands.iter().enumerate() {
        let (done, body) = ended[i].clone().unwrap_or_else(|| panic!("instance {i} never ended"));
        assert_eq!(done, Done::Terminated(Failure::EndEffectorHeight), "instance {i}");
        assert_eq!(body.as_deref(), Some(hand.as_str()), "instance {i}");
    }
}

#[test]
fn noisy_starts_are_lifted_out_of_the_floor() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let model = robot.compile_physics_model().unwrap();
    let mut data = MjData::new(&model);
    let world = |g: i32| model.geom_bodyid()[g as usize] == 0;
    // The deepest penetration into the floor of each instance's start, and its root height.
    let mut starts = |clear_floor: bool| -> Vec<(f64, f64)> {
        let mut config = quiet(EnvConfig::default());
        // Rolls and pitches of up to 0.3 rad about the pelvis put a foot 2–4 cm into the floor.
        config.init = understudy_track::InitNoise {
            root_rot_rad: [0.3, 0.3, 0.0],
            clear_floor,
            ..understudy_track::InitNoise::none()
        };
        let env = TrackingEnv::new(&robot, reference.clone(), config, 8).unwrap();
        (0..8)
            .map(|i| {
                data.qpos_mut().copy_from_slice(env.qpos(i));
                data.forward();
                let deepest = data
                    .contact()
                    .iter()
                    .filter(|c| world(c.geom[0]) || world(c.geom[1]))
                    .map(|c| c.dist)
                    .fold(0.0, f64::min);
                (deepest, env.qpos(i)[2])
            })
            .collect()
    };
    let (raw, lifted) = (starts(false), starts(true));
    assert!(raw.iter().any(|&(d, _)| d < -0.01), "{raw:?}");
    for ((d_raw, z_raw), (d, z)) in raw.iter().zip(&lifted) {
        // The same draw, raised by exactly its penetration.
        assert!(*d > -1e-9, "still {d} m into the floor");
        assert!((z - z_raw + d_raw).abs() < 1e-9, "lifted {} m for a penetration of {}", z - z_raw, -d_raw);
    }
}

#[test]
fn episodes_truncate_at_the_time_limit_and_at_the_end_of_the_reference() {
    let robot = g1();
    let mut config = quiet(EnvConfig::default());
    config.termination =
        understudy_track::Termination { anchor_height_m: None, anchor_tilt: None, end_effector_height_m: None };
    config.episode_secs = 0.5;
    let mut env = TrackingEnv::new(&robot, standing(&robot, 2.0), config.clone(), 1).unwrap();
    for _ in 0..25 {
        env.step(&[0.0; 29]);
    }
    assert_eq!(env.dones()[0], Done::Truncated(Truncation::TimeLimit));
    config.episode_secs = 10.0;
    let mut env = TrackingEnv::new(&robot, standing(&robot, 1.0), config, 1).unwrap();
    for _ in 0..49 {
        env.step(&[0.0; 29]);
    }
    assert_eq!(env.dones()[0], Done::Truncated(Truncation::EndOfReference));
}

#[test]
fn the_physics_is_exactly_mj_step() {
    let robot = g1();
    let reference = standing(&robot, 4.0);
    let mut env = TrackingEnv::new(&robot, reference.clone(), quiet(EnvConfig::default()), 1).unwrap();
    let model = robot.compile_physics_model().unwrap();
    let mut data = MjData::new(&model);
    let (qpos0, _) = reference_state(&robot, &reference);
    data.qpos_mut().copy_from_slice(&qpos0);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..40 {
        let action: Vec<f32> = (0..29).map(|_| rng.gen_range(-0.5..0.5)).collect();
        for (j, joint) in robot.joints().iter().enumerate() {
            data.ctrl_mut()[j] = joint.default_rad + joint.action_scale * f64::from(action[j]);
        }
        for _ in 0..4 {
            data.step();
        }
        env.step(&action);
        assert_eq!(env.qpos(0), data.qpos(), "qpos differs after a control step");
    }
}

/// The default pose with the elbows swinging at 0.8 Hz for 2 s at 50 fps: a reference whose joints
/// move every frame. Also its joint positions (`frames × 29`) and the two elbows' indices.
fn swinging_elbows(robot: &Robot) -> (Arc<TrackingReference>, Vec<f64>, Vec<usize>) {
    let fps = Fps::new(50.0).unwrap();
    let frames = 100;
    let defaults = robot.default_joint_pos();
    let moving: Vec<usize> =
        robot.joint_names().iter().enumerate().filter(|(_, n)| n.contains("elbow")).map(|(j, _)| j).collect();
    assert_eq!(moving.len(), 2);
    let mut joints = Vec::with_capacity(frames * 29);
    for t in 0..frames {
        let swing = 0.3 * (t as f64 * 0.1).sin();
        joints.extend(defaults.iter().enumerate().map(|(j, d)| d + if moving.contains(&j) { swing } else { 0.0 }));
    }
    let motion = understudy_motion::RobotMotion::new(
        fps,
        robot.joint_names().clone(),
        vec![robot.default_root_pos(); frames],
        vec![robot.default_root_quat(); frames],
        joints.clone(),
    )
    .unwrap();
    (Arc::new(TrackingReference::new(robot, &motion, &[], fps).unwrap()), joints, moving)
}

/// Twenty control steps of random actions under `base`: the environment's physics is raw
/// `mj_step` with the targets `default + scale · a + offset(t, joint)`, bit for bit.
fn physics_is_mj_step_with_targets(
    robot: &Robot,
    reference: &Arc<TrackingReference>,
    base: ActionBase,
    offset: impl Fn(usize, usize) -> f64,
) {
    let config = quiet(EnvConfig { action_base: base, ..EnvConfig::beyond_mimic() });
    let mut env = TrackingEnv::new(robot, reference.clone(), config, 1).unwrap();
    let model = robot.compile_physics_model().unwrap();
    let mut data = MjData::new(&model);
    let (qpos0, _) = reference_state(robot, reference);
    data.qpos_mut().copy_from_slice(&qpos0);
    data.qvel_mut().copy_from_slice(env.qvel(0));
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for t in 0..20 {
        let action: Vec<f32> = (0..29).map(|_| rng.gen_range(-0.2..0.2)).collect();
        for (j, joint) in robot.joints().iter().enumerate() {
            data.ctrl_mut()[j] = joint.default_rad + joint.action_scale * f64::from(action[j]) + offset(t, j);
        }
        for _ in 0..4 {
            data.step();
        }
        env.step(&action);
        assert_eq!(env.qpos(0), data.qpos(), "{base:?}: qpos differs after control step {t}");
    }
}

/// The `moving` joints' mean distance from the reference over the first half second of zero
/// actions under `base`.
fn zero_action_swing_error(
    robot: &Robot,
    reference: &Arc<TrackingReference>,
    moving: &[usize],
    base: ActionBase,
) -> f64 {
    let config = quiet(EnvConfig { action_base: base, ..EnvConfig::beyond_mimic() });
    let mut env = TrackingEnv::new(robot, reference.clone(), config, 1).unwrap();
    let mut sum = 0.0;
    for t in 1..=25 {
        env.step(&[0.0; 29]);
        for &j in moving {
            sum += (env.qpos(0)[robot.joints()[j].qpos_index] - reference.joint_pos(t)[j]).abs();
        }
    }
    sum / (25 * moving.len()) as f64
}

#[test]
fn actions_relative_to_the_reference_set_the_next_frames_pose_as_the_targets() {
    let robot = g1();
    let (reference, joints, moving) = swinging_elbows(&robot);
    // The nominal target, moved by the reference's offset from the default pose.
    physics_is_mj_step_with_targets(&robot, &reference, ActionBase::Reference, |t, j| {
        joints[(t + 1) * 29 + j] - robot.joints()[j].default_rad
    });
    // Zero actions follow the swing: over the first half second the elbows stay near the reference
    // with it as the base, and miss it by about the swing itself with the default pose as the base.
    let swing_error = |base| zero_action_swing_error(&robot, &reference, &moving, base);
    let (relative, absolute) = (swing_error(ActionBase::Reference), swing_error(ActionBase::Default));
    assert!(relative < 0.3 * absolute && absolute > 0.1, "mean swing error {relative} rad against {absolute}");
}

#[test]
fn a_diverged_instance_is_reset_and_counted_and_the_others_do_not_notice() {
    let robot = g1();
    let reference = standing(&robot, 4.0);
    let config = quiet(EnvConfig::default());
    let mut clean = TrackingEnv::new(&robot, reference.clone(), config.clone(), 3).unwrap();
    let mut poisoned = TrackingEnv::new(&robot, reference.clone(), config, 3).unwrap();
    let actions = vec![0.0f32; 3 * 29];
    for _ in 0..5 {
        clean.step(&actions);
        poisoned.step(&actions);
    }
    let mut qvel = poisoned.qvel(1).to_vec();
    qvel[0] = f64::NAN;
    let qpos = poisoned.qpos(1).to_vec();
    poisoned.set_state(1, &qpos, &qvel);
    clean.step(&actions);
    poisoned.step(&actions);
    assert_eq!(poisoned.dones()[1], Done::Terminated(Failure::Diverged));
    assert_eq!(poisoned.divergences(), 1);
    assert!(poisoned.actor_obs().iter().all(|x| x.is_finite()));
    assert_eq!(poisoned.rewards()[1], 0.0);
    for _ in 0..10 {
        clean.step(&actions);
        poisoned.step(&actions);
    }
    for i in [0, 2] {
        assert_eq!(clean.qpos(i), poisoned.qpos(i));
    }
    assert!(poisoned.qpos(1).iter().all(|x| x.is_finite()));
}

#[test]
fn randomization_and_payload_reach_each_instance_model() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let mut config = quiet(EnvConfig::default());
    config.randomization = Randomization::default();
    config.payload = vec![Payload { body: "right_hand".into(), mass_kg: 0.5 }];
    let env = TrackingEnv::new(&robot, reference.clone(), config, 8).unwrap();
    let base = robot.compile_physics_model().unwrap();
    let floor = base.name_to_id(MjtObjBase::mjOBJ_GEOM, "floor").unwrap();
    let hand = robot.end_effector("right_hand").unwrap() + 1;
    let torso = robot.body_index("torso_link").unwrap() + 1;
    let mut frictions = Vec::new();
    for i in 0..8 {
        let model = env.model(i);
        let mu = model.geom_friction()[floor][0];
        assert!((0.3..=1.6).contains(&mu), "friction {mu}");
        frictions.push(mu);
        let zeta = model.geom_solref()[floor][1];
        assert!((understudy_track::damping_ratio_for_restitution(0.5)..=1.0).contains(&zeta), "damping ratio {zeta}");
        assert!((model.body_mass()[hand] - base.body_mass()[hand] - 0.5).abs() < 1e-12);
        let shift: Vec<f64> = (0..3).map(|k| model.body_ipos()[torso][k] - base.body_ipos()[torso][k]).collect();
        assert!(shift[0].abs() <= 0.025 && shift[1].abs() <= 0.05 && shift[2].abs() <= 0.05, "{shift:?}");
        assert!((model.body_subtreemass()[0] - base.body_subtreemass()[0] - 0.5).abs() < 1e-9);
    }
    frictions.sort_by(f64::total_cmp);
    frictions.dedup();
    assert_eq!(frictions.len(), 8, "each instance draws its own friction");
}

/// Bit patterns of everything a learner sees over a rollout with noise, randomization and pushes on.
fn rollout_fingerprint(robot: &Robot, reference: Arc<TrackingReference>, threads: usize) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut config = EnvConfig { seed: 11, ..Default::default() };
        config.randomization.push = Some(understudy_track::Push { interval_secs: [0.1, 0.3], ..Default::default() });
        let mut env = TrackingEnv::new(robot, reference, config, 6).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut bits = Vec::new();
        for _ in 0..60 {
            let actions: Vec<f32> = (0..6 * 29).map(|_| rng.gen_range(-1.0..1.0)).collect();
            env.step(&actions);
            bits.extend(env.actor_obs().iter().chain(env.critic_obs()).chain(env.rewards()).map(|x| x.to_bits()));
        }
        bits
    })
}

#[test]
fn same_seed_same_rollout_whatever_the_thread_count() {
    let robot = g1();
    let reference = standing(&robot, 3.0);
    let one = rollout_fingerprint(&robot, reference.clone(), 1);
    let two = rollout_fingerprint(&robot, reference.clone(), 2);
    assert!(one == two, "rollouts differ between 1 and 2 threads");
    let hash = one.iter().fold(0xcbf29ce484222325u64, |h, &x| (h ^ u64::from(x)).wrapping_mul(0x100000001b3));
    insta::assert_snapshot!("rollout_fnv1a", format!("{hash:016x}"));
}

#[test]
fn clips_of_a_sequence_get_their_own_sampling_bins() {
    let robot = g1();
    let fps = Fps::new(50.0).unwrap();
    let standing = TrackingReference::standing(&robot, 5.0, fps).unwrap();
    let clips = [
        understudy_track::ReferenceClip { name: "first".into(), start: 0, end: 125 },
        understudy_track::ReferenceClip { name: "second".into(), start: 125, end: 250 },
    ];
    let reference = Arc::new(TrackingReference::new(&robot, standing.motion(), &clips, fps).unwrap());
    let env = TrackingEnv::new(&robot, reference, EnvConfig::default(), 4).unwrap();
    // 125 frames = 2.5 s → 3 bins per clip (the last one ends one frame early: frame 249 cannot start).
    assert_eq!(env.sampler().bin_count(), 6);
    let stats = env.sampler().clip_stats();
    assert_eq!(stats.iter().map(|s| s.1).sum::<u64>(), 4);
}

#[test]
fn config_mistakes_are_named_errors() {
    let robot = g1();
    let reference = standing(&robot, 2.0);
    let mut config = EnvConfig::default();
    config.noise.terms.insert("joint_velocity".into(), 0.1);
    let e = TrackingEnv::new(&robot, reference.clone(), config, 1).err().unwrap();
    assert!(e.to_string().contains("joint_velocity") && e.to_string().contains("body_pos"), "{e}");
    let config = EnvConfig { forbidden_contacts: vec![["arms".into(), "tail".into()]], ..EnvConfig::default() };
    let e = TrackingEnv::new(&robot, reference.clone(), config, 1).err().unwrap();
    assert!(e.to_string().contains("tail"), "{e}");
    let config =
        EnvConfig { payload: vec![Payload { body: "third_hand".into(), mass_kg: 0.5 }], ..EnvConfig::default() };
    let e = TrackingEnv::new(&robot, reference.clone(), config, 1).err().unwrap();
    assert!(e.to_string().contains("third_hand") && !e.hint().is_empty(), "{e}");
    let slow = Arc::new(TrackingReference::standing(&robot, 2.0, Fps::new(30.0).unwrap()).unwrap());
    let e = TrackingEnv::new(&robot, slow, EnvConfig::default(), 1).err().unwrap();
    assert!(e.to_string().contains("30 fps") && e.to_string().contains("50 Hz"), "{e}");
}

#[test]
fn a_restored_snapshot_steps_exactly_as_the_environment_it_was_taken_from() {
    let robot = g1();
    let reference = standing(&robot, 4.0);
    // Everything random on: start noise, observation noise, randomized models, frequent pushes,
    // adaptive start sampling.
    let mut config = EnvConfig::beyond_mimic();
    if let Some(push) = config.randomization.push.as_mut() {
        push.interval_secs = [0.1, 0.3];
    }
    let n = 3;
    let mut original = TrackingEnv::new(&robot, reference.clone(), config.clone(), n).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut actions = || -> Vec<f32> { (0..n * 29).map(|_| rng.gen_range(-1.0..1.0)).collect() };
    for _ in 0..37 {
        original.step(&actions());
    }
    let snapshot = original.snapshot();
    // Through JSON, as a checkpoint stores it (serde_json's `float_roundtrip` parses every
    // number back to the same bits).
    let snapshot: understudy_track::EnvSnapshot =
        serde_json::from_str(&serde_json::to_string(&snapshot).unwrap()).unwrap();
    let mut restored = TrackingEnv::new(&robot, reference.clone(), config.clone(), n).unwrap();
    assert_ne!(restored.actor_obs(), original.actor_obs());
    restored.restore(&snapshot).unwrap();
    assert_eq!(restored.actor_obs(), original.actor_obs());
    // A checkpoint of a build with BeyondMimic's nine reward terms (before `body_pos_fine`)
    // resumes the same.
    let mut older = serde_json::to_value(&snapshot).unwrap();
    older["reward_terms"].as_array_mut().unwrap().truncate(n * 9);
    let older: understudy_track::EnvSnapshot = serde_json::from_value(older).unwrap();
    let mut from_older = TrackingEnv::new(&robot, reference.clone(), config.clone(), n).unwrap();
    from_older.restore(&older).unwrap();
    let mut ended = 0;
    for step in 0..150 {
        let a = actions();
        original.step(&a);
        restored.step(&a);
        from_older.step(&a);
        assert_eq!(from_older.rewards(), original.rewards(), "step {step}");
        assert_eq!(from_older.actor_obs(), original.actor_obs(), "step {step}");
        assert_eq!(restored.dones(), original.dones(), "step {step}");
        assert_eq!(restored.rewards(), original.rewards(), "step {step}");
        assert_eq!(restored.actor_obs(), original.actor_obs(), "step {step}");
        assert_eq!(restored.critic_obs(), original.critic_obs(), "step {step}");
        for i in 0..n {
            assert_eq!(restored.qpos(i), original.qpos(i), "step {step}, instance {i}");
        }
        ended += original.dones().iter().filter(|d| d.is_done()).count();
    }
    assert!(ended > 0, "the comparison must cross resets (new starts drawn, new noise)");
    assert_eq!(restored.take_finished_episodes(), original.take_finished_episodes());

    // Another instance count is refused, with the reason.
    let mut other = TrackingEnv::new(&robot, reference, config, n + 1).unwrap();
    let err = other.restore(&snapshot).unwrap_err();
    assert!(err.to_string().contains("3 instances"), "{err}");
}

#[test]
fn feedforward_targets_hold_the_arms_against_gravity_and_cancel_the_damping_drag() {
    let robot = g1();
    let (reference, _, moving) = swinging_elbows(&robot);
    let offsets = action_base_offsets(&robot, &reference, ActionBase::Feedforward).unwrap();
    assert!(action_base_offsets(&robot, &reference, ActionBase::Default).is_none());
    let model = robot.compile_physics_model().unwrap();
    let mut data = MjData::new(&model);
    let is_leg = |name: &str| ["hip", "knee", "ankle"].iter().any(|part| name.contains(part));
    let mut shoulder_pitch = 0.0f64;
    for f in [10, 37, 80] {
        // The reference's state at frame f, moving at its joint velocities, with zero actions.
        let mut qpos = vec![0.0; robot.nq()];
        robot.write_qpos(&mut qpos, &reference.root_pos(f), &reference.root_quat(f), reference.joint_pos(f));
        data.qpos_mut().copy_from_slice(&qpos);
        data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
        for (j, joint) in robot.joints().iter().enumerate() {
            data.qvel_mut()[joint.dof_index] = reference.joint_vel(f)[j];
            data.ctrl_mut()[j] = joint.default_rad + offsets[f * 29 + j];
        }
        data.forward();
        for (j, joint) in robot.joints().iter().enumerate() {
            let force = data.actuator_force()[j];
            if is_leg(&joint.name) {
                // On the reference, moving with it: the PD pushes neither way (the damping's drag
                // is cancelled; the weight the legs share is the policy's to carry).
                assert!(force.abs() < 1e-9, "{}: {force} N·m at frame {f}", joint.name);
                continue;
            }
            // Gravity's torque on everything the joint carries, about its axis, from MuJoCo's
            // subtree mass and centre of mass: the actuator holds exactly that.
            let id = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &joint.name).unwrap();
            let body = model.jnt_bodyid()[id] as usize;
            let lever = Vec3::from(data.subtree_com()[body]) - Vec3::from(data.xanchor()[id]);
            let weight = Vec3::new(0.0, 0.0, -9.81) * model.body_subtreemass()[body];
            let held = -lever.cross(&weight).dot(&Vec3::from(data.xaxis()[id]));
            assert!((force - held).abs() < 1e-6, "{}: {force} N·m against gravity's {held} at frame {f}", joint.name);
            if joint.name == "left_shoulder_pitch_joint" {
                shoulder_pitch = shoulder_pitch.max(held.abs());
            }
        }
    }
    assert!(shoulder_pitch > 0.5, "the shoulder carries the arm: {shoulder_pitch} N·m");

    // The environment applies the same table: its physics is mj_step with those targets.
    let env = TrackingEnv::new(
        &robot,
        reference.clone(),
        quiet(EnvConfig { action_base: ActionBase::Feedforward, ..EnvConfig::beyond_mimic() }),
        1,
    )
    .unwrap();
    for t in [0, 1, 50, 99] {
        assert_eq!(env.action_base_offset(t).unwrap(), &offsets[t * 29..(t + 1) * 29]);
    }
    physics_is_mj_step_with_targets(&robot, &reference, ActionBase::Feedforward, |t, j| offsets[(t + 1) * 29 + j]);
    let swing_error = |base| zero_action_swing_error(&robot, &reference, &moving, base);
    // With zero actions the elbows follow their swing closer than with the bare reference as the
    // base (0.026 against 0.039 rad over the first half second when written).
    let (feedforward, plain) = (swing_error(ActionBase::Feedforward), swing_error(ActionBase::Reference));
    assert!(feedforward < 0.8 * plain, "mean swing error {feedforward} rad against {plain}");
}

/// Zero-action steps (up to `limit`) the G1 stays up on `reference` from its first frame, clean.
fn zero_action_steps(robot: &Robot, reference: &Arc<TrackingReference>, base: ActionBase, limit: usize) -> usize {
    let config = quiet(EnvConfig { action_base: base, ..EnvConfig::beyond_mimic() });
    let mut env = TrackingEnv::new(robot, reference.clone(), config, 1).unwrap();
    let mut steps = 0;
    while !env.dones()[0].is_done() && steps < limit {
        env.step(&[0.0; 29]);
        steps += 1;
    }
    steps
}

#[test]
fn inverse_dynamics_targets_carry_the_standing_robot_on_its_legs() {
    let robot = g1();
    let reference = standing(&robot, 6.0);
    let dynamics = action_base_offsets(&robot, &reference, ActionBase::InverseDynamics).unwrap();
    let gravity = action_base_offsets(&robot, &reference, ActionBase::Feedforward).unwrap();
    let is_leg = |name: &str| ["hip", "knee", "ankle"].iter().any(|part| name.contains(part));
    let mut knee = 0.0f64;
    for f in [0, 150, 299] {
        for (j, joint) in robot.joints().iter().enumerate() {
            let (d, g) = (dynamics[f * 29 + j], gravity[f * 29 + j]);
            if is_leg(&joint.name) {
                if joint.name.contains("knee") {
                    knee = knee.max(d.abs() * joint.stiffness);
                }
                continue;
            }
            // At rest, nothing above the legs touches the floor: the inverse dynamics of the waist
            // and arms is gravity's torque alone, as the feed-forward base has it.
            assert!((d - g).abs() < 1e-9, "{}: {d} rad against {g} at frame {f}", joint.name);
        }
    }
    // The knees hold the body's weight over their bend (feed-forward: none, the policy's).
    assert!(knee > 5.0, "knee torque {knee} N·m");
    let limit = 300;
    let (carried, unsupported) = (
        zero_action_steps(&robot, &reference, ActionBase::InverseDynamics, limit),
        zero_action_steps(&robot, &reference, ActionBase::Feedforward, limit),
    );
    eprintln!("zero-action standing: inverse dynamics {carried} steps, feed-forward {unsupported}");
    // Held on its legs, the robot stands longer (110 against 65 steps when written); it still
    // topples in the end, as an inverted pendulum on ankles this soft must: balance stays the
    // policy's.
    assert!(carried as f64 >= 1.4 * unsupported as f64, "{carried} steps against {unsupported}");
}
