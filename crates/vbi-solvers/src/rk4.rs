//! Classic fourth-order Runge–Kutta with a fixed step.

use super::events::{locate, Event, Tracker};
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

/// RK4's stability interval: |hλ| ≤ 2.785 on the negative real axis, 2√2 on the imaginary axis.
pub const STABILITY_BOUND: f64 = 2.7;

/// Margin on the estimated spectral radius (power iteration approaches it from below).
const RADIUS_MARGIN: f64 = 1.1;

/// The largest stable RK4 step for the spectral radius `rho` of the Jacobian:
/// [`STABILITY_BOUND`] / (1.1 ρ), ∞ for ρ = 0.
pub fn stable_step(rho: f64) -> f64 {
    if rho > 0.0 {
        STABILITY_BOUND / (RADIUS_MARGIN * rho)
    } else {
        f64::INFINITY
    }
}

/// Refuses a step `grid.dt / substeps` above [`stable_step`] of `p` over the grid (spectral
/// radius estimated from `y0`); the error says how many substeps the grid needs.
pub fn check_stable<P: OdeProblem + ?Sized>(
    p: &P,
    grid: &Grid,
    substeps: usize,
    y0: &[f64],
) -> Result<()> {
    let h = grid.dt / substeps.max(1) as f64;
    let rho = crate::spectral_radius_over(p, grid, y0);
    let h_max = stable_step(rho);
    if h > h_max {
        let need = (grid.dt / h_max).ceil();
        return Err(Error::param(
            "dt",
            format!(
                "RK4 is unstable with step dt/substeps = {h:.3e} s: the fastest mode of the \
                 problem (|λ| ≈ {rho:.3e} 1/s) needs steps <= {h_max:.3e} s; use substeps >= \
                 {need} or an implicit method (newmark)"
            ),
        ));
    }
    Ok(())
}

/// Integrates from `y0` at `grid.t0` with `substeps` RK4 steps per output interval, calling
/// `observe(t, y)` at every grid point (including t0). Breakpoints inside an interval split it.
/// A step above the stability limit ([`check_stable`]) is refused before the first step.
pub fn integrate<P: OdeProblem + ?Sized>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    substeps: usize,
    observe: impl FnMut(f64, &[f64]),
) -> Result<Vec<f64>> {
    integrate_events(p, y0, grid, substeps, observe, |_| ())
}

/// [`integrate`], ending a step on every sign change of the problem's event functions
/// ([`crate::events`]) and calling `on_event` for each.
pub fn integrate_events<P: OdeProblem + ?Sized>(
    p: &P,
    y0: &[f64],
    grid: &Grid,
    substeps: usize,
    mut observe: impl FnMut(f64, &[f64]),
    mut on_event: impl FnMut(&Event),
) -> Result<Vec<f64>> {
    if y0.len() != p.dim() {
        return Err(Error::Solver(format!(
            "initial state has {} components, problem has {}",
            y0.len(),
            p.dim()
        )));
    }
    let substeps = substeps.max(1);
    check_stable(p, grid, substeps, y0)?;
    let breaks = p.breakpoints();
    let mut rk = Rk4::new(p.dim());
    let mut y = y0.to_vec();
    let mut g0 = vec![0.0; p.n_events()];
    p.events(grid.t0, &y, &mut g0);
    let mut tracker = Tracker::new(g0, y.len());
    observe(grid.t0, &y);
    let h_nominal = grid.dt / substeps as f64;
    for i in 0..grid.n {
        let (ta, tb) = (grid.t(i), grid.t(i + 1));
        for seg in segments(ta, tb, &breaks) {
            let len = seg.b - seg.a;
            let m = ((len / h_nominal) - 1e-9).ceil().max(1.0) as usize;
            let h = len / m as f64;
            for j in 0..m {
                let t = seg.a + j as f64 * h;
                if tracker.is_empty() {
                    rk.step(p, &seg, t, h, &mut y);
                } else {
                    step_events(
                        &mut rk,
                        p,
                        &seg,
                        (t, h),
                        &mut y,
                        &mut tracker,
                        &mut on_event,
                    )?;
                }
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

/// One RK4 step of length `h` from `t` that ends a piece on every event inside it (located by
/// bisection on trial steps from the piece's start) and goes on with the rest of the step.
fn step_events<P: OdeProblem + ?Sized>(
    rk: &mut Rk4,
    p: &P,
    seg: &Segment,
    (mut t, h): (f64, f64),
    y: &mut [f64],
    tr: &mut Tracker,
    on_event: &mut dyn FnMut(&Event),
) -> Result<()> {
    let t_end = t + h;
    let mut left = h;
    // Bounded: every pass records at least one event, and the tracker caps their number.
    loop {
        tr.start.copy_from_slice(y);
        rk.step(p, seg, t, left, y);
        p.events(t + left, y, &mut tr.g);
        if !tr.flipped() {
            return Ok(());
        }
        let s = locate(left, |s| {
            y.copy_from_slice(&tr.start);
            rk.step(p, seg, t, s, y);
            p.events(t + s, y, &mut tr.g);
            Ok(tr.flipped())
        })?;
        y.copy_from_slice(&tr.start);
        rk.step(p, seg, t, s, y);
        p.events(t + s, y, &mut tr.g);
        tr.commit(t + s, on_event)?;
        if s >= left {
            return Ok(());
        }
        t += s;
        left = t_end - t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ÿ + 2ζω ẏ + ω² y = 0 as a first-order system.
    struct Oscillator {
        omega: f64,
        zeta: f64,
    }

    impl OdeProblem for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -self.omega * self.omega * y[0] - 2.0 * self.zeta * self.omega * y[1];
        }
    }

    #[test]
    fn a_step_above_the_stability_limit_is_refused_before_stepping() {
        // ω = 100 rad/s: RK4 is stable for h ω <= 2√2 (imaginary axis); the check allows
        // h <= 2.7 / (1.1 ω) = 24.5 ms. At h = 50 ms the amplification per step is |R(5i)| = 6.5:
        // before the check that was 1e16 after 20 steps, with Ok.
        let p = Oscillator {
            omega: 100.0,
            zeta: 0.0,
        };
        let grid = Grid::new(0.0, 1.0, 0.05).unwrap();
        let mut calls = 0;
        let e = integrate(&p, &[1.0, 0.0], &grid, 1, |_, _| calls += 1).unwrap_err();
        assert_eq!(calls, 0, "refused before the first step");
        let msg = e.to_string();
        assert!(msg.contains("substeps >= 3"), "{msg}");
        let y = integrate(&p, &[1.0, 0.0], &grid, 3, |_, _| ()).unwrap();
        assert!(y.iter().all(|v| v.abs() <= 1.0 + 1e-9), "{y:?}");
    }

    #[test]
    fn the_stable_step_follows_the_fastest_eigenvalue() {
        for (omega, zeta) in [(1.0, 0.0), (26.0, 0.02), (3e4, 0.3), (5.0, 2.0)] {
            let p = Oscillator { omega, zeta };
            // |λ| = ω for ζ <= 1; the larger root ω (ζ + √(ζ² − 1)) when overdamped.
            let lam = if zeta <= 1.0 {
                omega
            } else {
                omega * (zeta + (zeta * zeta - 1.0).sqrt())
            };
            let rho = crate::spectral_radius(&p, 0.0, &[0.0, 0.0]);
            assert!(
                (rho / lam - 1.0).abs() < 0.05,
                "ω {omega}, ζ {zeta}: {rho} vs {lam}"
            );
        }
    }
}
