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

/// Reusable workspace for box QPs of one size: every buffer is allocated once, so a solve does no
/// allocation (it runs several times per IK iteration).
#[derive(Debug, Clone)]
pub struct BoxQp {
    n: usize,
    state: Vec<Bound>,
    free: Vec<usize>,
    /// `H` restricted to the free variables, row-major with stride `free.len()`; factorised in place.
    reduced: Vec<f64>,
    rhs: Vec<f64>,
    active: Vec<usize>,
    target: Vec<f64>,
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
            reduced: vec![0.0; n * n],
            rhs: vec![0.0; n],
            active: Vec::with_capacity(n),
            target: vec![0.0; n],
            max_iterations: 10 * n + 10,
        }
    }

    /// Solves in place: `x` is the starting point (clamped into the box, and put on the bounds that
    /// were active when the previous solve ended) and the solution.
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
        // Column-major storage of a symmetric matrix: entry (i, j) at i + j·n either way round.
        let h = h.as_slice();
        let x = x.as_mut_slice();
        // Warm start: the bounds active at the end of the previous solve start active again (a
        // wrong guess costs one release; a right one saves a factorisation per bound).
        for i in 0..n {
            let clamped = match self.state[i] {
                Bound::Lower => lower[i],
                Bound::Upper => upper[i],
                Bound::Free => x[i].clamp(lower[i], upper[i]),
            };
            x[i] = clamped;
            self.state[i] = if clamped <= lower[i] + BOUND_TOLERANCE {
                Bound::Lower
            } else if clamped >= upper[i] - BOUND_TOLERANCE {
                Bound::Upper
            } else {
                Bound::Free
            };
        }
        // The free variables and the Cholesky factor of `H` restricted to them, in that order; a
        // bound that becomes active or is released updates the factor (O(m²)) instead of
        // refactorising it (O(m³)).
        self.free.clear();
        self.free.extend((0..n).filter(|&i| self.state[i] == Bound::Free));
        let m = self.free.len();
        for (a, &i) in self.free.iter().enumerate() {
            for (b, &j) in self.free.iter().enumerate().take(a + 1) {
                self.reduced[a * n + b] = h[i * n + j];
            }
        }
        if !cholesky_in_place(&mut self.reduced, m, n) {
            return None;
        }
        for iteration in 0..self.max_iterations {
            // Equality-constrained minimiser over the free variables, the others held at x.
            let m = self.free.len();
            self.target.copy_from_slice(x);
            self.active.clear();
            self.active.extend((0..n).filter(|&j| self.state[j] != Bound::Free));
            if m > 0 {
                for (a, &i) in self.free.iter().enumerate() {
                    let column = &h[i * n..(i + 1) * n];
                    // rhs = −(g_F + H_{F,A} x_A)
                    self.rhs[a] = -g[i] - self.active.iter().map(|&j| column[j] * x[j]).sum::<f64>();
                }
                cholesky_solve_in_place(&self.reduced, m, n, &mut self.rhs[..m]);
                for (a, &i) in self.free.iter().enumerate() {
                    self.target[i] = self.rhs[a];
                }
            }
            // Ratio test: the largest step toward the target that stays in the box.
            let mut step = 1.0;
            let mut blocking = None;
            for &i in &self.free {
                let (target, delta) = (self.target[i], self.target[i] - x[i]);
                if delta < 0.0 && target < lower[i] {
                    let t = (lower[i] - x[i]) / delta;
                    if t < step {
                        step = t;
                        blocking = Some((i, Bound::Lower));
                    }
                } else if delta > 0.0 && target > upper[i] {
                    let t = (upper[i] - x[i]) / delta;
                    if t < step {
                        step = t;
                        blocking = Some((i, Bound::Upper));
                    }
                }
            }
            for &i in &self.free {
                x[i] += step.max(0.0) * (self.target[i] - x[i]);
            }
            if let Some((i, bound)) = blocking {
                x[i] = if bound == Bound::Lower { lower[i] } else { upper[i] };
                self.state[i] = bound;
                if let Some(a) = self.free.iter().position(|&f| f == i) {
                    factor_remove(&mut self.reduced, m, n, a, &mut self.rhs);
                    self.free.remove(a);
                }
                continue;
            }
            // At the free minimiser: release the bound whose multiplier (the gradient there) has
            // the wrong sign.
            let mut release = None;
            let mut worst = MULTIPLIER_TOLERANCE;
            for &i in &self.active {
                let column = &h[i * n..(i + 1) * n];
                let gradient = g[i] + column.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>();
                let pull = match self.state[i] {
                    Bound::Lower if lower[i] < upper[i] => -gradient,
                    Bound::Upper if lower[i] < upper[i] => gradient,
                    _ => 0.0,
                };
                if pull > worst {
                    worst = pull;
                    release = Some(i);
                }
            }
            match release {
                Some(i) => {
                    self.state[i] = Bound::Free;
                    for (a, &f) in self.free.iter().enumerate() {
                        self.rhs[a] = h[i * n + f];
                    }
                    if !factor_append(&mut self.reduced, m, n, &mut self.rhs[..m], h[i * n + i]) {
                        return None;
                    }
                    self.free.push(i);
                }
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

/// Overwrites the lower triangle of the `m × m` matrix `a` (row-major, rows `stride` apart) with
/// its Cholesky factor `L` (`a = L Lᵀ`); false if `a` is not positive definite. Only the lower
/// triangle is read.
fn cholesky_in_place(a: &mut [f64], m: usize, stride: usize) -> bool {
    for j in 0..m {
        let row_j = &mut a[j * stride..j * stride + j + 1];
        let d = row_j[j] - row_j[..j].iter().map(|x| x * x).sum::<f64>();
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let inverse = 1.0 / d;
        for i in j + 1..m {
            let (head, tail) = a.split_at_mut(i * stride);
            let row_j = &head[j * stride..j * stride + j];
            let row_i = &mut tail[..j + 1];
            let dot: f64 = row_i[..j].iter().zip(row_j).map(|(x, y)| x * y).sum();
            row_i[j] = (row_i[j] - dot) * inverse;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with a factor from [`cholesky_in_place`].
fn cholesky_solve_in_place(l: &[f64], m: usize, stride: usize, b: &mut [f64]) {
    for i in 0..m {
        let row = &l[i * stride..i * stride + i];
        let dot: f64 = row.iter().zip(&b[..i]).map(|(x, y)| x * y).sum();
        b[i] = (b[i] - dot) / l[i * stride + i];
    }
    for i in (0..m).rev() {
        let dot: f64 = (i + 1..m).map(|k| l[k * stride + i] * b[k]).sum();
        b[i] = (b[i] - dot) / l[i * stride + i];
    }
}

/// Removes variable `k` from the `m × m` factor `L`: the rows below move up a place, and the
/// trailing block absorbs `L`'s column `k` by a rank-one update (`L₃₃' L₃₃'ᵀ = L₃₃ L₃₃ᵀ + l lᵀ`).
fn factor_remove(l: &mut [f64], m: usize, stride: usize, k: usize, work: &mut [f64]) {
    let tail = m - 1 - k;
    for i in 0..tail {
        work[i] = l[(k + 1 + i) * stride + k];
    }
    for i in k + 1..m {
        for j in 0..k {
            l[(i - 1) * stride + j] = l[i * stride + j];
        }
        for j in k + 1..=i {
            l[(i - 1) * stride + j - 1] = l[i * stride + j];
        }
    }
    for c in 0..tail {
        let d = k + c;
        let diagonal = l[d * stride + d];
        let r = diagonal.hypot(work[c]);
        let (cos, sin) = (r / diagonal, work[c] / diagonal);
        l[d * stride + d] = r;
        for (i, w) in work.iter_mut().enumerate().take(tail).skip(c + 1) {
            let at = (k + i) * stride + d;
            l[at] = (l[at] + sin * *w) / cos;
            *w = cos * *w - sin * l[at];
        }
    }
}

/// Appends a variable to the `m × m` factor `L`, given its column of `H` against the factor's
/// variables (overwritten) and its diagonal entry; false if the result is not positive definite.
fn factor_append(l: &mut [f64], m: usize, stride: usize, column: &mut [f64], diagonal: f64) -> bool {
    for i in 0..m {
        let dot: f64 = l[i * stride..i * stride + i].iter().zip(&column[..i]).map(|(x, y)| x * y).sum();
        column[i] = (column[i] - dot) / l[i * stride + i];
    }
    let d = diagonal - column.iter().map(|x| x * x).sum::<f64>();
    if d <= 0.0 || !d.is_finite() {
        return false;
    }
    l[m * stride..m * stride + m].copy_from_slice(column);
    l[m * stride + m] = d.sqrt();
    true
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
        fn solutions_satisfy_kkt(seed in 0u64..1000, n in 1usize..40, width in 0.01f64..1.0) {
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let mut next = || { state = state.wrapping_mul(6364136223846793005).wrapping_add(1); ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0 };
            let a = DMatrix::from_fn(n + 2, n, |_, _| next());
            let h = a.transpose() * &a + DMatrix::identity(n, n) * 0.1;
            let g = DVector::from_fn(n, |_, _| 3.0 * next());
            let lower: Vec<f64> = (0..n).map(|_| -width * (0.5 + next().abs())).collect();
            let upper: Vec<f64> = (0..n).map(|_| width * (0.5 + next().abs())).collect();
            let mut qp = BoxQp::new(n);
            // A first solve of another problem leaves its active set behind as the warm start.
            let mut x = DVector::zeros(n);
            qp.solve(&h, &(-&g), &lower, &upper, &mut x).unwrap();
            let mut x = DVector::zeros(n);
            let report = qp.solve(&h, &g, &lower, &upper, &mut x).unwrap();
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
