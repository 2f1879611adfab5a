//! Updates of the interface values between coupling iterations: constant relaxation, Aitken's
//! dynamic relaxation and the interface quasi-Newton method with a least-squares Jacobian
//! (IQN-ILS, Degroote, Bathe & Vierendeels 2009, as preCICE implements it).
//!
//! The unknown x is the vector of interface values at the end of the macro step; one coupling
//! iteration evaluates the fixed-point map H (every component steps from inputs built on x, then
//! the exchange) and gives the residual r = H(x) − x. Everything works in the scaled space
//! x_i / s_i (one scale per connection: a force in N and a displacement in m are otherwise 1e8
//! apart), with the scales fixed while a step is iterated.
//!
//! IQN-ILS keeps the differences of residuals (V) and of map values (W) of the iterations, of this
//! step and of the last `reuse` steps, newest first. The update is x⁺ = H(x) + W α with α the
//! least-squares solution of V α ≈ −r, by a modified Gram–Schmidt QR (twice, for orthogonality)
//! that drops a column whose part orthogonal to the newer ones is below `filter` times its norm
//! (the QR2 filter of Haelterman et al. 2016), and stops at n independent columns. With no usable
//! column (the first iteration without reuse) the update is a relaxation x⁺ = x + ω₀ r. On a
//! linear map the iterate after n + 1 evaluations is exact (the method is then equivalent to
//! GMRES; Walker & Ni 2011).
//!
//! The first iterate of a step, the order-p extrapolation, is corrected by the last converged
//! step's correction ([`Accelerator::predict`]). All storage is allocated in
//! [`Accelerator::new`].

use super::modifier::Modifier;

/// How the next iterate is found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Method {
    /// x⁺ = x + ω r.
    Relax(f64),
    /// Aitken's Δ² relaxation, starting each step from ω₀.
    Aitken(f64),
    /// IQN-ILS with the columns of the last `reuse` steps, first-iteration relaxation `omega0`,
    /// QR2 filter `filter`.
    Iqn {
        omega0: f64,
        reuse: usize,
        filter: f64,
    },
}

#[derive(Clone, Debug)]
pub(super) struct Accelerator {
    method: Method,
    n: usize,
    /// Iteration within the step.
    k: usize,
    omega: f64,
    r: Vec<f64>,
    r_prev: Vec<f64>,
    h_prev: Vec<f64>,
    // IQN-ILS: a ring of columns (V and W, n values each), newest at `head - 1`.
    cap: usize,
    v: Vec<f64>,
    w: Vec<f64>,
    col_step: Vec<u64>,
    head: usize,
    len: usize,
    step: u64,
    // QR work: at most n orthonormal columns, R (n × n, column-major), the source column of each.
    q: Vec<f64>,
    rr: Vec<f64>,
    idx: Vec<usize>,
    tmp: Vec<f64>,
    alpha: Vec<f64>,
    /// The corrected predictor of the first iterate.
    modifier: Modifier,
}

impl Accelerator {
    /// An accelerator for `n` unknowns, iterating at most `max_iter` times per step.
    pub fn new(method: Method, n: usize, max_iter: usize) -> Self {
        let cap = match method {
            Method::Iqn { reuse, .. } => (max_iter.max(1) * (reuse + 1)).clamp(1, 4096),
            _ => 0,
        };
        let z = |m: usize| vec![0.0; m];
        Accelerator {
            method,
            n,
            k: 0,
            omega: 1.0,
            r: z(n),
            r_prev: z(n),
            h_prev: z(n),
            cap,
            v: z(cap * n),
            w: z(cap * n),
            col_step: vec![0; cap],
            head: 0,
            len: 0,
            step: 0,
            q: z(if cap > 0 { n * n } else { 0 }),
            rr: z(if cap > 0 { n * n } else { 0 }),
            idx: vec![0; if cap > 0 { n } else { 0 }],
            tmp: z(n),
            alpha: z(n),
            modifier: Modifier::new(n),
        }
    }

    /// A new macro step begins (the columns of older steps stay for IQN-ILS's reuse).
    pub fn begin_step(&mut self) {
        self.k = 0;
        self.step += 1;
        self.modifier.begin();
    }

