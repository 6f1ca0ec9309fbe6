//! The One-Euro filter (Casiez, Roussel, Vogel, CHI 2012): a low-pass whose cutoff rises with the
//! signal's speed, so slow jitter is smoothed hard and fast motion passes with little lag. Offline,
//! the clip is filtered forwards and backwards and the two averaged, which cancels the remaining lag
//! to first order.

/// Filter settings: `min_cutoff_hz` at rest, plus `beta` Hz per unit/s of speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuro {
    pub min_cutoff_hz: f64,
    pub beta: f64,
    pub derivative_cutoff_hz: f64,
}

fn alpha(cutoff_hz: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt)
}

impl OneEuro {
    /// One causal pass over `x` sampled every `dt` seconds.
    pub fn causal(&self, x: &[f64], dt: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(x.len());
        let Some(&first) = x.first() else {
            return out;
        };
        let (mut previous, mut speed) = (first, 0.0);
        out.push(first);
        for &value in &x[1..] {
            let raw_speed = (value - previous) / dt;
            speed += alpha(self.derivative_cutoff_hz, dt) * (raw_speed - speed);
            let cutoff = self.min_cutoff_hz + self.beta * speed.abs();
            previous += alpha(cutoff, dt) * (value - previous);
            out.push(previous);
        }
        out
    }

    /// Forward and backward passes averaged: no lag to first order.
    pub fn zero_phase(&self, x: &[f64], dt: f64) -> Vec<f64> {
        let forward = self.causal(x, dt);
        let reversed: Vec<f64> = x.iter().rev().copied().collect();
        let backward = self.causal(&reversed, dt);
        forward.iter().zip(backward.iter().rev()).map(|(a, b)| 0.5 * (a + b)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms(a: &[f64], b: &[f64]) -> f64 {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    }

    #[test]
    fn jitter_shrinks_and_a_fast_ramp_is_followed_without_lag() {
        let dt = 1.0 / 30.0;
        let filter = OneEuro { min_cutoff_hz: 1.0, beta: 2.0, derivative_cutoff_hz: 1.0 };
        // ±1 cm alternating noise on a still point.
        let noisy: Vec<f64> = (0..90).map(|i| if i % 2 == 0 { 0.01 } else { -0.01 }).collect();
        let smooth = filter.zero_phase(&noisy, dt);
        assert!(rms(&smooth[10..80], &[0.0; 70]) < 0.003, "{:?}", &smooth[40..44]);
        // A 3 m/s ramp: the causal pass lags, the zero-phase one does not.
        let ramp: Vec<f64> = (0..90).map(|i| 3.0 * i as f64 * dt).collect();
        let causal = filter.causal(&ramp, dt);
        let zero = filter.zero_phase(&ramp, dt);
        let lag = ramp[45] - causal[45];
        assert!(lag > 0.01, "the causal pass should lag a ramp ({lag})");
        assert!((zero[45] - ramp[45]).abs() < 0.1 * lag, "zero-phase error {}", zero[45] - ramp[45]);
    }
}
