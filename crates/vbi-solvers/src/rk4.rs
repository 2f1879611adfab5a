//! Classic fourth-order Runge–Kutta with a fixed step.

use super::{segments, Grid, OdeProblem, Segment};
use vbi_core::{Error, Result};

/// Reusable RK4 work space.
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4 {
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k1: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            tmp: vec![0.0; dim],
        }
    }

    /// One step of length `h` from `t` (stage times clamped inside `seg`).
    pub(crate) fn step<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        seg: &Segment,
        t: f64,
        h: f64,
        y: &mut [f64],
    ) {
        let n = y.len();
        p.rhs(seg.clamp(t), y, &mut self.k1);
        for i in 0..n {
            self.tmp[i] = y[i] + 0.5 * h * self.k1[i];
        }
        p.rhs(seg.clamp(t + 0.5 * h), &self.tmp, &mut self.k2);
        for i in 0..n {
            self.tmp[i] = y[i] + 0.5 * h * self.k2[i];
        }
        p.rhs(seg.clamp(t + 0.5 * h), &self.tmp, &mut self.k3);
        for i in 0..n {
            self.tmp[i] = y[i] + h * self.k3[i];
        }
        p.rhs(seg.clamp(t + h), &self.tmp, &mut self.k4);
        for i in 0..n {
            y[i] += h / 6.0 * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
        }
    }
}

/// Integrates from `y0` at `grid.t0` with `substeps` RK4 steps per output interval, calling
/// `observe(t, y)` at every grid point (including t0). Breakpoints inside an interval split it.
pub fn integrate<P: OdeProblem + ?Sized>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    substeps: usize,
    mut observe: impl FnMut(f64, &[f64]),
) -> Result<Vec<f64>> {
    if y0.len() != p.dim() {
        return Err(Error::Solver(format!(
            "initial state has {} components, problem has {}",
            y0.len(),
            p.dim()
        )));
    }
    let substeps = substeps.max(1);
    let breaks = p.breakpoints();
    let mut rk = Rk4::new(p.dim());
    let mut y = y0.to_vec();
    observe(grid.t0, &y);
    let h_nominal = grid.dt / substeps as f64;
    for i in 0..grid.n {
        let (ta, tb) = (grid.t(i), grid.t(i + 1));
        for seg in segments(ta, tb, &breaks) {
            let len = seg.b - seg.a;
            let m = ((len / h_nominal) - 1e-9).ceil().max(1.0) as usize;
            let h = len / m as f64;
            for j in 0..m {
                rk.step(p, &seg, seg.a + j as f64 * h, h, &mut y);
            }
        }
        if y.iter().any(|v| !v.is_finite()) {
            return Err(Error::Solver(format!(
                "RK4 solution became non-finite at t = {tb}"
            )));
        }
        observe(tb, &y);
    }
    Ok(y)
}
