/// How an instance's step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepEnd {
    Running,
    /// A failure: the return after it is zero.
    Terminated,
    /// Cut off (time limit, end of the reference): the return goes on, so the value of the state it
    /// stopped in is bootstrapped from [`VecEnv::terminal_critic_obs`].
    Truncated,
}

/// A finished episode, for progress and logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    pub length: usize,
    pub total_reward: f64,
    pub terminated: bool,
}

/// A batch of environment instances that step together; everything the learner knows of a task.
///
/// Buffers are row-major, one row per instance. After [`VecEnv::step`] a finished instance has
/// already been reset: its rows of [`VecEnv::actor_obs`] and [`VecEnv::critic_obs`] are the new
/// episode's first observation, and [`VecEnv::terminal_critic_obs`] holds the last one.
pub trait VecEnv {
    fn num_envs(&self) -> usize;
    fn actor_dim(&self) -> usize;
    fn critic_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    fn actor_obs(&self) -> &[f32];
    fn critic_obs(&self) -> &[f32];
    /// The critic observation each instance ended its last episode in (rows of instances that did
    /// not end this step are unspecified).
    fn terminal_critic_obs(&self) -> &[f32];
    /// Applies one action row per instance (`num_envs × action_dim`).
    fn step(&mut self, actions: &[f32]);
    fn rewards(&self) -> &[f32];
    fn end(&self, env: usize) -> StepEnd;
    /// Names of per-instance diagnostics reported each step (e.g. tracking errors), averaged in logs.
    fn metric_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// `num_envs × metric_names().len()`, after the last step.
    fn metrics(&self) -> &[f32] {
        &[]
    }
    /// Episodes that ended since the last call.
    fn take_finished_episodes(&mut self) -> Vec<Episode>;
}
