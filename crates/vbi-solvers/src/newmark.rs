//! Newmark-β direct integration of M(t) ü + C(t) u̇ + K(t) u = P(t) (seed eqs. 22–26).
//!
//! Matrices are evaluated at t_{n+1} every step, so time-varying, non-symmetric systems (the
//! coupled vehicle–bridge system, seed eq. 16) are handled; the problem solves the effective system.

use nalgebra::{DMatrix, DVector};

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
    mut observe: impl FnMut(f64, &[f64], &[f64], &[f64]),
) -> Result<Newmark> {
    let breaks = p.breakpoints();
    let first = segments(grid.t0, grid.t(1), &breaks)[0];
    let mut s = Newmark::start(p, params, first.clamp(grid.t0), u0, v0)?;
    observe(grid.t0, &s.u, &s.v, &s.a);
    let h_nominal = grid.dt / substeps.max(1) as f64;
    for i in 0..grid.n {
        for seg in segments(grid.t(i), grid.t(i + 1), &breaks) {
            let len = seg.b - seg.a;
            let m = ((len / h_nominal) - 1e-9).ceil().max(1.0) as usize;
            let h = len / m as f64;
            if seg.a_is_break && seg.a > grid.t0 {
                s.equilibrium_acceleration(p, seg.clamp(seg.a))?;
            }
            for j in 0..m {
                let tn = if j + 1 == m {
                    seg.b
                } else {
                    seg.a + (j + 1) as f64 * h
                };
                s.step(p, seg.clamp(tn), h)?;
            }
        }
        observe(grid.t(i + 1), &s.u, &s.v, &s.a);
    }
    Ok(s)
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
}

/// M, C, K and P assembled at one time.
type Assembled = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DVector<f64>);

/// Adapter: dense assembly + LU solve of the effective matrix each step.
pub struct Dense<P: DenseSecondOrder> {
    pub problem: P,
    cache_t: std::cell::Cell<f64>,
    m: std::cell::RefCell<Assembled>,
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
        }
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
        let r = mat * DVector::from_column_slice(x);
        out.copy_from_slice(r.as_slice());
    }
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
        let eff = &g.0 * a + &g.1 * b + &g.2 * c;
        let sol = eff
            .lu()
            .solve(&DVector::from_column_slice(rhs))
            .ok_or_else(|| Error::Solver(format!("singular effective matrix at t = {t}")))?;
        x.copy_from_slice(sol.as_slice());
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.problem.breakpoints()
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
