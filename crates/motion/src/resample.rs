use crate::{Fps, Quat, Vec3};

/// Where each output frame of a resampling falls between two input frames.
///
/// Output frame `k` is at `t_k = k / fps_out` for every `t_k` within the input's duration
/// `(n − 1) / fps_in`; it reads input frames `lo` and `lo + 1` with weight `alpha` on the second:
/// positions by lerp, rotations by slerp.
#[derive(Debug, Clone, PartialEq)]
pub struct ResamplePlan {
    /// `(lo, alpha)` per output frame.
    pub samples: Vec<(usize, f64)>,
}

/// Output times within this fraction of an input frame of the end still count as inside.
const END_TOLERANCE_FRAMES: f64 = 1e-9;

impl ResamplePlan {
    pub fn new(input_frames: usize, fps_in: Fps, fps_out: Fps) -> Self {
        if input_frames <= 1 {
            return Self { samples: vec![(0, 0.0); input_frames] };
        }
        let last = (input_frames - 1) as f64;
        let ratio = fps_in.get() / fps_out.get();
        let output_frames = (last / ratio + END_TOLERANCE_FRAMES).floor() as usize + 1;
        let samples = (0..output_frames)
            .map(|k| {
                let source = (k as f64 * ratio).min(last);
                let lo = (source.floor() as usize).min(input_frames - 2);
                (lo, source - lo as f64)
            })
            .collect();
        Self { samples }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Resamples a frame-major array of `per_frame` scalars.
    pub fn lerp_scalars(&self, values: &[f64], per_frame: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len() * per_frame);
        for &(lo, alpha) in &self.samples {
            let a = &values[lo * per_frame..(lo + 1) * per_frame];
            let b = values.get((lo + 1) * per_frame..(lo + 2) * per_frame).unwrap_or(a);
            out.extend(a.iter().zip(b).map(|(x, y)| x + alpha * (y - x)));
        }
        out
    }

    pub fn lerp_vectors(&self, values: &[Vec3], per_frame: usize) -> Vec<Vec3> {
        self.map_pairs(values, per_frame, |a, b, alpha| a.lerp(b, alpha))
    }

    /// Slerp along the shorter arc.
    pub fn slerp(&self, values: &[Quat], per_frame: usize) -> Vec<Quat> {
        self.map_pairs(values, per_frame, |a, b, alpha| {
            a.try_slerp(b, alpha, 1e-12).unwrap_or(if alpha < 0.5 { *a } else { *b })
        })
    }

    fn map_pairs<T: Copy>(&self, values: &[T], per_frame: usize, f: impl Fn(&T, &T, f64) -> T) -> Vec<T> {
        let mut out = Vec::with_capacity(self.len() * per_frame);
        for &(lo, alpha) in &self.samples {
            let a = &values[lo * per_frame..(lo + 1) * per_frame];
            let b = values.get((lo + 1) * per_frame..(lo + 2) * per_frame).unwrap_or(a);
            out.extend(a.iter().zip(b).map(|(x, y)| f(x, y, alpha)));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fps(x: f64) -> Fps {
        Fps::new(x).unwrap()
    }

    #[test]
    fn thirty_to_fifty_keeps_the_duration() {
        // 31 frames at 30 fps last 1 s; at 50 fps that is 51 frames.
        let plan = ResamplePlan::new(31, fps(30.0), fps(50.0));
        assert_eq!(plan.len(), 51);
        assert_eq!(plan.samples[0], (0, 0.0));
        // t = 1/50 s is input frame 0.6.
        assert!((plan.samples[1].1 - 0.6).abs() < 1e-12);
        assert_eq!(plan.samples[50].0, 29);
        assert!((plan.samples[50].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lerp_of_a_ramp_is_the_ramp() {
        let values: Vec<f64> = (0..31).map(|i| i as f64 / 30.0).collect();
        let plan = ResamplePlan::new(31, fps(30.0), fps(50.0));
        for (k, v) in plan.lerp_scalars(&values, 1).iter().enumerate() {
            assert!((v - k as f64 / 50.0).abs() < 1e-12);
        }
    }

    #[test]
    fn slerp_halfway_is_half_the_angle() {
        let a = Quat::identity();
        let b = Quat::from_euler_angles(0.0, 0.0, 1.0);
        let plan = ResamplePlan { samples: vec![(0, 0.5)] };
        let mid = plan.slerp(&[a, b], 1)[0];
        assert!((mid.angle() - 0.5).abs() < 1e-12);
    }
}
