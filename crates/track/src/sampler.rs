//! Failure-adaptive start sampling (BeyondMimic's): the reference is cut into bins of `bin_secs`
//! that never straddle two clips; each bin's failure count is an exponential moving average, and a
//! start bin is drawn with `p ∝ smoothed failures + uniform_ratio / bins`, the start frame uniformly
//! inside it.

use rand::Rng;

use crate::config::Sampling;
use crate::reference::ReferenceClip;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Bin {
    clip: usize,
    start: usize,
    end: usize,
}

/// The part of a [`StartSampler`] that changes as episodes fail.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct SamplerState {
    failure_ema: Vec<f64>,
    pending: Vec<f64>,
    cumulative: Vec<f64>,
    started: Vec<u64>,
    failed: Vec<u64>,
}

#[derive(Debug, Clone)]
pub struct StartSampler {
    config: Sampling,
    bins: Vec<Bin>,
    clip_names: Vec<String>,
    failure_ema: Vec<f64>,
    /// Failures per bin since the last [`Self::update`].
    pending: Vec<f64>,
    cumulative: Vec<f64>,
    /// Lifetime counts per clip: episodes started, episodes that failed.
    started: Vec<u64>,
    failed: Vec<u64>,
}

impl StartSampler {
    /// `last_start` is the last frame an episode may start on (one before the reference's end).
    pub fn new(config: Sampling, clips: &[ReferenceClip], bin_frames: usize, last_start: usize) -> Self {
        let bin_frames = bin_frames.max(1);
        let mut bins = Vec::new();
        for (c, clip) in clips.iter().enumerate() {
            let end = clip.end.min(last_start + 1);
            let mut start = clip.start;
            while start < end {
                bins.push(Bin { clip: c, start, end: (start + bin_frames).min(end) });
                start += bin_frames;
            }
        }
        if bins.is_empty() {
            bins.push(Bin { clip: 0, start: 0, end: 1 });
        }
        let n = bins.len();
        let mut sampler = Self {
            config,
            bins,
            clip_names: clips.iter().map(|c| c.name.clone()).collect(),
            failure_ema: vec![0.0; n],
            pending: vec![0.0; n],
            cumulative: vec![0.0; n],
            started: vec![0; clips.len().max(1)],
            failed: vec![0; clips.len().max(1)],
        };
        sampler.refresh();
        sampler
    }

    /// What the sampler has learned (failure rates and counts), for a checkpoint.
    pub(crate) fn learned(&self) -> SamplerState {
        SamplerState {
            failure_ema: self.failure_ema.clone(),
            pending: self.pending.clone(),
            cumulative: self.cumulative.clone(),
            started: self.started.clone(),
            failed: self.failed.clone(),
        }
    }

    /// Puts back what [`Self::learned`] returned; the bins must be this sampler's.
    pub(crate) fn restore(&mut self, state: SamplerState) -> Result<(), String> {
        let bins = self.bins.len();
        let clips = self.clip_names.len();
        if [state.failure_ema.len(), state.pending.len(), state.cumulative.len()] != [bins; 3]
            || [state.started.len(), state.failed.len()] != [clips; 2]
        {
            return Err(format!(
                "the saved sampler has other bins or clips than this reference's {bins} bins, {clips} clips"
            ));
        }
        (self.failure_ema, self.pending, self.cumulative, self.started, self.failed) =
            (state.failure_ema, state.pending, state.cumulative, state.started, state.failed);
        Ok(())
    }

    pub fn bin_count(&self) -> usize {
        self.bins.len()
    }

    fn bin_of(&self, frame: usize) -> Option<usize> {
        self.bins.iter().position(|b| b.start <= frame && frame < b.end)
    }

    /// Records an episode that failed at `frame`.
    pub fn record_failure(&mut self, frame: usize) {
        let bin = self.bin_of(frame).unwrap_or(self.bins.len() - 1);
        self.pending[bin] += 1.0;
        self.failed[self.bins[bin].clip] += 1;
    }

    /// Folds the failures recorded since the last call into the moving averages (once per step).
    pub fn update(&mut self) {
        if !self.config.adaptive {
            return;
        }
        let alpha = self.config.alpha;
        for (ema, pending) in self.failure_ema.iter_mut().zip(&mut self.pending) {
            *ema = alpha * *pending + (1.0 - alpha) * *ema;
            *pending = 0.0;
        }
        self.refresh();
    }

