/// A quintic polynomial on `[0, T]` with given position, velocity and acceleration at both ends
/// (the minimum-jerk family): `p(t) = Σ cᵢ tⁱ`, `i = 0..5`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    c: [f64; 6],
    duration_secs: f64,
}

impl Quintic {
    /// Boundary conditions `(p, v, a)` at `t = 0` and `t = T`.
    pub fn new(start: (f64, f64, f64), end: (f64, f64, f64), duration_secs: f64) -> Self {
        let (p0, v0, a0) = start;
        let (p1, v1, a1) = end;
        let t = duration_secs;
        let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
        // Closed form of the 6×6 boundary system (e.g. Biagiotti & Melchiorri, Trajectory Planning
        // for Automatic Machines and Robots, §2.1.5).
        let h = p1 - p0;
        let c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3);
        let c4 = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / (2.0 * t4);
        let c5 = (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t2) / (2.0 * t5);
        Self { c: [p0, v0, 0.5 * a0, c3, c4, c5], duration_secs }
    }

    pub fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    pub fn position(&self, t: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, c| acc * t + c)
    }

    pub fn velocity(&self, t: f64) -> f64 {
        let c = &self.c;
        c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])))
    }

    pub fn acceleration(&self, t: f64) -> f64 {
        let c = &self.c;
        2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]))
    }

    /// Largest |velocity| and |acceleration| over the interval, sampled finely enough for a quintic.
    pub fn peaks(&self, samples: usize) -> (f64, f64) {
        (0..=samples).fold((0.0_f64, 0.0_f64), |(v, a), i| {
            let t = self.duration_secs * i as f64 / samples as f64;
            (v.max(self.velocity(t).abs()), a.max(self.acceleration(t).abs()))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meets_its_boundary_conditions() {
        let q = Quintic::new((1.0, 0.5, 0.0), (3.0, -0.2, 0.0), 2.0);
        assert!((q.position(0.0) - 1.0).abs() < 1e-12 && (q.position(2.0) - 3.0).abs() < 1e-12);
        assert!((q.velocity(0.0) - 0.5).abs() < 1e-12 && (q.velocity(2.0) + 0.2).abs() < 1e-12);
        assert!(q.acceleration(0.0).abs() < 1e-12 && q.acceleration(2.0).abs() < 1e-12);
    }

    #[test]
    fn rest_to_rest_is_minimum_jerk() {
        // s(τ) = 10τ³ − 15τ⁴ + 6τ⁵; peak speed 1.875·h/T at the middle.
        let q = Quintic::new((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0);
        assert!((q.position(1.0 / 3.0) - 0.209_876_543_209_876_5).abs() < 1e-12);
        assert!((q.velocity(0.5) - 1.875).abs() < 1e-12);
        let (v, _) = q.peaks(200);
        assert!((v - 1.875).abs() < 1e-9);
    }
}
