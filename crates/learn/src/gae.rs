use serde::{Deserialize, Serialize};

use crate::StepEnd;

/// Generalized advantage estimation over a rollout of `T` steps × `n` instances (row `t` holds the
/// `n` instances of step `t`).
///
/// A terminated step ends the return. A truncated step also ends the episode, but the return would
/// have gone on, so its reward is bootstrapped with `γ · terminal_values[t, i]`, the critic's value of
/// the state the episode stopped in (rsl_rl's time-out bootstrapping). `last_values` are the values of
/// the observations after the final step. Returns `(advantages, returns)`, with
/// `returns = advantages + values`.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    ends: &[StepEnd],
    terminal_values: &[f32],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = last_values.len();
    let steps = rewards.len().checked_div(n).unwrap_or(0);
    let mut advantages = vec![0.0f32; rewards.len()];
    let mut next_advantage = vec![0.0f32; n];
    for t in (0..steps).rev() {
        for i in 0..n {
            let k = t * n + i;
            let next_value = if t + 1 == steps { last_values[i] } else { values[k + n] };
            let (reward, continues) = match ends[k] {
                StepEnd::Running => (rewards[k], 1.0),
                StepEnd::Terminated => (rewards[k], 0.0),
                StepEnd::Truncated => (rewards[k] + gamma * terminal_values[k], 0.0),
            };
            let delta = reward + gamma * continues * next_value - values[k];
            next_advantage[i] = delta + gamma * lambda * continues * next_advantage[i];
            advantages[k] = next_advantage[i];
        }
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    (advantages, returns)
}

/// The learning rate, adapted per minibatch by the KL divergence between the policy that collected
/// the data and the current one (rsl_rl's "adaptive" schedule): ÷1.5 above twice the target, ×1.5
/// below half of it, kept within bounds ([`AdaptiveLr::MIN`], [`AdaptiveLr::MAX`] by default: rsl_rl's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveLr {
    pub lr: f64,
    /// `None`: a fixed learning rate.
    pub desired_kl: Option<f64>,
}

impl AdaptiveLr {
    pub const MIN: f64 = 1e-5;
    pub const MAX: f64 = 1e-2;

    /// One minibatch's step of the schedule, the rate kept within `[min, max]`.
    pub fn adapt(&mut self, kl: f64, min: f64, max: f64) {
        let Some(target) = self.desired_kl else { return };
        if kl > 2.0 * target {
            self.lr = (self.lr / 1.5).max(min);
        } else if kl < target / 2.0 && kl > 0.0 {
            self.lr = (self.lr * 1.5).min(max);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use StepEnd::{Running, Terminated, Truncated};

    fn close(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
    }

    /// Two instances, three steps. Instance 0 is truncated at step 1 (its episode's last state is
    /// worth 10) and runs on; instance 1 fails at step 2.
    #[test]
    fn hand_computed_advantages_with_truncation_bootstrapping() {
        let (g, l) = (0.9f32, 0.5f32);
        let rewards = [1.0, 2.0, /* t1 */ 1.0, 0.0, /* t2 */ 2.0, -1.0];
        let values = [4.0, 3.0, /* t1 */ 5.0, 1.0, /* t2 */ 6.0, 0.5];
        let ends = [Running, Running, Truncated, Running, Running, Terminated];
        let terminal = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0];
        let last = [7.0, 100.0];
        let (adv, ret) = gae(&rewards, &values, &ends, &terminal, &last, g, l);

        // Instance 0: t2 δ = 2 + 0.9·7 − 6 = 2.3; A2 = 2.3.
        // t1 truncated: δ = (1 + 0.9·10) − 5 = 5, no continuation: A1 = 5.
        // t0: δ = 1 + 0.9·5 − 4 = 1.5; A0 = 1.5 + 0.45·5 = 3.75.
        // Instance 1: t2 terminated: δ = −1 − 0.5 = −1.5 (the 100 is never seen); A2 = −1.5.
        // t1: δ = 0 + 0.9·0.5 − 1 = −0.55; A1 = −0.55 + 0.45·(−1.5) = −1.225.
        // t0: δ = 2 + 0.9·1 − 3 = −0.1; A0 = −0.1 + 0.45·(−1.225) = −0.65125.
        let expected = [3.75, -0.65125, 5.0, -1.225, 2.3, -1.5];
        assert!(close(&adv, &expected), "{adv:?}");
        let expected_returns: Vec<f32> = expected.iter().zip(&values).map(|(a, v)| a + v).collect();
        assert!(close(&ret, &expected_returns), "{ret:?}");
    }

    #[test]
    fn lambda_one_without_ends_is_the_discounted_return_minus_value() {
        let rewards = [1.0, 1.0, 1.0];
        let values = [0.5, 0.25, 0.125];
        let (adv, _) = gae(&rewards, &values, &[Running; 3], &[0.0; 3], &[2.0], 0.5, 1.0);
        // Returns: from t2 1 + 0.5·2 = 2, from t1 1 + 0.5·2 = 2, from t0 1 + 0.5·2 = 2.
        assert!(close(&adv, &[2.0 - 0.5, 2.0 - 0.25, 2.0 - 0.125]), "{adv:?}");
    }

    #[test]
    fn adaptive_lr_follows_the_kl_and_stays_in_bounds() {
        let mut lr = AdaptiveLr { lr: 1e-3, desired_kl: Some(0.01) };
        lr.adapt(0.05, AdaptiveLr::MIN, AdaptiveLr::MAX);
        assert!((lr.lr - 1e-3 / 1.5).abs() < 1e-12);
        lr.adapt(0.01, AdaptiveLr::MIN, AdaptiveLr::MAX);
        assert!((lr.lr - 1e-3 / 1.5).abs() < 1e-12);
        lr.adapt(0.001, AdaptiveLr::MIN, AdaptiveLr::MAX);
        assert!((lr.lr - 1e-3).abs() < 1e-12);
        lr.adapt(0.0, AdaptiveLr::MIN, AdaptiveLr::MAX);
        assert!((lr.lr - 1e-3).abs() < 1e-12, "a zero KL (no change) leaves it");
        for _ in 0..40 {
            lr.adapt(1e-6, AdaptiveLr::MIN, AdaptiveLr::MAX);
        }
        assert_eq!(lr.lr, AdaptiveLr::MAX);
        // A lower floor lets a KL that stays over twice the target take the rate below 1e-5.
        let mut low = AdaptiveLr { lr: 1e-5, desired_kl: Some(0.01) };
        for _ in 0..10 {
            low.adapt(0.05, 1e-7, AdaptiveLr::MAX);
        }
        assert!((low.lr - 1e-5 / 1.5f64.powi(10)).abs() < 1e-15, "{}", low.lr);
        low.adapt(0.05, 1e-6, AdaptiveLr::MAX);
        assert_eq!(low.lr, 1e-6, "a raised floor lifts the rate to it at the next step down");
        let mut fixed = AdaptiveLr { lr: 3e-4, desired_kl: None };
        fixed.adapt(10.0, AdaptiveLr::MIN, AdaptiveLr::MAX);
        assert_eq!(fixed.lr, 3e-4);
    }
}
