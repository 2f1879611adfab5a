//! Newmark-β direct integration of M(t) ü + C(t) u̇ + K(t) u = P(t) (seed eqs. 22–26).
//!
//! Matrices are evaluated at t_{n+1} every step, so time-varying, non-symmetric systems (the
//! coupled vehicle–bridge system, seed eq. 16) are handled; the problem solves the effective system.

use nalgebra::{DMatrix, DVector};

use super::events::{locate, Event, Tracker};
use super::{segments, Grid, SecondOrderProblem};
use vbi_core::{Error, Result};

/// Newmark parameters. Default: average acceleration (β = 1/4, γ = 1/2), unconditionally stable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub beta: f64,
    pub gamma: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            beta: 0.25,
            gamma: 0.5,
        }
    }
}

impl Params {
    pub fn validate(&self) -> Result<()> {
        if !(self.beta.is_finite() && self.beta > 0.0 && self.beta <= 0.5) {
            return Err(Error::param(
                "beta",
                format!("must be in (0, 0.5], got {}", self.beta),
            ));
        }
        if !(self.gamma.is_finite() && self.gamma >= 0.0 && self.gamma <= 1.0) {
            return Err(Error::param(
                "gamma",
                format!("must be in [0, 1], got {}", self.gamma),
            ));
        }
        Ok(())
    }
}

/// Newmark state and work vectors.
pub struct Newmark {
    pub params: Params,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    rhs: Vec<f64>,
    un: Vec<f64>,
}

impl Newmark {
    /// Starts from (u0, v0) at t0; the initial acceleration solves M a = P − C v − K u.
    pub fn start<P: SecondOrderProblem + ?Sized>(
        p: &mut P,
        params: Params,
        t0: f64,
        u0: &[f64],
        v0: &[f64],
    ) -> Result<Self> {
        params.validate()?;
        let n = p.dim();
        if u0.len() != n || v0.len() != n {
            return Err(Error::Solver(format!(
                "initial state size does not match the problem's {n} DOFs"
            )));
        }
        let z = || vec![0.0; n];
        let mut s = Newmark {
            params,
            u: u0.to_vec(),
            v: v0.to_vec(),
            a: z(),
            t1: z(),
            t2: z(),
            rhs: z(),
            un: z(),
        };
        s.equilibrium_acceleration(p, t0)?;
        Ok(s)
    }

    /// Re-solves the acceleration from equilibrium at `t` (used after a coefficient jump).
    pub fn equilibrium_acceleration<P: SecondOrderProblem + ?Sized>(
        &mut self,
        p: &mut P,
        t: f64,
    ) -> Result<()> {
        let n = self.u.len();
        p.load(t, &mut self.rhs);
        p.damping_mul(t, &self.v, &mut self.t1);
        p.stiffness_mul(t, &self.u, &mut self.t2);
        for i in 0..n {
            self.rhs[i] -= self.t1[i] + self.t2[i];
        }
        p.solve_combination(t, 1.0, 0.0, 0.0, &self.rhs, &mut self.a)
    }

    /// One step of length `h` to time `t_next`.
    ///
    /// Written for the new acceleration (predictor u* = u + h v + h²(½ − β) a, v* = v + h(1 − γ) a;
    /// (M + γh C + βh² K) a' = P − C v* − K u*; u' = u* + βh² a', v' = v* + γh a'), which is
    /// algebraically the textbook displacement form but well conditioned as h → 0: the displacement
    /// form recovers a' from 1/(βh²)·(u' − u), so its round-off grows like ε|u|/h² and, at
    /// h = 1e-7 s, moved the seed's peak by 5e-5 of itself.
    pub fn step<P: SecondOrderProblem + ?Sized>(
        &mut self,
        p: &mut P,
        t_next: f64,
        h: f64,
    ) -> Result<()> {
        let Params { beta, gamma } = self.params;
        let n = self.u.len();
        let (bh2, gh) = (beta * h * h, gamma * h);
        // Predictors: un holds u*, t1 holds v*.
        for i in 0..n {
            self.un[i] = self.u[i] + h * self.v[i] + h * h * (0.5 - beta) * self.a[i];
            self.t1[i] = self.v[i] + h * (1.0 - gamma) * self.a[i];
        }
        p.load(t_next, &mut self.rhs);
        p.damping_mul(t_next, &self.t1, &mut self.t2);
        for i in 0..n {
            self.rhs[i] -= self.t2[i];
        }
        p.stiffness_mul(t_next, &self.un, &mut self.t2);
        for i in 0..n {
            self.rhs[i] -= self.t2[i];
        }
        p.solve_combination(t_next, 1.0, gh, bh2, &self.rhs, &mut self.a)?;
        for i in 0..n {
            self.u[i] = self.un[i] + bh2 * self.a[i];
            self.v[i] = self.t1[i] + gh * self.a[i];
        }
        if self.u.iter().chain(&self.v).any(|x| !x.is_finite()) {
            return Err(Error::Solver(format!(
                "Newmark solution became non-finite at t = {t_next}"
            )));
        }
        Ok(())
    }
}

