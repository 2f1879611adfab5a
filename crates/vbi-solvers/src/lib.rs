//! # vbi-solvers
//!
//! Time integrators, independent of any bridge: problem traits ([`OdeProblem`],
//! [`SecondOrderProblem`]) apart from the steppers ([`rk4`], [`dopri5`], [`newmark`]).
//!
//! All integrators sample their solution on a uniform output [`Grid`] whatever their internal steps,
//! and land exactly on the problem's breakpoints (times where the right-hand side is discontinuous,
//! e.g. a contact leaving the span), evaluating each segment's right-hand side from inside it.
//! They also end a step on every sign change of a problem's event functions (a unilateral contact
//! opening or closing, [`events`]), located by bisection, and report each [`Event`].

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod banded;
pub mod dopri5;
pub mod events;
pub mod newmark;
pub mod rk4;

pub use events::{Event, MAX_EVENTS};
pub use vbi_core::{Error, Grid, Result};

/// A first-order system y' = f(t, y).
pub trait OdeProblem {
    /// Number of state components.
    fn dim(&self) -> usize;
    /// Writes f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);
    /// Times where f is not smooth in t; integrators step exactly onto them.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Number of event functions (0: none; see [`events`]).
    fn n_events(&self) -> usize {
        0
    }
    /// Writes the event functions g_i(t, y) into `g` (`g.len() == n_events()`). Where one changes
    /// sign the right-hand side has a kink (it stays continuous: a unilateral force written
    /// max(0, ·)); integrators end a step there and report an [`Event`].
    fn events(&self, _t: f64, _y: &[f64], _g: &mut [f64]) {}
}

/// A second-order system M(t) ü + C(t) u̇ + K(t) u = P(t) (matrices may be non-symmetric).
pub trait SecondOrderProblem {
    /// Number of degrees of freedom.
    fn dim(&self) -> usize;
    /// out = M(t) x.
    fn mass_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = C(t) x.
    fn damping_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = K(t) x.
    fn stiffness_mul(&self, t: f64, x: &[f64], out: &mut [f64]);
    /// out = P(t).
    fn load(&self, t: f64, out: &mut [f64]);
    /// Solves (a M(t) + b C(t) + c K(t)) x = rhs. Implementations may cache factorizations.
    fn solve_combination(
        &mut self,
        t: f64,
        a: f64,
        b: f64,
        c: f64,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<()>;
    /// Times where the coefficients jump; integrators step exactly onto them.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Number of event functions (0: none; see [`events`]).
    fn n_events(&self) -> usize {
        0
    }
    /// Writes the event functions g_i(t, u, u̇) into `g` (`g.len() == n_events()`).
    fn events(&self, _t: f64, _u: &[f64], _v: &[f64], _g: &mut [f64]) {}
    /// Event `e` has happened (its function is now on the side `e.rising` says): the problem
    /// switches its coefficients to that side (a contact that opened or closed). Integrators call
    /// it at the event time, then re-solve the acceleration from equilibrium.
    fn handle_event(&mut self, _e: &Event) {}
}

/// An estimate of the spectral radius of the Jacobian ∂f/∂y of `p` at (t, y): the largest |λ|, the
/// frequency that limits an explicit method's step. Power iteration on finite-difference
/// Jacobian–vector products (f is evaluated 41 times); the growth per iteration is averaged
/// geometrically over the last 20, so a dominant complex pair (an oscillator, λ = −ζω ± iω√(1−ζ²),
/// |λ| = ω) converges as well as a real eigenvalue. 0 when f does not depend on y.
pub fn spectral_radius<P: OdeProblem + ?Sized>(p: &P, t: f64, y: &[f64]) -> f64 {
    const ITERATIONS: usize = 40;
    const AVERAGED: usize = 20;
    let n = y.len();
    if n == 0 {
        return 0.0;
    }
    let mut f0 = vec![0.0; n];
    p.rhs(t, y, &mut f0);
    // A start vector with a component along every eigenvector (deterministic, not symmetric).
    let mut v: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.5 * ((i as f64) * 0.737).sin())
        .collect();
    let norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
    let n0 = norm(&v);
    v.iter_mut().for_each(|a| *a /= n0);
    let eps = f64::EPSILON.sqrt() * (1.0 + norm(y));
    let (mut yp, mut fv) = (vec![0.0; n], vec![0.0; n]);
    let mut log_sum = 0.0;
    for k in 0..ITERATIONS {
        for i in 0..n {
            yp[i] = y[i] + eps * v[i];
        }
        p.rhs(t, &yp, &mut fv);
        for i in 0..n {
            fv[i] = (fv[i] - f0[i]) / eps;
        }
        let g = norm(&fv);
        if !(g.is_finite() && g > 0.0) {
            return if g.is_finite() { 0.0 } else { f64::INFINITY };
        }
        if k >= ITERATIONS - AVERAGED {
            log_sum += g.ln();
        }
        for i in 0..n {
            v[i] = fv[i] / g;
        }
    }
    (log_sum / AVERAGED as f64).exp()
}

