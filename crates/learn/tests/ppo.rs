//! The learner on a task small enough to solve inside the test suite.

use understudy_learn::toy::PointReach;
use understudy_learn::{ActorCritic, PpoConfig, TchActorCritic, Trainer, VecEnv};

/// BeyondMimic's PPO settings with small networks and short rollouts.
fn config() -> PpoConfig {
    PpoConfig {
        steps_per_env: 16,
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        seed: 7,
        ..PpoConfig::default()
    }
}

fn trainer(env: &PointReach, config: PpoConfig) -> Trainer<TchActorCritic> {
    let backend = TchActorCritic::new(env.actor_dim(), env.critic_dim(), env.action_dim(), &config);
    Trainer::new(config, backend)
}

/// Mean return of the deterministic policy over one full episode of 64 instances.
fn evaluate(trainer: &Trainer<TchActorCritic>, seed: u64) -> f64 {
    let mut env = PointReach::new(64, seed);
    let mut total = 0.0;
    for _ in 0..understudy_learn::toy::HORIZON {
        let actions = trainer.policy_actions(env.actor_obs());
        env.step(&actions);
        total += env.rewards().iter().map(|&r| f64::from(r)).sum::<f64>();
    }
    total / 64.0
}

#[test]
fn ppo_solves_point_reach_within_50_updates() {
    tch::set_num_threads(1);
    let mut env = PointReach::new(256, 1);
    let mut trainer = trainer(&env, config());
    let before = evaluate(&trainer, 99);
    let mut last = None;
    for _ in 0..50 {
        last = Some(trainer.iterate(&mut env));
    }
    let after = evaluate(&trainer, 99);
    let last = last.unwrap();
    eprintln!("return: {before:.3} → {after:.3}; last iteration {last:?}");
    assert!(before < 0.3, "an untrained policy should not already reach the goal ({before})");
    assert!(after > 0.85, "PPO should steer to the goal within 50 updates: return {after:.3} (straight there ≈ 1.0)");
    assert_eq!(last.samples, 50 * 256 * 16);
    assert!(last.kl.is_finite() && last.learning_rate > 0.0);
    // The minibatch steps' rates: their mean lies between the schedule's bounds and their largest.
    assert!(last.learning_rate_max >= last.learning_rate, "{last:?}");
    assert!(
        (understudy_learn::AdaptiveLr::MIN..=last.learning_rate_max).contains(&last.learning_rate_mean),
        "{last:?}"
    );
}

/// Three iterations on 8 instances, saved as `iter_3` in a temporary folder.
fn three_iterations_saved() -> (tempfile::TempDir, std::path::PathBuf, PointReach, Trainer<TchActorCritic>) {
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = dir.path().join("iter_3");
    let mut env = PointReach::new(8, 3);
    let mut original = trainer(&env, config());
    for _ in 0..3 {
        original.iterate(&mut env);
    }
    original.save(&checkpoint).unwrap();
    (dir, checkpoint, env, original)
}

/// The environment of [`three_iterations_saved`] in the state its run left it.
fn env_after_three_iterations() -> PointReach {
    let mut env = PointReach::new(8, 3);
    let mut replay = trainer(&env, config());
    for _ in 0..3 {
        replay.iterate(&mut env);
    }
    env
}

#[test]
fn a_resumed_run_continues_exactly_where_the_saved_one_was() {
    let (dir, checkpoint, mut env, mut original) = three_iterations_saved();
    assert!(checkpoint.join("policy.safetensors").is_file() && !dir.path().join("iter_3.partial").exists());

    let mut resumed = trainer(&env, PpoConfig { seed: 1234, ..config() });
    resumed.resume(&checkpoint).unwrap();
    assert_eq!(resumed.state, original.state);
    // The same environment state and iteration number: the same update, bit for bit.
    let mut env_copy = env_after_three_iterations();
    let a = original.iterate(&mut env);
    let b = resumed.iterate(&mut env_copy);
    assert_eq!(a.mean_step_reward, b.mean_step_reward);
    assert_eq!(original.backend.actor_weights(), resumed.backend.actor_weights());

    let mut wrong = trainer(&env, PpoConfig { actor_hidden: vec![16], ..config() });
    let err = wrong.resume(&checkpoint).unwrap_err().to_string();
    assert!(err.contains("trainer.json") && err.contains("[16]"), "{err}");
}

#[test]
fn a_run_started_from_another_keeps_its_policy_and_counts_under_its_own_settings() {
    let (_dir, checkpoint, mut env, mut original) = three_iterations_saved();

    let settings = PpoConfig { desired_kl: 0.02, epochs: 2, entropy_coef: 0.0, ..config() };
    let mut branch = trainer(&env, settings.clone());
    branch.start_from(&checkpoint).unwrap();
    assert_eq!(branch.state.config, settings, "the branch's own hyperparameters apply");
    assert_eq!((branch.state.iteration, branch.state.samples), (3, 3 * 8 * 16));
    assert_eq!(branch.state.lr.lr, original.state.lr.lr, "the learning rate goes on from where it was");
    assert_eq!(branch.state.lr.desired_kl, Some(0.02));
    assert_eq!(branch.state.actor_normalizer, original.state.actor_normalizer);
    assert_eq!(branch.backend.actor_weights(), original.backend.actor_weights());
    assert_eq!(branch.backend.action_std(), original.backend.action_std());

    // The next update runs under the new settings: two epochs, not five, so the weights part.
    let mut env_copy = env_after_three_iterations();
    let a = original.iterate(&mut env);
    let b = branch.iterate(&mut env_copy);
    assert_eq!(a.mean_step_reward, b.mean_step_reward, "the same rollout: the policy is the same");
    assert_eq!(b.iteration, 4);
    assert_ne!(original.backend.actor_weights(), branch.backend.actor_weights());

    let fixed = PpoConfig { schedule: understudy_learn::LrSchedule::Fixed, learning_rate: 3e-4, ..config() };
    let mut fixed_branch = trainer(&env, fixed);
    fixed_branch.start_from(&checkpoint).unwrap();
    assert_eq!((fixed_branch.state.lr.lr, fixed_branch.state.lr.desired_kl), (3e-4, None));

    let mut wrong = trainer(&env, PpoConfig { critic_hidden: vec![16], ..config() });
    let err = wrong.start_from(&checkpoint).unwrap_err().to_string();
    assert!(err.contains("trainer.json") && err.contains("[16]"), "{err}");
}