    /// The current step's attempt was discarded (a rejected adaptive step): its columns go.
    pub fn discard_step(&mut self) {
        while self.len > 0 {
            let newest = (self.head + self.cap - 1) % self.cap;
            if self.col_step[newest] != self.step {
                break;
            }
            self.head = newest;
            self.len -= 1;
        }
        self.k = 0;
        self.modifier.discard();
    }

    /// Forgets every column (the problem changed: a restart).
    pub fn clear(&mut self) {
        self.len = 0;
        self.modifier.clear();
    }

    /// Corrects the predicted first iterate `x` of a step of length `h` (extrapolation order
    /// `p`) by the last converged step's correction, scaled as the predictor's error, H^(p+1):
    /// the predictor's error changes little from one step to the next (Hamming's modifier of a
    /// predictor–corrector method). Adaptive IQN-ILS, `--tol 1e-4`: 1.01–1.09 evaluations per
    /// step instead of 1.83–1.90 on the seed, Gauss–Seidel 1.64 instead of 1.86 on the wheel and
    /// 1.49 instead of 1.82 on the RailCar.
    pub fn predict(&mut self, x: &mut [f64], h: f64, p: usize) {
        self.modifier.predict(x, h, p, true);
    }

    /// The step of length `h` converged on the end values `x`.
    pub fn end_step(&mut self, x: &[f64], h: f64) {
        self.modifier.end_step(|i| x[i], h);
    }

    /// Columns kept.
    #[cfg(test)]
    pub fn columns(&self) -> usize {
        self.len
    }

    /// Replaces the iterate `x` (whose map value is `hx`) by the next one; `s` are the scales.
    pub fn next(&mut self, x: &mut [f64], hx: &[f64], s: &[f64]) {
        debug_assert!(x.len() == self.n && hx.len() == self.n && s.len() == self.n);
        for i in 0..self.n {
            self.r[i] = hx[i] - x[i];
        }
        match self.method {
            Method::Relax(w) => relax(x, &self.r, w),
            Method::Aitken(w0) => {
                self.omega = match self.k {
                    0 => w0,
                    _ => aitken(self.omega, &self.r, &self.r_prev, s),
                };
                relax(x, &self.r, self.omega);
            }
            Method::Iqn {
                omega0,
                reuse,
                filter,
            } => {
                if self.k > 0 {
                    self.push_column(hx);
                }
                if !self.quasi_newton(x, hx, s, reuse, filter) {
                    relax(x, &self.r, omega0);
                }
            }
        }
        self.r_prev.copy_from_slice(&self.r);
        self.h_prev.copy_from_slice(hx);
        self.k += 1;
    }