/// Integrates over `grid` with `substeps` Newmark steps per output interval, calling
/// `observe(t, u, v, a)` at every grid point. Steps land on the problem's breakpoints, where the
/// acceleration is re-solved from equilibrium on the far side of the jump.
pub fn integrate<P: SecondOrderProblem + ?Sized>(
    p: &mut P,
    params: Params,
    u0: &[f64],
    v0: &[f64],
    grid: &Grid,
    substeps: usize,
    observe: impl FnMut(f64, &[f64], &[f64], &[f64]),
) -> Result<Newmark> {
    integrate_events(p, params, u0, v0, grid, substeps, observe, |_| ())
}

/// [`integrate`], ending a step on every sign change of the problem's event functions
/// ([`crate::events`]); at each event the problem switches its coefficients
/// ([`SecondOrderProblem::handle_event`]), the acceleration is re-solved from equilibrium and
/// `on_event` is called.
#[allow(clippy::too_many_arguments)]
pub fn integrate_events<P: SecondOrderProblem + ?Sized>(
    p: &mut P,
    params: Params,
    u0: &[f64],
    v0: &[f64],
    grid: &Grid,
    substeps: usize,
    mut observe: impl FnMut(f64, &[f64], &[f64], &[f64]),
    mut on_event: impl FnMut(&Event),
) -> Result<Newmark> {
    let mut breaks = p.breakpoints();
    breaks.retain(|b| b.is_finite());
    breaks.sort_by(f64::total_cmp);
    // The breakpoints near [t0, t1] (a train has hundreds: each interval looks at its own).
    let near = |t0: f64, t1: f64| {
        let tol = 4e-9 * (1.0 + t0.abs().max(t1.abs()));
        let lo = breaks.partition_point(|&b| b < t0 - tol);
        let hi = breaks.partition_point(|&b| b <= t1 + tol);
        &breaks[lo..hi.max(lo)]
    };
    let first = segments(grid.t0, grid.t(1), near(grid.t0, grid.t(1)))[0];
    let mut s = Newmark::start(p, params, first.clamp(grid.t0), u0, v0)?;
    let mut g0 = vec![0.0; p.n_events()];
    p.events(grid.t0, &s.u, &s.v, &mut g0);
    let mut tracker = Tracker::new(g0, s.u.len());
    observe(grid.t0, &s.u, &s.v, &s.a);
    let h_nominal = grid.dt / substeps.max(1) as f64;
    for i in 0..grid.n {
        let segs = segments(grid.t(i), grid.t(i + 1), near(grid.t(i), grid.t(i + 1)));
        let whole = segs.len() == 1;
        for seg in segs {
            let len = seg.b - seg.a;
            let m = ((len / h_nominal) - 1e-9).ceil().max(1.0) as usize;
            // Every whole interval takes bit-identical steps (grid.dt/m, not len/m that differs
            // from interval to interval in the last bits), so a problem that caches its
            // factorization by step length finds it again.
            let h = if whole { grid.dt } else { len } / m as f64;
            if seg.a_is_break && seg.a > grid.t0 {
                s.equilibrium_acceleration(p, seg.clamp(seg.a))?;
            }
            for j in 0..m {
                let tn = if j + 1 == m {
                    seg.b
                } else {
                    seg.a + (j + 1) as f64 * h
                };
                if tracker.is_empty() {
                    s.step(p, seg.clamp(tn), h)?;
                } else {
                    let clamp = |t: f64| seg.clamp(t);
                    s.step_events(p, (tn - h, tn), &clamp, &mut tracker, &mut on_event)?;
                }
            }
        }
        observe(grid.t(i + 1), &s.u, &s.v, &s.a);
    }
    Ok(s)
}

