use serde::{Deserialize, Serialize};

/// Empirical observation normalization as rsl_rl's: running mean and variance over every sample
/// seen, `(x − mean) / (std + eps)`. Statistics are kept in f64 and merged per batch (Chan et al.),
/// so the order of batches does not change them beyond rounding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    pub eps: f64,
}

impl Normalizer {
    pub fn new(dim: usize) -> Self {
        Self { mean: vec![0.0; dim], var: vec![1.0; dim], count: 0.0, eps: 1e-2 }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds a batch of rows (`rows × dim`) into the statistics.
    pub fn update(&mut self, batch: &[f32]) {
        let dim = self.dim();
        if dim == 0 || batch.is_empty() {
            return;
        }
        let rows = batch.len() / dim;
        let n = rows as f64;
        let mut batch_mean = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for (m, &x) in batch_mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        batch_mean.iter_mut().for_each(|m| *m /= n);
        let mut batch_var = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for ((v, &x), m) in batch_var.iter_mut().zip(row).zip(&batch_mean) {
                let d = f64::from(x) - m;
                *v += d * d;
            }
        }
        batch_var.iter_mut().for_each(|v| *v /= n);
        let total = self.count + n;
        for k in 0..dim {
            let delta = batch_mean[k] - self.mean[k];
            let m2 = self.var[k] * self.count + batch_var[k] * n + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// `(x − mean) / (std + eps)` row by row, into `out`.
    pub fn normalize(&self, x: &[f32], out: &mut [f32]) {
        let (shift, scale) = self.affine();
        for (row_in, row_out) in x.chunks_exact(self.dim().max(1)).zip(out.chunks_exact_mut(self.dim().max(1))) {
            for (((o, &v), s), c) in row_out.iter_mut().zip(row_in).zip(&shift).zip(&scale) {
                *o = (v - s) * c;
            }
        }
    }

    /// The normalization as `(x − shift) · scale`, in f32 (what an exported graph holds).
    pub fn affine(&self) -> (Vec<f32>, Vec<f32>) {
        let shift = self.mean.iter().map(|&m| m as f32).collect();
        let scale = self.var.iter().map(|&v| (1.0 / (v.sqrt() + self.eps)) as f32).collect();
        (shift, scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_statistics_equal_the_whole_sample_statistics() {
        let data: Vec<f32> = (0..40).map(|i| ((i * 37) % 11) as f32 * 0.5 - (i % 3) as f32).collect();
        let mut whole = Normalizer::new(2);
        whole.update(&data);
        let mut batched = Normalizer::new(2);
        for chunk in data.chunks(6) {
            batched.update(chunk);
        }
        for k in 0..2 {
            let column: Vec<f64> = data.iter().skip(k).step_by(2).map(|&x| f64::from(x)).collect();
            let mean = column.iter().sum::<f64>() / column.len() as f64;
            let var = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / column.len() as f64;
            assert!((whole.mean[k] - mean).abs() < 1e-12 && (whole.var[k] - var).abs() < 1e-12);
            assert!((batched.mean[k] - mean).abs() < 1e-12 && (batched.var[k] - var).abs() < 1e-12);
        }
        assert_eq!(batched.count, 20.0);
    }

    #[test]
    fn normalizes_with_rsl_rl_formula() {
        let mut n = Normalizer::new(1);
        n.update(&[1.0, 3.0]);
        let mut out = [0.0];
        n.normalize(&[4.0], &mut out);
        assert!((out[0] - (4.0 - 2.0) / (1.0 + 0.01)).abs() < 1e-6);
    }
}
