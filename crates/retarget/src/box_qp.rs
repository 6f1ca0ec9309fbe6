//! Dense box-constrained quadratic programs: `min ½ xᵀHx + gᵀx` subject to `l ≤ x ≤ u`, with `H`
//! symmetric positive definite (the IK's damping guarantees it).
//!
//! Why by hand: each IK iteration solves one such problem with ~35 variables, several times per
//! frame; a general conic solver (Clarabel, OSQP) spends most of its time on sparse setup and
//! interior-point iterations that a box QP of this size does not need. This is the primal
//! active-set method (Nocedal & Wright, *Numerical Optimization*, §16.5) specialised to bounds:
//! fix the variables at active bounds, solve the equality-constrained problem on the free ones by
//! Cholesky, step as far as feasibility allows (adding the blocking bound), and release the bound
//! whose multiplier has the wrong sign until none has. Each step strictly lowers the objective, so
//! it terminates; [`BoxQp::max_iterations`] is a guard, not a tolerance.

use nalgebra::{DMatrix, DVector};

/// Variables within this of a bound count as on it.
const BOUND_TOLERANCE: f64 = 1e-12;
/// A multiplier must have the wrong sign by more than this to release its bound.
const MULTIPLIER_TOLERANCE: f64 = 1e-12;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// Reusable workspace for box QPs of one size.
#[derive(Debug, Clone)]
pub struct BoxQp {
    n: usize,
    state: Vec<Bound>,
    free: Vec<usize>,
    reduced: DMatrix<f64>,
    rhs: DVector<f64>,
    /// Upper bound on active-set changes; the method converges in at most a few times `n`.
    pub max_iterations: usize,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpReport {
    pub iterations: usize,
    pub active_bounds: usize,
    /// False only if [`BoxQp::max_iterations`] was reached.
    pub converged: bool,
}

impl BoxQp {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            state: vec![Bound::Free; n],
            free: Vec::with_capacity(n),
            reduced: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
            max_iterations: 10 * n + 10,
        }
    }

    /// Solves in place: `x` is the starting point (clamped into the box) and the solution.
    /// Returns `None` when `H` restricted to the free variables is not positive definite.
    pub fn solve(
        &mut self,
        h: &DMatrix<f64>,
        g: &DVector<f64>,
        lower: &[f64],
        upper: &[f64],
        x: &mut DVector<f64>,
    ) -> Option<BoxQpReport> {
        let n = self.n;
        for i in 0..n {
            let clamped = x[i].clamp(lower[i], upper[i]);
            x[i] = clamped;
            self.state[i] = if clamped <= lower[i] + BOUND_TOLERANCE {
                Bound::Lower
            } else if clamped >= upper[i] - BOUND_TOLERANCE {
                Bound::Upper
            } else {
                Bound::Free
            };
        }
        for iteration in 0..self.max_iterations {
            // Equality-constrained minimiser over the free variables, the others held at x.
            self.free.clear();
            self.free.extend((0..n).filter(|&i| self.state[i] == Bound::Free));
            let m = self.free.len();
            let mut target = x.clone();
            if m > 0 {
                let mut reduced = self.reduced.view_mut((0, 0), (m, m));
                for (a, &i) in self.free.iter().enumerate() {
                    for (b, &j) in self.free.iter().enumerate() {
                        reduced[(a, b)] = h[(i, j)];
                    }
                    // rhs = −(g_F + H_{F,A} x_A)
                    let mut r = -g[i];
                    for j in 0..n {
                        if self.state[j] != Bound::Free {
                            r -= h[(i, j)] * x[j];
                        }
                    }
                    self.rhs[a] = r;
                }
                let cholesky = reduced.clone_owned().cholesky()?;
                let solution = cholesky.solve(&self.rhs.rows(0, m).clone_owned());
                for (a, &i) in self.free.iter().enumerate() {
                    target[i] = solution[a];
                }
            }
            // Ratio test: the largest step toward the target that stays in the box.
            let mut step = 1.0;
            let mut blocking = None;
            for &i in &self.free {
                let delta = target[i] - x[i];
                if delta < 0.0 && target[i] < lower[i] {
                    let t = (lower[i] - x[i]) / delta;
                    if t < step {
                        step = t;
                        blocking = Some((i, Bound::Lower));
                    }
                } else if delta > 0.0 && target[i] > upper[i] {
                    let t = (upper[i] - x[i]) / delta;
                    if t < step {
                        step = t;
                        blocking = Some((i, Bound::Upper));
                    }
                }
            }
            for &i in &self.free {
                x[i] += step.max(0.0) * (target[i] - x[i]);
            }
            if let Some((i, bound)) = blocking {
                x[i] = if bound == Bound::Lower { lower[i] } else { upper[i] };
                self.state[i] = bound;
                continue;
            }
            // At the free minimiser: release the bound whose multiplier has the wrong sign.
            let gradient = h * &*x + g;
            let mut release = None;
            let mut worst = MULTIPLIER_TOLERANCE;
            for i in 0..n {
                let pull = match self.state[i] {
                    Bound::Lower if lower[i] < upper[i] => -gradient[i],
                    Bound::Upper if lower[i] < upper[i] => gradient[i],
                    _ => 0.0,
                };
                if pull > worst {
                    worst = pull;
                    release = Some(i);
                }
            }
            match release {
                Some(i) => self.state[i] = Bound::Free,
                None => {
                    let active = self.state.iter().filter(|s| **s != Bound::Free).count();
                    return Some(BoxQpReport { iterations: iteration + 1, active_bounds: active, converged: true });
                }
            }
        }
        let active = self.state.iter().filter(|s| **s != Bound::Free).count();
        Some(BoxQpReport { iterations: self.max_iterations, active_bounds: active, converged: false })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn hand_computed_two_variable_case() {
        // min (x−2)² + (y+1)² with 0 ≤ x ≤ 1, 0 ≤ y ≤ 3 → (1, 0).
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let g = DVector::from_vec(vec![-4.0, 2.0]);
        let mut x = DVector::zeros(2);
        let report = BoxQp::new(2).solve(&h, &g, &[0.0, 0.0], &[1.0, 3.0], &mut x).unwrap();
        assert!(report.converged);
        assert_eq!(report.active_bounds, 2);
        assert!((x[0] - 1.0).abs() < 1e-12 && x[1].abs() < 1e-12, "{x}");
    }

    #[test]
    fn coupled_case_releases_a_bound() {
        // H = [[2,1],[1,2]], g = (−3, 0): unconstrained (2, −1); with y ≥ 0 the optimum is x = 1.5, y = 0.
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let g = DVector::from_vec(vec![-3.0, 0.0]);
        let mut x = DVector::from_vec(vec![-5.0, 5.0]);
        BoxQp::new(2).solve(&h, &g, &[-10.0, 0.0], &[10.0, 10.0], &mut x).unwrap();
        assert!((x[0] - 1.5).abs() < 1e-12 && x[1].abs() < 1e-12, "{x}");
    }

    proptest! {
        /// The KKT conditions hold at the returned point: feasible, zero gradient on free
        /// variables, multipliers of the right sign on active bounds.
        #[test]
        fn solutions_satisfy_kkt(seed in 0u64..1000, n in 1usize..12) {
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let mut next = || { state = state.wrapping_mul(6364136223846793005).wrapping_add(1); ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0 };
            let a = DMatrix::from_fn(n + 2, n, |_, _| next());
            let h = a.transpose() * &a + DMatrix::identity(n, n) * 0.1;
            let g = DVector::from_fn(n, |_, _| 3.0 * next());
            let lower: Vec<f64> = (0..n).map(|_| -0.5 - next().abs()).collect();
            let upper: Vec<f64> = (0..n).map(|_| 0.5 + next().abs()).collect();
            let mut x = DVector::zeros(n);
            let report = BoxQp::new(n).solve(&h, &g, &lower, &upper, &mut x).unwrap();
            prop_assert!(report.converged);
            let gradient = &h * &x + &g;
            for i in 0..n {
                prop_assert!(x[i] >= lower[i] - 1e-12 && x[i] <= upper[i] + 1e-12);
                if x[i] > lower[i] + 1e-9 && x[i] < upper[i] - 1e-9 {
                    prop_assert!(gradient[i].abs() < 1e-8, "free gradient {}", gradient[i]);
                } else if x[i] <= lower[i] + 1e-9 {
                    prop_assert!(gradient[i] >= -1e-8);
                } else {
                    prop_assert!(gradient[i] <= 1e-8);
                }
            }
        }
    }
}