impl Newmark {
    /// One step from `t0` to `t1` that ends a piece on every event inside it (bisection on trial
    /// steps from the piece's start), switches the problem there, re-solves the acceleration and
    /// goes on with the rest of the step. `clamp` keeps evaluation times inside the segment.
    fn step_events<P: SecondOrderProblem + ?Sized>(
        &mut self,
        p: &mut P,
        (t0, t1): (f64, f64),
        clamp: &dyn Fn(f64) -> f64,
        tr: &mut Tracker,
        on_event: &mut dyn FnMut(&Event),
    ) -> Result<()> {
        let mut t = t0;
        // Bounded: every pass records at least one event, and the tracker caps their number.
        loop {
            let left = t1 - t;
            tr.start.copy_from_slice(&self.u);
            tr.start2.copy_from_slice(&self.v);
            tr.start3.copy_from_slice(&self.a);
            self.step(p, clamp(t1), left)?;
            p.events(clamp(t1), &self.u, &self.v, &mut tr.g);
            if !tr.flipped() {
                return Ok(());
            }
            let s = locate(left, |s| {
                self.restore(tr);
                self.step(p, clamp(t + s), s)?;
                p.events(clamp(t + s), &self.u, &self.v, &mut tr.g);
                Ok(tr.flipped())
            })?;
            self.restore(tr);
            self.step(p, clamp(t + s), s)?;
            p.events(clamp(t + s), &self.u, &self.v, &mut tr.g);
            for e in tr.commit(t + s, on_event)? {
                p.handle_event(&e);
            }
            self.equilibrium_acceleration(p, clamp(t + s))?;
            if s >= left {
                return Ok(());
            }
            t += s;
        }
    }

    fn restore(&mut self, tr: &Tracker) {
        self.u.copy_from_slice(&tr.start);
        self.v.copy_from_slice(&tr.start2);
        self.a.copy_from_slice(&tr.start3);
    }
}

/// A second-order problem that assembles dense matrices; wrap it in [`Dense`] to integrate it.
pub trait DenseSecondOrder {
    fn dim(&self) -> usize;
    /// Fills M(t), C(t), K(t) and P(t) (all zeroed beforehand).
    fn assemble(
        &self,
        t: f64,
        m: &mut DMatrix<f64>,
        c: &mut DMatrix<f64>,
        k: &mut DMatrix<f64>,
        p: &mut DVector<f64>,
    );
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Event functions, as [`SecondOrderProblem::n_events`].
    fn n_events(&self) -> usize {
        0
    }
    /// As [`SecondOrderProblem::events`].
    fn events(&self, _t: f64, _u: &[f64], _v: &[f64], _g: &mut [f64]) {}
    /// As [`SecondOrderProblem::handle_event`]: the assembled matrices change from here on.
    fn handle_event(&mut self, _e: &Event) {}
}

/// M, C, K and P assembled at one time.
type Assembled = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DVector<f64>);

/// Up to this many DOFs, [`Dense`] factors the effective matrix at every step (n³/3 is cheap).
pub const DIRECT_MAX_DIM: usize = 48;

/// GMRES iterations [`Dense`] tries with a frozen factorization before it factors anew.
const GMRES_MAX_ITER: usize = 16;

/// Relative residual at which GMRES stops (the direct solve reaches ~1e-16).
const GMRES_TOL: f64 = 1e-14;

/// Frozen factorizations [`Dense`] keeps (one per step length: the regular one and those of the
/// shorter steps that land on breakpoints).
const FROZEN_MAX: usize = 3;