    /// Appends (r − r_prev, hx − h_prev) as the newest column.
    fn push_column(&mut self, hx: &[f64]) {
        let (n, at) = (self.n, self.head * self.n);
        for i in 0..n {
            self.v[at + i] = self.r[i] - self.r_prev[i];
            self.w[at + i] = hx[i] - self.h_prev[i];
        }
        self.col_step[self.head] = self.step;
        self.head = (self.head + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// The IQN-ILS update; false when no column is usable.
    fn quasi_newton(
        &mut self,
        x: &mut [f64],
        hx: &[f64],
        s: &[f64],
        reuse: usize,
        eps: f64,
    ) -> bool {
        let m = self.factor(s, reuse, eps);
        if m == 0 {
            return false;
        }
        let n = self.n;
        // α = −R⁻¹ Qᵀ (r / s).
        for j in 0..m {
            let qj = &self.q[j * n..(j + 1) * n];
            self.alpha[j] = -(0..n).map(|i| qj[i] * self.r[i] / s[i]).sum::<f64>();
        }
        for j in (0..m).rev() {
            let mut a = self.alpha[j];
            for l in j + 1..m {
                a -= self.rr[l * n + j] * self.alpha[l];
            }
            self.alpha[j] = a / self.rr[j * n + j];
        }
        x.copy_from_slice(hx);
        for j in 0..m {
            let at = self.idx[j] * n;
            for i in 0..n {
                x[i] += self.alpha[j] * self.w[at + i];
            }
        }
        true
    }

    /// QR of the scaled usable columns, newest first, with the QR2 filter; returns the number m
    /// of columns kept (Q in `q`, R in `rr`, their ring positions in `idx`).
    fn factor(&mut self, s: &[f64], reuse: usize, eps: f64) -> usize {
        let n = self.n;
        let oldest = self.step.saturating_sub(reuse as u64);
        let mut m = 0;
        for c in 0..self.len {
            let pos = (self.head + self.cap - 1 - c) % self.cap;
            if self.col_step[pos] < oldest {
                break;
            }
            let col = &self.v[pos * n..(pos + 1) * n];
            for i in 0..n {
                self.tmp[i] = col[i] / s[i];
            }
            let norm0 = norm(&self.tmp);
            if !(norm0 > 0.0 && norm0.is_finite()) {
                continue;
            }
            for j in 0..m {
                self.rr[m * n + j] = 0.0;
            }
            for _pass in 0..2 {
                for j in 0..m {
                    let qj = &self.q[j * n..(j + 1) * n];
                    let d: f64 = (0..n).map(|i| qj[i] * self.tmp[i]).sum();
                    for i in 0..n {
                        self.tmp[i] -= d * qj[i];
                    }
                    self.rr[m * n + j] += d;
                }
            }
            let nrm = norm(&self.tmp);
            if nrm < eps * norm0 {
                continue;
            }
            for i in 0..n {
                self.q[m * n + i] = self.tmp[i] / nrm;
            }
            self.rr[m * n + m] = nrm;
            self.idx[m] = pos;
            m += 1;
            if m == n {
                break;
            }
        }
        m
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn relax(x: &mut [f64], r: &[f64], w: f64) {
    for (xi, ri) in x.iter_mut().zip(r) {
        *xi += w * ri;
    }
}

/// Aitken's ω_k = −ω_{k−1} r_{k−1}ᵀ (r_k − r_{k−1}) / |r_k − r_{k−1}|² (scaled).
fn aitken(omega: f64, r: &[f64], r_prev: &[f64], s: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..r.len() {
        let (a, d) = (r_prev[i] / s[i], (r[i] - r_prev[i]) / s[i]);
        num += a * d;
        den += d * d;
    }
    let w = -omega * num / den;
    if den > 0.0 && w.is_finite() {
        w
    } else {
        omega
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// H(x) = A x + b for a fixed, non-symmetric A with spectral radius > 1 (plain fixed-point
    /// iteration diverges).
    fn linear(n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] =
                    ((i * 7 + j * 3) % 5) as f64 * 0.6 - 0.9 + if i == j { 0.3 } else { 0.0 };
            }
        }
        let b = (0..n).map(|i| 1.0 + i as f64).collect();
        (a, b)
    }

    fn apply(a: &[f64], b: &[f64], x: &[f64], s: &[f64], out: &mut [f64]) {
        let n = b.len();
        for i in 0..n {
            // Work in physical units: x_i = s_i ξ_i.
            out[i] = s[i] * (b[i] + (0..n).map(|j| a[i * n + j] * x[j] / s[j]).sum::<f64>());
        }
    }

    /// Evaluations until |r| ≤ tol·|hx| (or `max`).
    fn solve(method: Method, n: usize, s: &[f64], max: usize) -> (usize, f64) {
        let (a, b) = linear(n);
        let mut acc = Accelerator::new(method, n, max);
        acc.begin_step();
        let mut x = vec![0.0; n];
        let mut hx = vec![0.0; n];
        for it in 1..=max {
            apply(&a, &b, &x, s, &mut hx);
            let res = (0..n)
                .map(|i| ((hx[i] - x[i]) / s[i]).abs())
                .fold(0.0, f64::max);
            if res <= 1e-10 {
                return (it, res);
            }
            acc.next(&mut x, &hx, s);
        }
        (max, f64::NAN)
    }

    #[test]
    fn iqn_ils_solves_a_linear_map_in_n_plus_2_evaluations_at_any_scaling() {
        let iqn = Method::Iqn {
            omega0: 0.1,
            reuse: 0,
            filter: 1e-3,
        };
        for n in [1, 2, 3, 5, 8] {
            for s in [
                vec![1.0; n],
                (0..n).map(|i| 10f64.powi(4 * i as i32 - 8)).collect(),
            ] {
                let (it, res) = solve(iqn, n, &s, 50);
                // n + 1 evaluations give n columns and an exact iterate; one more confirms it.
                assert!(it <= n + 2, "n = {n}: {it} evaluations, residual {res}");
            }
        }
        // Plain fixed-point iteration diverges on the same map.
        let (it, _) = solve(Method::Relax(1.0), 3, &[1.0; 3], 200);
        assert_eq!(it, 200);
    }

    #[test]
    fn reused_columns_make_the_next_step_converge_at_once() {
        let n = 4;
        let (a, b) = linear(n);
        let s = vec![1.0; n];
        let iqn = Method::Iqn {
            omega0: 0.1,
            reuse: 8,
            filter: 1e-3,
        };
        let mut acc = Accelerator::new(iqn, n, 20);
        let mut evals = Vec::new();
        let mut hx = vec![0.0; n];
        for step in 0..4 {
            acc.begin_step();
            // The same linear map with another right-hand side each step.
            let bs: Vec<f64> = b.iter().map(|v| v * (1.0 + step as f64)).collect();
            let mut x = vec![0.0; n];
            for it in 1..=20 {
                apply(&a, &bs, &x, &s, &mut hx);
                let res = (0..n).map(|i| (hx[i] - x[i]).abs()).fold(0.0, f64::max);
                if res <= 1e-9 {
                    evals.push(it);
                    break;
                }
                acc.next(&mut x, &hx, &s);
            }
        }
        assert!(evals[0] <= n + 2, "{evals:?}");
        assert!(evals[1..].iter().all(|&e| e == 2), "{evals:?}");
        // A discarded attempt removes its own columns only.
        let before = acc.columns();
        acc.begin_step();
        acc.next(&mut vec![0.0; n], &hx, &s);
        acc.next(&mut vec![0.0; n], &hx, &s);
        assert_eq!(acc.columns(), before + 1);
        acc.discard_step();
        assert_eq!(acc.columns(), before);
    }

    #[test]
    fn the_first_iterate_takes_the_last_correction_scaled_as_the_predictor_error() {
        let mut acc = Accelerator::new(Method::Relax(1.0), 2, 10);
        let mut x = [1.0, 2.0];
        acc.predict(&mut x, 0.01, 2);
        assert_eq!(x, [1.0, 2.0], "no correction before a converged step");
        acc.end_step(&[1.5, 1.0], 0.01);
        let mut x = [3.0, 4.0];
        acc.predict(&mut x, 0.02, 2);
        // (0.5, -1) times (0.02 / 0.01)^3.
        assert_eq!(x, [7.0, -4.0]);
        // A discarded (rejected) step's correction goes, the one before it comes back.
        acc.begin_step();
        acc.predict(&mut [0.0, 0.0], 0.02, 2);
        acc.end_step(&[9.0, 9.0], 0.02);
        acc.discard_step();
        let mut x = [3.0, 4.0];
        acc.predict(&mut x, 0.02, 2);
        assert_eq!(x, [7.0, -4.0]);
        acc.clear();
        let mut x = [3.0, 4.0];
        acc.predict(&mut x, 0.02, 2);
        assert_eq!(x, [3.0, 4.0], "a restart forgets the correction");
    }

    #[test]
    fn aitken_converges_where_the_plain_iteration_diverges() {
        // A scalar map with slope −1.5: x = 1 − 1.5 x has the fixed point 0.4.
        let mut acc = Accelerator::new(Method::Aitken(0.5), 1, 10);
        acc.begin_step();
        let mut x = [0.0f64];
        let mut it = 0;
        loop {
            let hx = [1.0 - 1.5 * x[0]];
            if (hx[0] - x[0]).abs() < 1e-12 {
                break;
            }
            acc.next(&mut x, &hx, &[1.0]);
            it += 1;
            assert!(it < 10, "{x:?}");
        }
        assert!((x[0] - 0.4).abs() < 1e-12);
        // Aitken's ω is exact for a linear scalar map: 1/(1 + 1.5) after the first update.
        assert!(it <= 3, "{it}");
    }

    #[test]
    fn dependent_columns_are_filtered() {
        // A map that changes only one direction: all columns are parallel; the QR keeps one.
        let n = 3;
        let mut acc = Accelerator::new(
            Method::Iqn {
                omega0: 0.5,
                reuse: 0,
                filter: 1e-3,
            },
            n,
            10,
        );
        acc.begin_step();
        let mut x = vec![0.0; n];
        let s = [1.0, 1e-3, 1e5];
        for _ in 0..4 {
            let hx = [2.0 - x[0], x[1], x[2]];
            acc.next(&mut x, &hx, &s);
        }
        assert!((x[0] - 1.0).abs() < 1e-12, "{x:?}");
        assert_eq!(acc.factor(&s, 0, 1e-3), 1);
    }
}