/// [`spectral_radius`] in the middle of the segments between breakpoints over the grid (the
/// Jacobian changes where the right-hand side jumps), the largest of them; at most 8 segments,
/// evenly spread, first and last included.
pub fn spectral_radius_over<P: OdeProblem + ?Sized>(p: &P, grid: &Grid, y: &[f64]) -> f64 {
    const SAMPLES: usize = 8;
    let segs = segments(grid.t0, grid.t_end(), &p.breakpoints());
    let n = segs.len();
    let picks: Vec<usize> = if n <= SAMPLES {
        (0..n).collect()
    } else {
        (0..SAMPLES).map(|k| k * (n - 1) / (SAMPLES - 1)).collect()
    };
    picks
        .iter()
        .map(|&i| {
            let s = &segs[i];
            spectral_radius(p, s.clamp(0.5 * (s.a + s.b)), y)
        })
        .fold(0.0, f64::max)
}

/// An integration segment between breakpoints; stage times are kept strictly inside at its ends
/// that are breakpoints, so a discontinuous right-hand side is evaluated on the correct side.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Segment {
    pub a: f64,
    pub b: f64,
    pub a_is_break: bool,
    pub b_is_break: bool,
}

impl Segment {
    pub fn clamp(&self, t: f64) -> f64 {
        // Beyond the snapping tolerance of `segments`, so a snapped breakpoint is still on the far side.
        let d = 3e-9 * (1.0 + self.a.abs().max(self.b.abs()));
        let mut t = t;
        if self.a_is_break && t < self.a + d {
            t = self.a + d;
        }
        if self.b_is_break && t > self.b - d {
            t = self.b - d;
        }
        t
    }
}

/// Splits [t0, t1] at the breakpoints that fall inside. A breakpoint within a relative 1e-9 of an
/// end is snapped to it (no sliver segments), and that end is then marked as a breakpoint.
pub(crate) fn segments(t0: f64, t1: f64, breaks: &[f64]) -> Vec<Segment> {
    let tol = 1e-9 * (1.0 + t0.abs().max(t1.abs()));
    let near = |a: f64, b: f64| (a - b).abs() <= tol;
    let mut cuts: Vec<f64> = breaks
        .iter()
        .copied()
        .filter(|b| b.is_finite() && *b > t0 + tol && *b < t1 - tol)
        .collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut out = Vec::with_capacity(cuts.len() + 1);
    let mut a = t0;
    let mut a_is_break = breaks.iter().any(|b| near(*b, t0));
    for c in cuts {
        out.push(Segment {
            a,
            b: c,
            a_is_break,
            b_is_break: true,
        });
        a = c;
        a_is_break = true;
    }
    out.push(Segment {
        a,
        b: t1,
        a_is_break,
        b_is_break: breaks.iter().any(|b| near(*b, t1)),
    });
    out
}