/// An LU factorization of a M + b C + c K at an earlier time, keyed by (a, b, c).
struct Frozen {
    key: [u64; 3],
    lu: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

/// Adapter: dense assembly and a solve of the effective matrix S(t) = a M + b C + c K each step.
///
/// Up to [`DIRECT_MAX_DIM`] DOFs S(t) is LU-factored every step. Above, the LU of S at an earlier
/// time with the same (a, b, c) preconditions GMRES on S(t): where the time dependence of the
/// matrices has low rank r (a moving contact on a modal bridge: r ≤ 4 whatever the number of
/// modes) GMRES converges in r + 1 iterations, so a step costs O(n²) instead of O(n³) (1000 modes:
/// ~10 ms per step instead of ~300 ms). When it has not converged to a relative residual of 1e-14
/// within 16 iterations, S(t) is factored anew and becomes the preconditioner.
pub struct Dense<P: DenseSecondOrder> {
    pub problem: P,
    cache_t: std::cell::Cell<f64>,
    m: std::cell::RefCell<Assembled>,
    frozen: Vec<Frozen>,
    /// The effective matrix of the current step.
    eff: DMatrix<f64>,
    factorizations: usize,
}

impl<P: DenseSecondOrder> Dense<P> {
    pub fn new(problem: P) -> Self {
        let n = problem.dim();
        Dense {
            problem,
            cache_t: std::cell::Cell::new(f64::NAN),
            m: std::cell::RefCell::new((
                DMatrix::zeros(n, n),
                DMatrix::zeros(n, n),
                DMatrix::zeros(n, n),
                DVector::zeros(n),
            )),
            frozen: Vec::new(),
            eff: DMatrix::zeros(n, n),
            factorizations: 0,
        }
    }
    /// LU factorizations of the effective matrix so far (one per solve up to
    /// [`DIRECT_MAX_DIM`] DOFs; above, one per step length plus one per GMRES that did not converge).
    pub fn factorizations(&self) -> usize {
        self.factorizations
    }
    fn ensure(&self, t: f64) {
        if self.cache_t.get().to_bits() != t.to_bits() {
            let mut g = self.m.borrow_mut();
            let (m, c, k, p) = &mut *g;
            m.fill(0.0);
            c.fill(0.0);
            k.fill(0.0);
            p.fill(0.0);
            self.problem.assemble(t, m, c, k, p);
            self.cache_t.set(t);
        }
    }
    fn mul(&self, t: f64, which: usize, x: &[f64], out: &mut [f64]) {
        self.ensure(t);
        let g = self.m.borrow();
        let mat = match which {
            0 => &g.0,
            1 => &g.1,
            _ => &g.2,
        };
        let n = x.len();
        let mut o = nalgebra::DVectorViewMut::from_slice(out, n);
        o.gemv(1.0, mat, &nalgebra::DVectorView::from_slice(x, n), 0.0);
    }
}

/// Solves S x = b by GMRES right-preconditioned with `lu` (x from 0, modified Gram–Schmidt,
/// Givens rotations); Some(x) when the true residual is at most `GMRES_TOL` of |b|.
fn gmres(
    s: &DMatrix<f64>,
    lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    b: &DVector<f64>,
) -> Option<DVector<f64>> {
    let beta = b.norm();
    if beta == 0.0 {
        return Some(DVector::zeros(b.len()));
    }
    let m = GMRES_MAX_ITER;
    let mut v = vec![b / beta];
    let mut z: Vec<DVector<f64>> = Vec::with_capacity(m);
    let mut h = DMatrix::<f64>::zeros(m + 1, m);
    let (mut cs, mut sn) = (vec![0.0; m], vec![0.0; m]);
    let mut g = DVector::<f64>::zeros(m + 1);
    g[0] = beta;
    let mut k = 0;
    while k < m {
        let zk = lu.solve(&v[k])?;
        let mut w = s * &zk;
        z.push(zk);
        for i in 0..=k {
            h[(i, k)] = w.dot(&v[i]);
            w.axpy(-h[(i, k)], &v[i], 1.0);
        }
        h[(k + 1, k)] = w.norm();
        for i in 0..k {
            let t = cs[i] * h[(i, k)] + sn[i] * h[(i + 1, k)];
            h[(i + 1, k)] = -sn[i] * h[(i, k)] + cs[i] * h[(i + 1, k)];
            h[(i, k)] = t;
        }
        let r = h[(k, k)].hypot(h[(k + 1, k)]);
        if !(r.is_finite() && r > 0.0) {
            return None;
        }
        (cs[k], sn[k]) = (h[(k, k)] / r, h[(k + 1, k)] / r);
        h[(k, k)] = r;
        h[(k + 1, k)] = 0.0;
        g[k + 1] = -sn[k] * g[k];
        g[k] *= cs[k];
        let hn = w.norm();
        v.push(w / if hn > 0.0 { hn } else { 1.0 });
        k += 1;
        if g[k].abs() <= GMRES_TOL * beta {
            break;
        }
    }
    // Back substitution of the k × k triangle, then x = Σ y_i z_i.
    let mut y = vec![0.0; k];
    for i in (0..k).rev() {
        let sum: f64 = (i + 1..k).map(|j| h[(i, j)] * y[j]).sum();
        y[i] = (g[i] - sum) / h[(i, i)];
    }
    let mut x = DVector::<f64>::zeros(b.len());
    for (yi, zi) in y.iter().zip(&z) {
        x.axpy(*yi, zi, 1.0);
    }
    let res = (b - s * &x).norm();
    (res <= 10.0 * GMRES_TOL * beta).then_some(x)
}

impl<P: DenseSecondOrder> SecondOrderProblem for Dense<P> {
    fn dim(&self) -> usize {
        self.problem.dim()
    }
    fn mass_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.mul(t, 0, x, out)
    }
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.mul(t, 1, x, out)
    }
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.mul(t, 2, x, out)
    }
    fn load(&self, t: f64, out: &mut [f64]) {
        self.ensure(t);
        out.copy_from_slice(self.m.borrow().3.as_slice());
    }
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()> {
        self.ensure(t);
        let g = self.m.borrow();
        let eff = &mut self.eff;
        for (((e, m), d), k) in eff
            .iter_mut()
            .zip(g.0.iter())
            .zip(g.1.iter())
            .zip(g.2.iter())
        {
            *e = a * m + b * d + c * k;
        }
        let eff = &self.eff;
        let rhs = DVector::from_column_slice(rhs);
        let key = [a.to_bits(), b.to_bits(), c.to_bits()];
        let frozen = eff.nrows() > DIRECT_MAX_DIM;
        let slot = self.frozen.iter().position(|f| f.key == key);
        if let Some(i) = slot.filter(|_| frozen) {
            if let Some(sol) = gmres(eff, &self.frozen[i].lu, &rhs) {
                x.copy_from_slice(sol.as_slice());
                return Ok(());
            }
        }
        let singular = || Error::Solver(format!("singular effective matrix at t = {t}"));
        let lu = eff.clone().lu();
        self.factorizations += 1;
        let sol = lu.solve(&rhs).ok_or_else(singular)?;
        x.copy_from_slice(sol.as_slice());
        if frozen {
            match slot {
                Some(i) => self.frozen[i].lu = lu,
                None => {
                    if self.frozen.len() >= FROZEN_MAX {
                        self.frozen.remove(0);
                    }
                    self.frozen.push(Frozen { key, lu });
                }
            }
        }
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.problem.breakpoints()
    }
    fn n_events(&self) -> usize {
        self.problem.n_events()
    }
    fn events(&self, t: f64, u: &[f64], v: &[f64], g: &mut [f64]) {
        self.problem.events(t, u, v, g)
    }
    /// Forwards the event and drops the matrices assembled for the old side.
    fn handle_event(&mut self, e: &Event) {
        self.problem.handle_event(e);
        self.cache_t.set(f64::NAN);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ü + ω² u = 0 with unit mass, no damping.
    struct Sdof(f64);

    impl SecondOrderProblem for Sdof {
        fn dim(&self) -> usize {
            1
        }
        fn mass_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = x[0];
        }
        fn damping_mul(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
            out[0] = 0.0;
        }
        fn stiffness_mul(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = self.0 * self.0 * x[0];
        }
        fn load(&self, _t: f64, out: &mut [f64]) {
            out[0] = 0.0;
        }
        fn solve_combination(
            &mut self,
            _t: f64,
            a: f64,
            b: f64,
            c: f64,
            rhs: &[f64],
            x: &mut [f64],
        ) -> Result<()> {
            let _ = b;
            x[0] = rhs[0] / (a + c * self.0 * self.0);
            Ok(())
        }
    }

    /// `n` oscillators (ω_i = 1 + i) coupled through a rank-one term that moves with time:
    /// K(t) = diag(ω²) + 50 s(t) s(t)ᵀ, C = 0.01 K(0) + diag(0.1), s_i(t) = sin((i + 1)(1 + t)).
    struct Moving(usize);

    impl Moving {
        fn shape(&self, t: f64) -> Vec<f64> {
            (0..self.0)
                .map(|i| ((i + 1) as f64 * (1.0 + t)).sin())
                .collect()
        }
    }

    impl DenseSecondOrder for Moving {
        fn dim(&self) -> usize {
            self.0
        }
        fn assemble(
            &self,
            t: f64,
            m: &mut DMatrix<f64>,
            c: &mut DMatrix<f64>,
            k: &mut DMatrix<f64>,
            p: &mut DVector<f64>,
        ) {
            let s = self.shape(t);
            for i in 0..self.0 {
                let w2 = ((i + 1) as f64).powi(2);
                m[(i, i)] = 1.0;
                c[(i, i)] = 0.1 + 0.01 * w2;
                for j in 0..self.0 {
                    k[(i, j)] = 50.0 * s[i] * s[j];
                }
                k[(i, i)] += w2;
                p[i] = s[i];
            }
        }
    }

    /// The same problem, factoring the effective matrix at every step.
    struct Direct(Dense<Moving>);

    impl SecondOrderProblem for Direct {
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn mass_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
            self.0.mass_mul(t, x, out)
        }
        fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
            self.0.damping_mul(t, x, out)
        }
        fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]) {
            self.0.stiffness_mul(t, x, out)
        }
        fn load(&self, t: f64, out: &mut [f64]) {
            self.0.load(t, out)
        }
        fn solve_combination(
            &mut self,
            t: f64,
            a: f64,
            b: f64,
            c: f64,
            rhs: &[f64],
            x: &mut [f64],
        ) -> Result<()> {
            self.0.ensure(t);
            let g = self.0.m.borrow();
            let eff = &g.0 * a + &g.1 * b + &g.2 * c;
            let sol = eff.lu().solve(&DVector::from_column_slice(rhs)).unwrap();
            x.copy_from_slice(sol.as_slice());
            Ok(())
        }
    }

    #[test]
    fn frozen_factorization_and_gmres_give_the_direct_solution() {
        let n = DIRECT_MAX_DIM + 12;
        let grid = Grid::new(0.0, 2.0, 0.01).unwrap();
        let run = |p: &mut dyn SecondOrderProblem| {
            let mut out = Vec::new();
            integrate(
                p,
                Params::default(),
                &vec![0.0; n],
                &vec![0.0; n],
                &grid,
                1,
                |_, u, _, _| out.extend_from_slice(u),
            )
            .unwrap();
            out
        };
        let mut dense = Dense::new(Moving(n));
        let fast = run(&mut dense);
        let slow = run(&mut Direct(Dense::new(Moving(n))));
        let scale = slow.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let err = fast
            .iter()
            .zip(&slow)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        // Measured: 4e-17 of a 4.4e-2 response, with 2 factorizations in 200 steps (M for the
        // start, M + γh C + βh² K once; GMRES in 2–3 iterations for every other step).
        assert!(
            scale > 1e-3 && err < 1e-12 * scale,
            "error {err:e} of {scale:e}"
        );
        assert!(
            dense.factorizations() <= 3,
            "{} factorizations",
            dense.factorizations()
        );
    }

    #[test]
    fn tiny_steps_do_not_accumulate_round_off() {
        // The seed's first mode (ω ≈ 26 rad/s, amplitude 6.6 mm) over 0.1 s in steps of 1e-7 s.
        // Average acceleration's own error here is (ωh)²/12 of the phase, ~1e-13: whatever the
        // solution misses beyond that is round-off. Measured: the displacement form (a' from
        // (u' − u)/(βh²)) 6.4e-8 of the amplitude, the acceleration form 1.0e-12.
        let (w, u0) = (26.0, 6.6e-3);
        let grid = Grid::new(0.0, 0.1, 1e-3).unwrap();
        let mut worst: f64 = 0.0;
        integrate(
            &mut Sdof(w),
            Params::default(),
            &[u0],
            &[0.0],
            &grid,
            10_000,
            |t, u, _, _| worst = worst.max((u[0] - u0 * (w * t).cos()).abs() / u0),
        )
        .unwrap();
        assert!(worst < 1e-8, "relative error {worst:e}");
    }
}
