//! Multi-secant correction of an approximate inverse Jacobian (the generalised Broyden update of
//! Eyert 1996; IQN-IMVJ of Bogaers et al. 2014 with the prior from the slaves' sensitivities).
//!
//! Given a prior B₀ ≈ (I − G)⁻¹ and the last m corrections δ_j with the residual changes they
//! caused Δr_j (columns of W and V), the corrected inverse
//!
//! ```text
//! B = B₀ + (W − B₀ V) (Vᵀ V)⁻¹ Vᵀ
//! ```
//!
//! maps every Δr_j to its δ_j exactly (the secant conditions) and acts as B₀ on the residuals
//! orthogonal to them. On a linear step map whose prior is off (sensitivities to a constant
//! shift where the unknowns move the end of an interpolated input) a few pairs give the exact
//! Newton correction. The pairs are kept over the steps while the prior stays, newest first;
//! everything is in the space scaled by each unknown's weight (so that a connection in m and one
//! in m/s count alike), and Vᵀ V is solved by modified Gram–Schmidt QR, dropping a column whose
//! new part is below [`FILTER`] of its norm (older columns go first). Nothing allocates after
//! [`Secant::new`].

/// A column whose part orthogonal to the newer ones is below this fraction of its norm is left
/// out of the least-squares fit (nearly dependent secant pairs).
const FILTER: f64 = 1e-3;

#[derive(Clone, Debug)]
pub(super) struct Secant {
    n: usize,
    /// Pairs kept at most (the number of unknowns: a linear map is then determined).
    cap: usize,
    /// Residual changes Δr_j and corrections δ_j, unscaled, column j at j·n, newest first.
    v: Vec<f64>,
    w: Vec<f64>,
    m: usize,
    /// Scratch: the scaled, filtered columns (Q of the QR), their R (upper, cap × cap,
    /// column-major), which columns were kept, the coefficients, a column.
    q: Vec<f64>,
    rr: Vec<f64>,
    kept: Vec<usize>,
    alpha: Vec<f64>,
    col: Vec<f64>,
}

impl Secant {
    pub fn new(n: usize) -> Self {
        let cap = n;
        Secant {
            n,
            cap,
            v: vec![0.0; n * cap],
            w: vec![0.0; n * cap],
            m: 0,
            q: vec![0.0; n * cap],
            rr: vec![0.0; cap * cap],
            kept: vec![0; cap],
            alpha: vec![0.0; cap],
            col: vec![0.0; n],
        }
    }

    /// True when no pair is kept (the prior acts alone).
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// Forgets every pair but the newest `keep` (a new prior).
    pub fn keep_newest(&mut self, keep: usize) {
        self.m = self.m.min(keep);
    }

    /// Adds the pair (Δr, δ) as the newest (the oldest leaves when full). A pair with a zero or
    /// non-finite Δr is not kept.
    pub fn push(&mut self, dr: &[f64], d: &[f64]) {
        let n = self.n;
        let ok = dr.iter().chain(d).all(|x| x.is_finite()) && dr.iter().any(|&x| x != 0.0);
        if !ok || self.cap == 0 {
            return;
        }
        let keep = self.m.min(self.cap - 1);
        self.v.copy_within(0..keep * n, n);
        self.w.copy_within(0..keep * n, n);
        self.v[..n].copy_from_slice(dr);
        self.w[..n].copy_from_slice(d);
        self.m = keep + 1;
    }

    /// The correction δ = B r (see the module docs) into `delta`, for the prior `inv` (n × n,
    /// row-major) and the weights `wt` of the unknowns.
    pub fn correct(&mut self, inv: &[f64], wt: &[f64], r: &[f64], delta: &mut [f64]) {
        let n = self.n;
        mat_vec(inv, r, delta, n);
        let k = self.factor(wt);
        if k == 0 {
            return;
        }
        // α = R⁻¹ Qᵀ r̂ (r̂ = r / w).
        for (i, a) in self.alpha[..k].iter_mut().enumerate() {
            let qi = &self.q[i * n..(i + 1) * n];
            *a = (0..n).map(|l| qi[l] * r[l] / wt[l]).sum();
        }
        for i in (0..k).rev() {
            let s: f64 = (i + 1..k)
                .map(|j| self.rr[j * self.cap + i] * self.alpha[j])
                .sum();
            self.alpha[i] = (self.alpha[i] - s) / self.rr[i * self.cap + i];
        }
        // δ += Σ α_i (W_i − B₀ V_i) (in the scaled space the weights cancel).
        for i in 0..k {
            let j = self.kept[i];
            mat_vec(inv, &self.v[j * n..(j + 1) * n], &mut self.col, n);
            for l in 0..n {
                delta[l] += self.alpha[i] * (self.w[j * n + l] - self.col[l]);
            }
        }
    }

    /// QR of the scaled V by modified Gram–Schmidt, newest column first, dropping nearly
    /// dependent ones; returns the number kept.
    fn factor(&mut self, wt: &[f64]) -> usize {
        let (n, cap) = (self.n, self.cap);
        let mut k = 0;
        for j in 0..self.m {
            let qk = k * n;
            for l in 0..n {
                self.q[qk + l] = self.v[j * n + l] / wt[l];
            }
            let norm0 = norm(&self.q[qk..qk + n]);
            for i in 0..k {
                let dot: f64 = (0..n).map(|l| self.q[i * n + l] * self.q[qk + l]).sum();
                self.rr[k * cap + i] = dot;
                for l in 0..n {
                    self.q[qk + l] -= dot * self.q[i * n + l];
                }
            }
            let nk = norm(&self.q[qk..qk + n]);
            if !(nk > FILTER * norm0 && nk.is_finite()) {
                continue;
            }
            for l in 0..n {
                self.q[qk + l] /= nk;
            }
            self.rr[k * cap + k] = nk;
            self.kept[k] = j;
            k += 1;
        }
        k
    }
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// y = A x for the n × n row-major A.
fn mat_vec(a: &[f64], x: &[f64], y: &mut [f64], n: usize) {
    for (i, yi) in y.iter_mut().enumerate() {
        *yi = (0..n).map(|j| a[i * n + j] * x[j]).sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_secant_pairs_make_the_correction_exact_on_a_linear_map() {
        // A = I − G of a 3 × 3 linear map, the prior the identity (G taken as 0).
        let a = [1.5, 0.2, 0.0, -0.3, 0.8, 0.1, 0.0, 0.4, 1.2];
        let prior = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let wt = [1.0, 10.0, 0.1];
        let mut s = Secant::new(3);
        let mut dr = [0.0; 3];
        for d in [[1.0, 0.0, 0.5], [0.0, 2.0, 0.0], [0.3, 0.0, -1.0]] {
            mat_vec(&a, &d, &mut dr, 3);
            s.push(&dr, &d);
        }
        // For any residual r, B r solves A δ = r.
        let r = [0.7, -1.1, 0.2];
        let mut delta = [0.0; 3];
        s.correct(&prior, &wt, &r, &mut delta);
        let mut ad = [0.0; 3];
        mat_vec(&a, &delta, &mut ad, 3);
        for i in 0..3 {
            assert!((ad[i] - r[i]).abs() < 1e-12, "{ad:?} vs {r:?}");
        }
        // A parallel pair is filtered; with none left the prior acts alone.
        s.push(&dr, &[0.3, 0.0, -1.0]);
        s.keep_newest(0);
        s.correct(&prior, &wt, &r, &mut delta);
        assert_eq!(delta, r);
    }
}