    /// The current start probability of each bin.
    pub fn probabilities(&self) -> Vec<f64> {
        let total = self.cumulative.last().copied().unwrap_or(1.0);
        let mut previous = 0.0;
        self.cumulative
            .iter()
            .map(|&c| {
                let p = (c - previous) / total;
                previous = c;
                p
            })
            .collect()
    }

    fn refresh(&mut self) {
        let n = self.bins.len();
        let floor = self.config.uniform_ratio / n as f64;
        let mut running = 0.0;
        for b in 0..n {
            let mut weight = floor;
            if self.config.adaptive {
                // A failure in a later bin of the same clip raises this one by λ^j.
                let mut factor = 1.0;
                for j in 0..=self.config.kernel_size {
                    let k = b + j;
                    if k >= n || self.bins[k].clip != self.bins[b].clip {
                        break;
                    }
                    weight += factor * self.failure_ema[k];
                    factor *= self.config.kernel_lambda;
                }
            }
            running += weight;
            self.cumulative[b] = running;
        }
        if running <= 0.0 {
            // No floor and no failures yet: uniform.
            for (b, c) in self.cumulative.iter_mut().enumerate() {
                *c = (b + 1) as f64;
            }
        }
    }

    /// Draws a start frame.
    pub fn sample(&mut self, rng: &mut impl Rng) -> usize {
        let total = self.cumulative.last().copied().unwrap_or(1.0);
        let x = rng.gen_range(0.0..total);
        let bin = self.cumulative.partition_point(|&c| c <= x).min(self.bins.len() - 1);
        let Bin { clip, start, end } = self.bins[bin];
        self.started[clip] += 1;
        rng.gen_range(start..end)
    }

    /// Per clip: name, episodes started in it, episodes that failed in it.
    pub fn clip_stats(&self) -> Vec<(String, u64, u64)> {
        self.clip_names.iter().enumerate().map(|(i, name)| (name.clone(), self.started[i], self.failed[i])).collect()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn clips() -> Vec<ReferenceClip> {
        vec![
            ReferenceClip { name: "a".into(), start: 0, end: 120 },
            ReferenceClip { name: "b".into(), start: 120, end: 200 },
        ]
    }

    #[test]
    fn bins_stay_inside_clips() {
        let s = StartSampler::new(Sampling::default(), &clips(), 50, 198);
        // a: 0–50, 50–100, 100–120; b: 120–170, 170–199.
        assert_eq!(s.bin_count(), 5);
        assert_eq!(s.bins[2], Bin { clip: 0, start: 100, end: 120 });
        assert_eq!(s.bins[4], Bin { clip: 1, start: 170, end: 199 });
        let p = s.probabilities();
        assert!(p.iter().all(|&x| (x - 0.2).abs() < 1e-12), "uniform before any failure: {p:?}");
    }

    #[test]
    fn failures_draw_starts_to_their_bin_and_the_one_before() {
        let config = Sampling { alpha: 0.5, ..Sampling::default() };
        let mut s = StartSampler::new(config, &clips(), 50, 198);
        for _ in 0..10 {
            s.record_failure(130);
        }
        s.update();
        // EMA of bin 3 = 0.5 · 10 = 5; bin 2 belongs to clip a, so the kernel stops at the clip.
        let floor = 0.1 / 5.0;
        let weights = [floor, floor, floor, floor + 5.0, floor];
        let total: f64 = weights.iter().sum();
        for (p, w) in s.probabilities().iter().zip(weights) {
            assert!((p - w / total).abs() < 1e-12);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let in_bin = (0..1000).filter(|_| (120..170).contains(&s.sample(&mut rng))).count();
        assert!(in_bin > 950, "{in_bin} of 1000 starts in the failing bin");
        assert_eq!(s.clip_stats()[1].2, 10);
    }

    #[test]
    fn the_kernel_reaches_back_within_a_clip() {
        let config = Sampling { alpha: 1.0, uniform_ratio: 0.0, ..Sampling::default() };
        let mut s = StartSampler::new(config, &clips(), 50, 198);
        s.record_failure(60);
        s.update();
        let p = s.probabilities();
        assert!((p[0] - 0.8 / 1.8).abs() < 1e-12 && (p[1] - 1.0 / 1.8).abs() < 1e-12, "{p:?}");
    }
}
