//! Zero-phase Gaussian low-pass along time.
//!
//! Retargeted motion carries frame-to-frame chatter (IK switching between nearby solutions, a
//! keypoint's noise) that no motor and no floor could produce: differentiated twice, a 2 cm jump
//! over two frames asks for hundreds of newtons. A Gaussian of a few tens of milliseconds removes
//! it and leaves the movement: every output is a weighted mean of nearby frames, so joints stay
//! inside the range their inputs kept, and the filter has no lag.

/// Kernel weights reach this many standard deviations each side.
const RADIUS_SIGMAS: f64 = 4.0;

/// Normalized Gaussian weights for a standard deviation of `sigma_frames`, `2r + 1` of them with
/// `r = ⌊4σ⌋`; a single 1 for σ below a quarter frame (then nothing would change).
pub fn gaussian_kernel(sigma_frames: f64) -> Vec<f64> {
    let radius = (RADIUS_SIGMAS * sigma_frames.max(0.0)).floor() as usize;
    if radius == 0 {
        return vec![1.0];
    }
    let weights: Vec<f64> =
        (0..=2 * radius).map(|i| (-0.5 * ((i as f64 - radius as f64) / sigma_frames).powi(2)).exp()).collect();
    let sum: f64 = weights.iter().sum();
    weights.into_iter().map(|w| w / sum).collect()
}

/// Frame `index` of an `n`-frame clip mirrored about its first and last frames (`−k → k`,
/// `n − 1 + k → n − 1 − k`), repeatedly for kernels longer than the clip: a clip that starts or
/// ends at rest keeps doing so.
fn mirrored(index: isize, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let i = index.rem_euclid(period);
    (if i > n as isize - 1 { period - i } else { i }) as usize
}

/// `values` (frame-major, `per_frame` per frame) convolved along time with `kernel` (odd length,
/// centred), the ends mirrored.
pub fn filter_frames(values: &[f64], per_frame: usize, kernel: &[f64]) -> Vec<f64> {
    if per_frame == 0 || kernel.len() <= 1 {
        return values.to_vec();
    }
    let n = values.len() / per_frame;
    let radius = (kernel.len() / 2) as isize;
    let mut out = vec![0.0; values.len()];
    for t in 0..n {
        let row = &mut out[t * per_frame..(t + 1) * per_frame];
        for (k, w) in kernel.iter().enumerate() {
            let source = mirrored(t as isize + k as isize - radius, n);
            for (o, x) in row.iter_mut().zip(&values[source * per_frame..(source + 1) * per_frame]) {
                *o += w * x;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_is_a_normalized_symmetric_gaussian() {
        let k = gaussian_kernel(2.0);
        assert_eq!(k.len(), 17);
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        for i in 0..8 {
            assert_eq!(k[i], k[16 - i]);
        }
        // One standard deviation out the weight is e^(−½) of the centre's.
        assert!((k[6] / k[8] - (-0.5f64).exp()).abs() < 1e-15);
        assert_eq!(gaussian_kernel(0.2), vec![1.0]);
        assert_eq!(gaussian_kernel(0.0), vec![1.0]);
    }

    #[test]
    fn mirroring_reflects_about_the_end_frames() {
        let n = 5;
        let got: Vec<usize> = (-6..11).map(|i| mirrored(i, n)).collect();
        assert_eq!(got, [2, 3, 4, 3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1, 0, 1, 2]);
        assert_eq!(mirrored(-3, 1), 0);
    }

    #[test]
    fn lines_pass_through_and_a_spike_spreads_as_the_kernel() {
        let kernel = gaussian_kernel(1.5);
        // A straight line is unchanged inside the clip (the kernel is symmetric).
        let line: Vec<f64> = (0..30).flat_map(|t| [t as f64, -2.0 * t as f64]).collect();
        let out = filter_frames(&line, 2, &kernel);
        for t in 6..24 {
            assert!((out[2 * t] - t as f64).abs() < 1e-12 && (out[2 * t + 1] + 2.0 * t as f64).abs() < 1e-12);
        }
        // A one-frame spike becomes the kernel itself, its area kept.
        let mut spike = vec![0.0; 30];
        spike[15] = 1.0;
        let out = filter_frames(&spike, 1, &kernel);
        let r = kernel.len() / 2;
        for (k, w) in kernel.iter().enumerate() {
            assert!((out[15 + k - r] - w).abs() < 1e-15);
        }
        assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Every output is a weighted mean of inputs, so it stays within their range.
        let wild: Vec<f64> = (0..40).map(|t| ((t * 7919) % 13) as f64 - 6.0).collect();
        assert!(filter_frames(&wild, 1, &kernel).iter().all(|x| (-6.0..=6.0).contains(x)));
    }
}
